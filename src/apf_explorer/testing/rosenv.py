"""A private ROS master and launches for tests, the demo and benchmarks.

Each RosEnv starts its own roscore on a free port bound to 127.0.0.1 (ROS_MASTER_URI,
ROS_IP), with its own ROS_HOME for logs, so runs in parallel never collide and nothing
listens on other interfaces. Everything it started is stopped when it ends, also on
Ctrl-C: processes run in their own process groups and are signalled as groups.
"""
import os
import signal
import socket
import subprocess
import tempfile
import time


def free_port():
    """A TCP port that was free on 127.0.0.1 a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class RosEnv:
    """Context manager: ``with RosEnv() as env: env.launch('sim.launch', gui='false')``.

    The environment of this process is pointed at the new master too, so a rospy node
    initialised afterwards in this process talks to it.
    """

    def __init__(self, log_dir=None, quiet=True):
        self.port = free_port()
        self.uri = "http://127.0.0.1:%d" % self.port
        self.home = log_dir or tempfile.mkdtemp(prefix="apf_ros_")
        os.makedirs(self.home, exist_ok=True)
        self.quiet = quiet
        self.env = dict(os.environ, ROS_MASTER_URI=self.uri, ROS_IP="127.0.0.1",
                        ROS_HOME=self.home, ROS_LOG_DIR=os.path.join(self.home, "log"),
                        PYTHONUNBUFFERED="1")
        self.env.pop("ROS_HOSTNAME", None)
        self.procs = []
        self._master = None

    # -- lifecycle ---------------------------------------------------------------------------
    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()
        return False

    def start(self, timeout=30.0):
        self._install_signal_handlers()
        os.environ.update(ROS_MASTER_URI=self.uri, ROS_IP="127.0.0.1", ROS_HOME=self.home,
                          ROS_LOG_DIR=self.env["ROS_LOG_DIR"])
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

    @staticmethod
    def _install_signal_handlers():
        """SIGTERM / SIGHUP end this process through SystemExit, so `with RosEnv()` and
        try/finally blocks still stop what was started (Ctrl-C does so already)."""
        import threading
        if threading.current_thread() is not threading.main_thread():
            return

        def _exit(signum, _frame):
            raise SystemExit(128 + signum)
        for sig in (signal.SIGTERM, signal.SIGHUP):
            if signal.getsignal(sig) in (signal.SIG_DFL, None):
                signal.signal(sig, _exit)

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

    def launch(self, launch_file, package="apf_explorer", log_name=None, **args):
        """Start ``roslaunch package launch_file name:=value ...``; returns the Popen."""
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

    def stop(self):
        for proc in reversed(self.procs):
            if proc is not self._master:
                self.terminate(proc)
        if self._master is not None:
            self.terminate(self._master)
        self.procs = []
