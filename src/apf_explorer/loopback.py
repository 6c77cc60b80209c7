"""Loopback only, by default: what keeps every ROS process of this package off the
network unless the user asks otherwise (rospy-free).

ROS_IP or ROS_HOSTNAME set to a loopback address (127.x, ::1, localhost) is half of
it: rospy's XML-RPC and TCPROS/UDPROS servers and the master bind to
``rosgraph.network.get_bind_address()``, which is 127.0.0.1 then and the wildcard
otherwise, and roscpp's TCPROS server binds loopback then. But roscpp's XML-RPC server
(xmlrpcpp: rosout, robot_state_publisher, rosbag's recorder) binds INADDR_ANY whatever
ROS_IP says (ros_comm utilities/xmlrpcpp/src/XmlRpcSocket.cpp). The other half is
``loopback_bind.c``, an LD_PRELOAD library built once with the system's C compiler
(:mod:`apf_explorer.ckernel`, which catkin needs anyway) whose ``bind()`` turns the
wildcard address into the loopback one.

It fails closed: when the library cannot be built, :func:`shim_library` raises a
:class:`LoopbackError` with one line, and ``env.sh`` and
:class:`apf_explorer.testing.rosenv.RosEnv` refuse to start anything rather than let it
listen on every interface. ``python3 -m apf_explorer.loopback`` (env.sh) prints the
library's path (building it if needed) or that line (exit status 2), or nothing when
ROS_HOSTNAME or ROS_IP names another address (the user's choice to run across machines).
"""
import os
import sys

from apf_explorer import ckernel
from apf_explorer.errors import UserError

SHIM_SOURCE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "loopback_bind.c")
#: the part of the shim's file name that marks it in LD_PRELOAD (ckernel: <stem>_<sha1>.so)
SHIM_STEM = "loopback_bind_"
LOOPBACK_IP = "127.0.0.1"


class LoopbackError(UserError):
    """The loopback shim cannot be built: nothing may start."""


def is_loopback(host):
    """True for a loopback address or name: 127.0.0.0/8, ::1, localhost."""
    host = (host or "").strip().strip("[]").lower()
    return host in ("localhost", "::1") or host.startswith("127.")


def address_override(environ=None):
    """The address ROS advertises and binds by: ROS_HOSTNAME, else ROS_IP (rosgraph's
    and roscpp's order), or None when neither is set."""
    environ = os.environ if environ is None else environ
    for name in ("ROS_HOSTNAME", "ROS_IP"):
        if name in environ:
            return environ[name]
    return None


def shim_library():
    """Path of the built shim; :class:`LoopbackError` (one line) when it cannot be built."""
    try:
        return ckernel.build(SHIM_SOURCE, link=("-ldl",))
    except OSError as err:
        raise LoopbackError(
            "cannot build the loopback bind shim (%s): refusing to start ROS, whose C++ "
            "nodes would listen on every interface; install a C compiler (apt-get install "
            "gcc), or set ROS_IP to this machine's address to run across machines" % err)


def with_shim(preload, lib):
    """The LD_PRELOAD value ``preload`` with ``lib`` last and no other copy of the shim."""
    kept = [p for p in (preload or "").split(":") if p and SHIM_STEM not in os.path.basename(p)]
    return ":".join(kept + [lib])


def main():
    """env.sh's question: the shim's path when ROS will bind loopback (no address chosen,
    or a loopback one), nothing when the user chose another address."""
    if not is_loopback(address_override() or LOOPBACK_IP):
        return
    try:
        print(shim_library())
    except LoopbackError as err:
        sys.stderr.write("apf_explorer: error: %s\n" % err)
        sys.exit(2)


if __name__ == "__main__":
    main()
