"""Integration (issue 9, hygiene): the demo, the tests and the benchmarks run on their own
ROS master on a free port bound to 127.0.0.1 (apf_explorer.testing.rosenv.RosEnv), so
parallel runs do not collide and nothing listens on other interfaces, and nothing keeps
running after they end, also when they are interrupted (SIGINT as Ctrl-C sends it to the
foreground process group, SIGTERM).

The process checks read /proc: a run's processes are those whose environment carries the
run's ROS_HOME (or, for the sim-only demo, the demo's descendants); a listening socket is
a LISTEN row of /proc/net/tcp or tcp6 whose inode one of them holds.
"""
import contextlib
import glob
import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from apf_explorer.testing.rosenv import (RosEnv, descendants, free_port, process_alive,
                                         processes_with_env, wait_gone)

PKG = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
LOOPBACK = {"0100007F", "00000000000000000000000001000000"}   # 127.0.0.1, ::1 in /proc/net
WAIT = 300.0       # [s wall] generous: the machine is shared


# ----------------------------------------------------------------------------- helpers
def _cmdline(pid):
    try:
        with open("/proc/%d/cmdline" % pid, "rb") as fh:
            return fh.read().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def _environ(pid):
    with open("/proc/%d/environ" % pid, "rb") as fh:
        return dict(item.decode(errors="replace").split("=", 1)
                    for item in fh.read().split(b"\0") if b"=" in item)


def _socket_table(pid):
    """{inode: (protocol, local address hex, port)} of the sockets that accept from anyone
    in ``pid``'s network namespace: TCP in LISTEN, UDP bound and unconnected (a connected
    UDP socket, e.g. a resolver's, only hears its peer)."""
    table = {}
    for proto in ("tcp", "tcp6", "udp", "udp6"):
        with open("/proc/%d/net/%s" % (pid, proto)) as fh:
            for row in fh.readlines()[1:]:
                f = row.split()
                listening = (f[3] == "0A" if proto.startswith("tcp")
                             else f[3] == "07" and f[2].endswith(":0000"))
                if listening:
                    addr, port = f[1].split(":")
                    table[f[9]] = (proto, addr, int(port, 16))
    return table


def listening_sockets(pids):
    """{pid: [(protocol, local address hex, port)]} of the TCP and UDP sockets the pids
    hold that accept from anyone (:func:`_socket_table`)."""
    out = {}
    for pid in pids:
        try:
            table = _socket_table(pid)
            fds = os.listdir("/proc/%d/fd" % pid)
        except OSError:
            continue
        for fd in fds:
            try:
                link = os.readlink("/proc/%d/fd/%s" % (pid, fd))
            except OSError:
                continue
            if link.startswith("socket:[") and link[8:-1] in table:
                out.setdefault(pid, []).append(table[link[8:-1]])
    return out


def left_running(pids, timeout=30.0):
    """{pid: command line} of the pids still alive after waiting up to ``timeout`` s."""
    return {p: _cmdline(p) for p in wait_gone(pids, timeout)}


