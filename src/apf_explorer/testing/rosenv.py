"""A private ROS master and launches for tests, the demo and benchmarks.

Each RosEnv starts its own roscore on a free port bound to 127.0.0.1 (ROS_MASTER_URI,
ROS_IP; ROS_HOSTNAME removed), with its own ROS_HOME for logs, so runs in parallel never
collide. Everything it started is stopped when it ends, also on Ctrl-C (a second Ctrl-C
kills what is left at once), SIGTERM and SIGHUP: processes run in their own process
groups and are signalled as groups, and a last sweep ends any process that still carries
this environment's ``APF_ROSENV`` id (e.g. one whose roslaunch was killed before it
could stop its nodes, or a recorder started in its own session by a node).

While it runs, this process's environment points at its master (ROS_MASTER_URI,
ROS_IP, ROS_HOME, ROS_LOG_DIR, APF_ROSENV, LD_PRELOAD; ROS_HOSTNAME removed) and SIGTERM
and SIGHUP raise SystemExit; :meth:`RosEnv.stop` puts both back as they were before
:meth:`RosEnv.start`.

Nothing listens on other interfaces (apf_explorer.loopback): ROS_IP=127.0.0.1 makes
rospy and the master bind loopback, and the processes get the loopback bind shim on
LD_PRELOAD for roscpp's XML-RPC servers, which bind every interface whatever ROS_IP
says. It fails closed: when the shim cannot be built, RosEnv() raises a one-line
LoopbackError (a UserError) and starts nothing.
"""
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid

from apf_explorer import loopback

#: this process's environment variables that :meth:`RosEnv.start` sets or removes
_ENV_KEYS = ("ROS_MASTER_URI", "ROS_IP", "ROS_HOME", "ROS_LOG_DIR", "APF_ROSENV",
             "ROS_HOSTNAME", "LD_PRELOAD")
#: the signals :meth:`RosEnv.start` turns into SystemExit
_EXIT_SIGNALS = (signal.SIGTERM, signal.SIGHUP)

def _stat(pid):
    """(state, ppid) of ``pid`` from /proc/<pid>/stat; OSError when it is gone."""
    with open("/proc/%d/stat" % pid) as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return fields[0], int(fields[1])


def process_alive(pid):
    """True while ``pid`` exists and is not a zombie (a gone pid is not alive)."""
    try:
        return _stat(pid)[0] != "Z"
    except (OSError, IndexError, ValueError):
        return False


def descendants(root):
    """Pids of every process below ``root`` (not ``root`` itself), by their ppid."""
    children = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                children.setdefault(_stat(int(entry))[1], []).append(int(entry))
            except (OSError, IndexError, ValueError):
                continue
    out, todo = set(), [root]
    while todo:
        pid = todo.pop()
        out.add(pid)
        todo.extend(children.get(pid, []))
    return out - {root}


def wait_gone(pids, timeout=30.0):
    """The pids of ``pids`` still alive (not zombies) after waiting up to ``timeout`` s."""
    deadline = time.monotonic() + timeout
    alive = {p for p in pids if process_alive(p)}
    while alive and time.monotonic() < deadline:
        time.sleep(0.1)
        alive = {p for p in alive if process_alive(p)}
    return alive


def processes_with_env(name, value):
    """Pids (not this process) whose initial environment has ``name=value``."""
    needle = ("%s=%s" % (name, value)).encode()
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        try:
            with open("/proc/%s/environ" % entry, "rb") as fh:
                if needle in fh.read().split(b"\0"):
                    pids.append(int(entry))
        except OSError:             # gone, or not ours
            continue
    return pids


def free_port():
    """A TCP port that was free on 127.0.0.1 a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


#: the package's launch files that start a simulator (a new time line)
SIM_LAUNCHES = ("sim.launch", "mission.launch", "mission_core.launch")


def forget_sim_time():
    """This process's simulated time back to 0, if it is a rospy node on simulated time."""
    rospy = sys.modules.get("rospy")
    if rospy is None or rospy.rostime.is_wallclock():
        return
    from apf_explorer.simrate import set_sim_time
    set_sim_time(rospy.Time(0))


