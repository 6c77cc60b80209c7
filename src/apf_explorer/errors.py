"""User-facing errors and the one-line exit used by every node and tool.

A node started by roslaunch that ends with a :class:`UserError` also leaves its line on
the parameter server (:func:`report_node_error`, under :data:`NODE_ERRORS_PARAM`), so the
mission supervisor and the wrappers (``make demo``, benchmarks) can say why a launch
ended: roslaunch itself exits 0 when a required node dies, and a node whose output goes
to its log file only would otherwise fail silently.
"""
import argparse
import os
import socket
import sys
import time

#: parameter-server namespace of the errors of nodes that ended with a UserError
NODE_ERRORS_PARAM = "/mission/node_errors"


class UserError(Exception):
    """An error caused by the user's input: printed as one line, exit status 2."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse with the one-line error of :func:`run_main`: ``prog: error: message``
    and exit status 2, without argparse's usage block (``-h`` still prints it)."""

    def error(self, message):
        self.exit(2, "%s: error: %s\n" % (self.prog, message))


def launched_node_name(argv=None, environ=None):
    """The global name roslaunch gave this process (its ``__name:=`` argument in the
    namespace ``ROS_NAMESPACE``), or None when it was not started as a named node."""
    argv = sys.argv if argv is None else argv
    environ = os.environ if environ is None else environ
    for arg in argv[1:]:
        if arg.startswith("__name:=") and len(arg) > len("__name:="):
            ns = environ.get("ROS_NAMESPACE", "").strip("/")
            name = arg[len("__name:="):].strip("/")
            return "/" + "/".join(p for p in (ns, name) if p)
    return None


def node_error_key(node_name):
    """The parameter holding ``node_name``'s error (slashes flattened to ``__``)."""
    return "%s/%s" % (NODE_ERRORS_PARAM, node_name.strip("/").replace("/", "__"))


def report_node_error(prog, message, argv=None, environ=None, timeout=2.0):
    """Leave ``prog: message`` on the parameter server when this process is a node started
    by roslaunch: ``{node, prog, message, launch_pid, time}`` at :func:`node_error_key`,
    ``launch_pid`` being roslaunch's pid (this process's parent), so a reader can keep the
    errors of its own launch only. Best effort (no master: nothing); True if recorded."""
    name = launched_node_name(argv, environ)
    uri = (os.environ if environ is None else environ).get("ROS_MASTER_URI")
    if not name or not uri:
        return False
    record = {"node": name, "prog": prog, "message": "%s: %s" % (prog, message),
              "launch_pid": os.getppid(), "time": time.time()}
    old = socket.getdefaulttimeout()
    socket.setdefaulttimeout(timeout)      # this process is ending: no other socket cares
    try:
        import rosgraph
        rosgraph.Master(name, master_uri=uri).setParam(node_error_key(name), record)
        return True
    except Exception:  # noqa: BLE001 - the line on stderr is the error; this is extra
        return False
    finally:
        socket.setdefaulttimeout(old)


def node_errors(launch_pid=None, master_uri=None, caller_id="/apf_node_errors"):
    """The records left by :func:`report_node_error`, oldest first; only those of the
    roslaunch process ``launch_pid`` when given. [] when there are none or no master."""
    try:
        import rosgraph
        value = rosgraph.Master(caller_id, master_uri=master_uri).getParam(NODE_ERRORS_PARAM)
    except Exception:  # noqa: BLE001 - not set (MasterError) or no master: no errors
        return []
    if not isinstance(value, dict):
        return []
    records = [r for r in value.values() if isinstance(r, dict) and "message" in r]
    if launch_pid is not None:
        records = [r for r in records if r.get("launch_pid") == launch_pid]
    return sorted(records, key=lambda r: r.get("time", 0.0))


def run_main(main, prog):
    """Run ``main()``; turn a UserError into one line on stderr and exit status 2.

    KeyboardInterrupt exits 130 quietly. Other exceptions are real bugs and keep their
    traceback.
    """
    try:
        status = main()
    except UserError as err:
        sys.stderr.write("%s: error: %s\n" % (prog, err))
        sys.stderr.flush()
        report_node_error(prog, err)
        sys.exit(2)
    except ConnectionRefusedError:
        sys.stderr.write("%s: error: cannot reach the ROS master at %s (is roscore running?)\n"
                         % (prog, os.environ.get("ROS_MASTER_URI", "http://localhost:11311")))
        sys.exit(2)
    except KeyboardInterrupt:
        sys.exit(130)
    sys.exit(status or 0)