def wait_for(pred, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = pred()
        if value:
            return value
        time.sleep(0.5)
    pytest.fail("timed out waiting for %s" % what)


def sigint_as_on_a_terminal():
    """preexec_fn: SIGINT back to its default in the child. A suite started from a
    background job (CI, `make test &`) has SIGINT ignored, and an ignored signal stays
    ignored across fork and exec: the demo would never see the Ctrl-C this test sends."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@contextlib.contextmanager
def sigint_ignored():
    """SIGINT ignored in this process meanwhile, as in a suite started from a background
    job: the Ctrl-C test starts its child in here, so it passes or fails the same way
    however the suite was started (from a terminal SIGINT is at its default)."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def stop_demo(demo, run_pids):
    """After a failure: interrupt the demo as a user would, then kill what is left."""
    if demo.poll() is None:
        os.killpg(demo.pid, signal.SIGINT)
        try:
            demo.wait(120)
        except subprocess.TimeoutExpired:
            pids = set(run_pids())
            os.killpg(demo.pid, signal.SIGKILL)
            demo.wait(10)
            for pid in pids:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass


def check_loopback_only(pids, master_port):
    """Every listening TCP and UDP socket of ``pids`` is on 127.0.0.1 (or ::1), the
    master's among them."""
    socks = listening_sockets(pids)
    wrong = {"%d %s" % (pid, _cmdline(pid)[:80]): s for pid, s in socks.items()
             if any(addr not in LOOPBACK for _, addr, _ in s)}
    assert not wrong, "listening on other interfaces: %s" % wrong
    assert any(port == master_port for s in socks.values() for proto, _, port in s
               if proto.startswith("tcp")), socks
    return socks


# ------------------------------------------------------------- the demo and Ctrl-C
def test_demo_listens_on_loopback_only_and_ctrl_c_leaves_nothing(tmp_path):
    """`make demo`'s program mid-mission (recording a bag): its master is private and
    bound to 127.0.0.1, every listening socket of the run is on 127.0.0.1; SIGINT to its
    process group (Ctrl-C) ends every process of the run and leaves an aborted result."""
    run_dir = tmp_path / "run"
    home = str(run_dir / "ros")
    out = open(tmp_path / "demo.out", "w")
    # -u: the test reads the demo's lines as they come; a child's stdout to a file is
    # block-buffered unless the environment happens to set PYTHONUNBUFFERED
    with sigint_ignored():
        demo = subprocess.Popen([sys.executable, "-u", "-m", "apf_explorer.demo", "--marker-id",
                                 "8", "--run-dir", str(run_dir)], stdout=out,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True, preexec_fn=sigint_as_on_a_terminal)
    try:
        def under_way():        # a status line at a simulated time past 1 s
            text = (tmp_path / "demo.out").read_text()
            return any(float(t) > 1.0 for t in re.findall(r"\[\s*([\d.]+) s sim\]", text))
        wait_for(under_way, WAIT, "the demo's mission to be under way")
        # the demo says so when Ctrl-C cannot stop it (demo.warn_if_sigint_ignored)
        assert "started with SIGINT ignored" not in (tmp_path / "demo.out").read_text()
        pids = set(processes_with_env("ROS_HOME", home))
        cmds = {pid: _cmdline(pid) for pid in pids}
        names = " ".join(cmds.values())
        for part in ("rosmaster", "__name:=rosout", "__name:=sim", "__name:=mission_supervisor",
                     "__name:=mobile_navigation_node", "robot_state_publisher", "record"):
            assert part in names, (part, cmds)
        master = [pid for pid, c in cmds.items() if "rosmaster" in c][0]
        port = int(re.search(r"-p (\d+)", cmds[master]).group(1))
        assert port != 11311
        for pid in pids:
            env = _environ(pid)
            assert env["ROS_MASTER_URI"].rstrip("/") == "http://127.0.0.1:%d" % port, cmds[pid]
            assert env.get("ROS_IP") == "127.0.0.1" and "ROS_HOSTNAME" not in env, cmds[pid]
        check_loopback_only(pids, port)

        os.killpg(demo.pid, signal.SIGINT)
        status = demo.wait(WAIT)
    finally:
        stop_demo(demo, lambda: processes_with_env("ROS_HOME", home))
        out.close()
    assert status == 130, (tmp_path / "demo.out").read_text()[-2000:]
    left = left_running(pids | set(processes_with_env("ROS_HOME", home)))
    assert not left, "left running after Ctrl-C: %s" % left
    with open(run_dir / "result.json") as fh:
        result = json.load(fh)
    # written by the supervisor (within roslaunch's 15 s before SIGTERM), with the bag
    assert result["outcome"] == "aborted" and "written_by" not in result, result
    assert result.get("bag") and os.path.exists(result["bag"]), result
    assert not glob.glob(str(run_dir / "*.active")), os.listdir(run_dir)


def test_sigterm_to_the_sim_only_demo_leaves_nothing(tmp_path):
    out = open(tmp_path / "demo.out", "w")
    demo = subprocess.Popen([sys.executable, "-u", "-m", "apf_explorer.demo", "--sim-only",
                             "--real-time-factor", "1"], stdout=out, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        def sim_running():
            kids = descendants(demo.pid)
            return kids if any("__name:=sim" in _cmdline(p) for p in kids) else None
        wait_for(sim_running, WAIT, "the simulator node")
        time.sleep(2.0)
        pids = descendants(demo.pid)
        os.killpg(demo.pid, signal.SIGTERM)
        status = demo.wait(WAIT)
    finally:
        stop_demo(demo, lambda: descendants(demo.pid) if demo.poll() is None else set())
        out.close()
    assert status == 128 + signal.SIGTERM, (tmp_path / "demo.out").read_text()[-2000:]
    left = left_running(pids)
    assert not left, "left running after SIGTERM: %s" % left


def test_a_launch_by_hand_after_env_sh_listens_on_loopback_only(tmp_path):
    """The README's `source env.sh` then `roslaunch apf_explorer sim.launch`, by a user who
    set no ROS_IP or ROS_HOSTNAME (here on a master port of its own): every listening TCP
    and UDP socket of every process the launch started (roslaunch, the master, rosout,
    the simulator, robot_state_publisher) is on 127.0.0.1 or ::1."""
    import rosgraph
    port = free_port()
    home = str(tmp_path / "ros")
    env = {k: v for k, v in os.environ.items() if k not in
           ("ROS_IP", "ROS_HOSTNAME", "LD_PRELOAD", "ROS_MASTER_URI", "ROS_LOG_DIR", "APF_ROSENV")}
    env["ROS_HOME"] = home
    script = ('source "$1" && export ROS_MASTER_URI=http://127.0.0.1:$2 && '
              'exec roslaunch -p "$2" apf_explorer sim.launch')
    out = open(tmp_path / "launch.out", "w")
    launch = subprocess.Popen(["bash", "-c", script, "bash", os.path.join(PKG, "env.sh"),
                               str(port)], env=env, stdout=out, stderr=subprocess.STDOUT,
                              stdin=subprocess.DEVNULL, start_new_session=True)
    pids = set()
    try:
        master = rosgraph.Master("/hygiene_probe", master_uri="http://127.0.0.1:%d" % port)

        def nodes_up():
            try:
                state = master.getSystemState()
            except Exception:  # noqa: BLE001 - not up yet
                return None
            nodes = {n for kind in state for _, names in kind for n in names}
            return {"/sim", "/robot_state_publisher", "/rosout"} <= nodes
        wait_for(lambda: launch.poll() is not None or nodes_up(), WAIT, "the launch's nodes")
        assert launch.poll() is None, (tmp_path / "launch.out").read_text()[-2000:]
        time.sleep(2.0)         # every node past its start-up
        pids = set(processes_with_env("ROS_HOME", home))
        names = " ".join(_cmdline(p) for p in pids)
        for part in ("roslaunch", "rosmaster", "rosout", "__name:=sim", "robot_state_publisher"):
            assert part in names, (part, names)
        for pid in pids:
            child_env = _environ(pid)
            assert child_env.get("ROS_IP") == "127.0.0.1", _cmdline(pid)
            assert "loopback_bind_" in child_env.get("LD_PRELOAD", ""), _cmdline(pid)
        check_loopback_only(pids, port)
    finally:
        RosEnv.terminate(launch)
        out.close()
        left = left_running(pids | set(processes_with_env("ROS_HOME", home)), timeout=10.0)
        for pid in left:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    assert not left, "left running after the launch's Ctrl-C: %s" % left


# ------------------------------------------------------------------------ RosEnv itself
ENV_KEYS = ("ROS_MASTER_URI", "ROS_IP", "ROS_HOME", "ROS_LOG_DIR", "APF_ROSENV",
            "ROS_HOSTNAME", "LD_PRELOAD")


def _process_state():
    return ({k: os.environ.get(k) for k in ENV_KEYS},
            {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP)})


def test_parallel_environments_have_their_own_loopback_masters():
    """Two at once, nested; each points this process at its master while it runs and
    puts the environment and signal handlers back when it stops."""
    before = _process_state()
    with RosEnv() as a:
        inside_a = _process_state()
        assert os.environ["ROS_MASTER_URI"] == a.uri
        with RosEnv() as b:
            assert os.environ["ROS_MASTER_URI"] == b.uri
            assert a.port != b.port and a.uri != b.uri and a.home != b.home
            assert a.master_online() and b.master_online()
            for env in (a, b):
                assert env.uri.startswith("http://127.0.0.1:")
                check_loopback_only(set(env.leftovers()), env.port)   # roscore, rosmaster, rosout
        assert _process_state() == inside_a
    assert _process_state() == before
    assert not a.leftovers() and not b.leftovers()


def test_stop_ends_processes_that_left_their_process_group(tmp_path):
    """A child that ignores SIGINT and SIGTERM and has started a grandchild in a session
    of its own (as the supervisor starts rosbag's recorder): stop() still ends both."""
    pid_file = tmp_path / "grandchild.pid"
    script = ("import signal, subprocess, sys, time\n"
              "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
              "signal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
              "p = subprocess.Popen(['sleep', '600'], start_new_session=True)\n"
              "open(sys.argv[1], 'w').write(str(p.pid))\n"
              "time.sleep(600)\n")
    env = RosEnv(log_dir=str(tmp_path / "ros"))
    env.start()
    try:
        child = env.run([sys.executable, "-c", script, str(pid_file)], "stubborn.log")
        wait_for(lambda: pid_file.exists() and pid_file.read_text(), 60, "the grandchild")
        grandchild = int(pid_file.read_text())
        assert process_alive(grandchild) and grandchild in env.leftovers()
    finally:
        env.stop()
    assert not left_running({child.pid, grandchild}, timeout=10.0)
    assert not env.leftovers()


# ------------------------------------------------------------ every entry point uses it
def _apf_modules(text):
    """Files of the apf_explorer modules ``text`` imports (``from apf_explorer.a import b``
    counts a and a.b; a bench/<name> script's ``run("<name>")`` counts bench.<name>, the
    module apf_explorer.bench.entry imports for it)."""
    names = re.findall(r"import\s+apf_explorer\.([\w.]+)", text)
    names += ["bench." + n for n in re.findall(r"""^\s*run\(["'](\w+)["']\)""", text, re.M)]
    for package, imported in re.findall(r"from\s+apf_explorer((?:\.\w+)*)\s+import\s+([\w, ]+)",
                                        text):
        package = package.lstrip(".")
        names += [package] if package else []
        names += [".".join(filter(None, (package, n.strip()))) for n in imported.split(",")]
    paths = []
    for name in names:
        base = os.path.join(PKG, "src", "apf_explorer", *name.split("."))
        paths += [p for p in (base + ".py", os.path.join(base, "__init__.py")) if os.path.exists(p)]
    return paths


def _read(path):
    with open(path, errors="replace") as fh:
        return fh.read()


def _imported_texts(path):
    """The text of ``path`` and of every apf_explorer module it imports, directly or
    through the modules it imports (e.g. bench/montecarlo -> bench.montecarlo ->
    bench.runner, which holds the RosEnv)."""
    texts, seen, todo = [], set(), [path]
    while todo:
        current = os.path.abspath(todo.pop())
        if current in seen:
            continue
        seen.add(current)
        text = _read(current)
        texts.append(text)
        todo.extend(_apf_modules(text))
    return texts


def test_every_entry_point_starts_ros_through_rosenv():
    """bench/*, the demo and the test fixture start ROS through RosEnv
    (itself or through the apf_explorer modules they import, at any depth); no other
    code starts a roscore or picks a master URI."""
    entry_points = [p for p in glob.glob(os.path.join(PKG, "bench", "*"))
                    if os.path.isfile(p) and os.access(p, os.X_OK)]
    entry_points += [os.path.join(PKG, "src", "apf_explorer", "demo.py"),
                     os.path.join(PKG, "test", "integration", "conftest.py")]
    for path in entry_points:
        texts = _imported_texts(path)
        # code that starts ROS (prose that names roslaunch, as errors.py's, does not)
        starts_ros = any(re.search(r"""\.launch\(|init_node\(|import roslaunch|roslaunch\.|"""
                                   r"""['"]roslaunch['"]|RosEnv""", t) for t in texts)
        if starts_ros:
            assert any("RosEnv(" in t for t in texts), "%s starts ROS without RosEnv" % path
    exempt = {os.path.join(PKG, "src", "apf_explorer", "testing", "rosenv.py"),
              os.path.join(PKG, "src", "apf_explorer", "errors.py"),   # names the default in a message
              os.path.abspath(__file__)}
    sources = [p for pattern in ("src/apf_explorer/**/*.py", "bench/*", "test/**/*.py")
               for p in glob.glob(os.path.join(PKG, pattern), recursive=True)
               if os.path.isfile(p) and os.path.abspath(p) not in exempt]
    for path in sources:
        text = _read(path)
        # a command line that starts with roscore/rosmaster, a master URI set to a literal
        assert not re.search(r"""\[\s*['"](?:roscore|rosmaster)['"]|"""
                             r"""ROS_MASTER_URI['"]?\]?\s*[:=,]\s*['"]|:11311""", text), \
            "%s starts a master or picks a master URI itself" % path