class RosEnv:
    """Context manager: ``with RosEnv() as env: env.launch('sim.launch', gui='false')``.

    The environment of this process is pointed at the new master too, so a rospy node
    initialised afterwards in this process talks to it.
    """

    def __init__(self, log_dir=None, quiet=True):
        lib = loopback.shim_library()     # LoopbackError before anything is made
        self.port = free_port()
        self.uri = "http://127.0.0.1:%d" % self.port
        self.home = log_dir or tempfile.mkdtemp(prefix="apf_ros_")
        os.makedirs(self.home, exist_ok=True)
        self.quiet = quiet
        self.id = uuid.uuid4().hex
        self.env = dict(os.environ, ROS_MASTER_URI=self.uri, ROS_IP=loopback.LOOPBACK_IP,
                        ROS_HOME=self.home, ROS_LOG_DIR=os.path.join(self.home, "log"),
                        PYTHONUNBUFFERED="1", APF_ROSENV=self.id)
        self.env.pop("ROS_HOSTNAME", None)
        self.env["LD_PRELOAD"] = loopback.with_shim(self.env.get("LD_PRELOAD"), lib)
        self.procs = []
        self._master = None
        self._saved_environ = None    # {name: value or None} before start()
        self._saved_signals = {}      # {signal: handler} replaced by start()

    # -- lifecycle ---------------------------------------------------------------------------
    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()
        return False

    def start(self, timeout=30.0):
        """Start the master and point this process at it (undone by :meth:`stop`, also
        when starting fails)."""
        try:
            self._start(timeout)
        except BaseException:
            self.stop()
            raise

    def _start(self, timeout):
        if self._saved_environ is None:
            self._saved_environ = {k: os.environ.get(k) for k in _ENV_KEYS}
        self._install_signal_handlers()
        # LD_PRELOAD: what this process starts itself binds to loopback too
        os.environ.update(ROS_MASTER_URI=self.uri, ROS_IP=self.env["ROS_IP"], ROS_HOME=self.home,
                          ROS_LOG_DIR=self.env["ROS_LOG_DIR"], APF_ROSENV=self.id,
                          LD_PRELOAD=self.env["LD_PRELOAD"])
        os.environ.pop("ROS_HOSTNAME", None)
        self._master = self._spawn(["roscore", "-p", str(self.port)], "roscore.log")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.master_online():
                # set before any node starts, so rospy nodes of this process (initialised
                # before roslaunch would set it) also run on simulated time
                import rosgraph
                rosgraph.Master("/apf_rosenv", master_uri=self.uri).setParam("/use_sim_time", True)
                return
            if self._master.poll() is not None:
                raise RuntimeError("roscore exited (%s); see %s" % (self._master.returncode,
                                                                     self.home))
            time.sleep(0.2)
        raise RuntimeError("roscore did not come up on %s within %.0f s" % (self.uri, timeout))

    def _install_signal_handlers(self):
        """SIGTERM / SIGHUP end this process through SystemExit, so `with RosEnv()` and
        try/finally blocks still stop what was started (Ctrl-C does so already); the
        handlers replaced are kept for :meth:`_restore`."""
        import threading
        if threading.current_thread() is not threading.main_thread():
            return

        def _exit(signum, _frame):
            raise SystemExit(128 + signum)
        for sig in _EXIT_SIGNALS:
            if sig not in self._saved_signals and signal.getsignal(sig) in (signal.SIG_DFL, None):
                self._saved_signals[sig] = signal.signal(sig, _exit)

    def _restore(self):
        """This process's environment and signal handlers as before :meth:`start`."""
        import threading
        if self._saved_environ is not None:
            for key, value in self._saved_environ.items():
                if value is None:
                    os.environ.pop(key, None)
                else:
                    os.environ[key] = value
            self._saved_environ = None
        if self._saved_signals and threading.current_thread() is threading.main_thread():
            for sig, handler in self._saved_signals.items():
                signal.signal(sig, signal.SIG_DFL if handler is None else handler)
            self._saved_signals = {}

    def master_online(self):
        import rosgraph
        try:
            return rosgraph.Master("/apf_rosenv", master_uri=self.uri).is_online()
        except Exception:  # noqa: BLE001 - any failure means "not yet"
            return False

    def _spawn(self, cmd, log_name):
        log = open(os.path.join(self.home, log_name), "ab")
        proc = subprocess.Popen(cmd, env=self.env, stdout=log if self.quiet else None,
                                stderr=subprocess.STDOUT if self.quiet else None,
                                stdin=subprocess.DEVNULL, start_new_session=True)
        proc.log_path = log.name
        log.close()
        self.procs.append(proc)
        return proc

    def launch(self, launch_file, package="apf_explorer", log_name=None, *, forget_time=True,
               **args):
        """Start ``roslaunch package launch_file name:=value ...``; returns the Popen.

        A launch that starts a simulator (:data:`SIM_LAUNCHES`) first sets this process's
        simulated time back to 0 if it runs rospy: until the new simulator's first /clock
        its time would stay where the previous one left it, and a wait for "simulated
        time >= t" would be over before the new run began (``forget_time=False`` keeps
        it: bench/connections --keep-time shows that case)."""
        if forget_time and launch_file in SIM_LAUNCHES:
            forget_sim_time()
        cmd = ["roslaunch", package, launch_file] + ["%s:=%s" % kv for kv in args.items()]
        return self._spawn(cmd, log_name or "%s.log" % launch_file.replace("/", "_"))

    def run(self, cmd, log_name):
        """Start any command in this environment; returns the Popen."""
        return self._spawn(cmd, log_name)

    @staticmethod
    def terminate(proc, timeout=15.0):
        """SIGINT the process group (roslaunch shuts its nodes down), then SIGKILL."""
        if proc.poll() is not None:
            return proc.returncode
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                return proc.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        return proc.poll()

    @staticmethod
    def kill(proc):
        """SIGKILL the process group at once."""
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            try:
                proc.wait(5.0)
            except subprocess.TimeoutExpired:
                pass

    def leftovers(self):
        """Pids of processes still carrying this environment's id."""
        return processes_with_env("APF_ROSENV", self.id)

    def sweep(self, grace=3.0):
        """SIGTERM, then SIGKILL, whatever process still carries this environment's id."""
        pids = self.leftovers()
        for sig, wait in ((signal.SIGTERM, grace), (signal.SIGKILL, 2.0)):
            for pid in pids:
                try:
                    os.kill(pid, sig)
                except (ProcessLookupError, PermissionError):
                    pass
            deadline = time.monotonic() + wait
            while pids and time.monotonic() < deadline:
                time.sleep(0.1)
                pids = [p for p in pids if process_alive(p)]
            if not pids:
                return

    def stop(self):
        """Stop every launch (SIGINT, so roslaunch stops its nodes), then the master, then
        sweep. A KeyboardInterrupt or SystemExit meanwhile (a second Ctrl-C, a SIGTERM)
        kills what is left at once; it is raised again once everything is gone."""
        pending = None
        ordered = [p for p in reversed(self.procs) if p is not self._master]
        if self._master is not None:
            ordered.append(self._master)
        for proc in ordered:
            try:
                if pending is None:
                    self.terminate(proc)
                else:
                    self.kill(proc)
            except (KeyboardInterrupt, SystemExit) as exc:
                pending = exc
                self.kill(proc)
        try:
            self.sweep(grace=0.5 if pending is not None else 3.0)
        except (KeyboardInterrupt, SystemExit) as exc:
            pending = pending or exc
            self.sweep(grace=0.0)
        finally:
            self.procs = []
            self._master = None
            self._restore()
        if pending is not None:
            raise pending
