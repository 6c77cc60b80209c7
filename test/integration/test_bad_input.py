"""Integration (issue 9, bad input): a marker id, a world file or a parameter that the
nodes refuse ends the run with one line naming the value and what is accepted, the
launch ends by itself, no node is left running, the run folder's result.json says
``aborted`` with that line as the reason, and the demo wrapper exits non-zero.

- marker ids ``abc``, ``-1``, ``5000`` and ``ask`` (the way to leave it empty on
  roslaunch's command line, which drops ``marker_id:=``) with stdin not a terminal,
  through launch/mission.launch; the same ids and the empty one through the demo;
- the interactive prompt (a pty) asks again after every answer that is not an id;
- a missing, a malformed and an unsupported world through mission.launch, a missing one
  through the demo;
- one bad parameter per node (a negative rate, a gain of the wrong type, an unknown
  choice, the fault injector without its schedule), through rosrun, and one through
  mission.launch for a node that is not required (the supervisor still ends the launch).

Only generous wall-clock timeouts; the wall times are printed (pytest -s), not asserted.
"""
import json
import os
import pty
import select
import subprocess
import sys
import time

import pytest

from apf_explorer.errors import node_errors
from apf_explorer.testing.rosenv import descendants, processes_with_env, wait_gone

PKG = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DATA = os.path.join(PKG, "test", "unit", "data")
LAUNCH_TIMEOUT = 300.0     # [s wall] for a launch that should end by itself within seconds
ACCEPTED_IDS = "0..1023"   # what every marker-id message names as accepted
PROMPT = "Set the id to search among"


# ----------------------------------------------------------------------------- helpers
def session_processes(env):
    """Processes of the session's ROS environment other than its roscore."""
    master = env._master.pid if env._master is not None else -1
    return set(processes_with_env("APF_ROSENV", env.id)) - descendants(master) - {master}


def error_lines(text, prog):
    return [line.strip() for line in text.splitlines() if line.strip().startswith(prog + ": error:")]


def run_mission_launch(env, tmp_path, name, **args):
    """mission.launch until it ends by itself; returns (log text, result or None, run_dir)."""
    before = session_processes(env)
    run_dir = str(tmp_path / name)
    launch_args = dict(real_time_factor="0", run_dir=run_dir)
    launch_args.update(args)
    start = time.monotonic()
    launch = env.launch("mission.launch", log_name="bad_input_%s.log" % name, **launch_args)
    try:
        launch.wait(LAUNCH_TIMEOUT)
    except subprocess.TimeoutExpired:
        env.terminate(launch)
        pytest.fail("mission.launch %s did not end by itself within %.0f s; see %s"
                    % (args, LAUNCH_TIMEOUT, launch.log_path))
    print("\n%s: mission.launch ended after %.1f s wall" % (name, time.monotonic() - start))
    left = wait_gone(session_processes(env) - before, timeout=20.0)
    assert not left, "processes left after the launch ended: %s" % sorted(left)
    with open(launch.log_path, errors="replace") as fh:
        text = fh.read()
    path = os.path.join(run_dir, "result.json")
    result = None
    if os.path.exists(path):
        with open(path) as fh:
            result = json.load(fh)
    return text, result, run_dir


def assert_aborted_before_start(result, run_dir, line):
    """result.json says aborted with the node's line; nothing else claims anything."""
    assert result is not None, "no result.json in %s" % run_dir
    assert result["outcome"] == "aborted" and result["mission_started"] is False, result
    assert result["reason"] == line.replace(": error: ", ": ", 1), result
    for name in ("mission.bag", "mission.bag.active", "map.pgm", "report.md"):
        assert not os.path.exists(os.path.join(run_dir, name)), name


def run_demo(tmp_path, *args, timeout=LAUNCH_TIMEOUT):
    proc = subprocess.run([sys.executable, "-m", "apf_explorer.demo"] + list(args),
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)
    return proc.returncode, proc.stdout, proc.stderr


# ---------------------------------------------------------------- marker id: launch
@pytest.mark.parametrize("value,expected", [
    ("abc", "~marker_id='abc': not an integer"),
    ("-1", "~marker_id=-1: out of range"),
    ("5000", "~marker_id=5000: out of range"),
    ("ask", "not a terminal"),          # empty on roslaunch's command line = ask
])
def test_marker_id_through_mission_launch(ros_env, tmp_path, value, expected):
    text, result, run_dir = run_mission_launch(ros_env, tmp_path, "id_%s" % value.strip("-"),
                                               marker_id=value)
    lines = error_lines(text, "navigation")
    assert len(lines) == 1, text[-3000:]
    assert expected in lines[0] and ACCEPTED_IDS in lines[0], lines[0]
    assert_aborted_before_start(result, run_dir, lines[0])
    assert result["failed_node"] == "/mobile_navigation_node"


# ------------------------------------------------------------------ marker id: demo
@pytest.mark.parametrize("value,expected", [
    ("abc", "--marker-id='abc': not an integer"),
    ("-1", "--marker-id=-1: out of range"),
    ("5000", "--marker-id=5000: out of range"),
    ("", "--marker-id='': the demo runs headless and cannot ask"),
])
def test_marker_id_through_the_demo(tmp_path, value, expected):
    run_dir = tmp_path / "run"
    status, _, err = run_demo(tmp_path, "--marker-id", value, "--run-dir", str(run_dir),
                              timeout=120)
    assert status == 2, err
    assert err.splitlines() == [err.strip()] and err.startswith("demo: error: "), err
    assert expected in err and ACCEPTED_IDS in err, err
    assert not run_dir.exists()        # refused before anything started


# ------------------------------------------------------------- the interactive prompt
def _read_until(fd, pred, timeout, chunks):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([fd], [], [], 0.5)
        if ready:
            try:
                data = os.read(fd, 65536)
            except OSError:          # the other side closed
                return pred("".join(chunks))
            chunks.append(data.decode(errors="replace"))
            if pred("".join(chunks)):
                return True
    return False


def test_prompt_asks_again_until_an_id(ros_env, tmp_path):
    """marker_id:=ask on a terminal (a pty): abc, 5000 and an empty line are refused with
    one line each and the question comes again; 26 is taken."""
    master, slave = pty.openpty()
    launch = subprocess.Popen(
        ["roslaunch", "apf_explorer", "mission.launch", "marker_id:=ask", "real_time_factor:=0",
         "run_dir:=%s" % (tmp_path / "prompt")],
        stdin=slave, stdout=slave, stderr=slave, env=ros_env.env, start_new_session=True)
    os.close(slave)
    chunks = []
    try:
        assert _read_until(master, lambda s: PROMPT in s, 180, chunks), "".join(chunks)[-2000:]
        for n, answer in enumerate(("abc", "5000", ""), start=2):
            os.write(master, (answer + "\n").encode())
            assert _read_until(master, lambda s: s.count(PROMPT) >= n, 60, chunks), \
                "".join(chunks)[-2000:]
        os.write(master, b"26\n")
        assert _read_until(master, lambda s: "target id 26" in s, 60, chunks), \
            "".join(chunks)[-2000:]
    finally:
        ros_env.terminate(launch)
        _read_until(master, lambda s: False, 1, chunks)
        os.close(master)
    out = "".join(chunks).replace("\r", "")
    refusals = [l for l in out.splitlines() if l.startswith("answer=")]
    assert refusals == [
        "answer='abc': not an integer; expected an integer id in 0..1023 (DICT_ARUCO_ORIGINAL)",
        "answer=5000: out of range; expected an integer id in 0..1023 (DICT_ARUCO_ORIGINAL)",
        "answer='': not an integer; expected an integer id in 0..1023 (DICT_ARUCO_ORIGINAL)",
    ], out[-3000:]
    # the supervisor's progress line, drawn in place on a terminal, waits for the answer
    before_answer = out.split("26\n", 1)[0]
    assert "[mission]" not in before_answer, before_answer[-2000:]


# --------------------------------------------------------------------------- worlds
@pytest.mark.parametrize("kind,world,expected", [
    ("missing", "/nonexistent/none.world", "no such world file"),
    ("malformed", os.path.join(DATA, "malformed_xml.world"), "XML: mismatched tag"),
    ("unsupported", os.path.join(DATA, "include.world"), "<include>: unsupported element"),
])
def test_bad_world_through_mission_launch(ros_env, tmp_path, kind, world, expected):
    text, result, run_dir = run_mission_launch(ros_env, tmp_path, "world_%s" % kind,
                                               world=world, marker_id="8")
    lines = error_lines(text, "sim")
    assert len(lines) == 1, text[-3000:]
    assert lines[0].startswith("sim: error: %s" % world) and expected in lines[0], lines[0]
    assert_aborted_before_start(result, run_dir, lines[0])
    assert result["failed_node"] == "/sim"


def test_bad_world_through_the_demo(tmp_path):
    run_dir = tmp_path / "run"
    world = str(tmp_path / "none.world")
    status, out, err = run_demo(tmp_path, "--world", world, "--run-dir", str(run_dir))
    assert status == 2, out[-2000:] + err
    assert err.splitlines() == ["demo: error: sim: %s: no such world file" % world], err
    with open(run_dir / "result.json") as fh:
        result = json.load(fh)
    assert result["outcome"] == "aborted" and "no such world file" in result["reason"], result


# ------------------------------------------------------------------ node parameters
NODE_CASES = [   # (executable, arguments, what the line names, exit status)
    ("sim", ["_scan_rate:=-5"], "~scan_rate=-5.0: expected > 0", 2),
    ("sim", ["_lockstep_frame_topics:=[/a/processed]", "_lockstep_topics:=[/odom, /a/processed]"],
     "parameters lockstep_topics and lockstep_frame_topics both list /a/processed", 2),
    ("odometry", ["_wheel_radius:=abc"], "~wheel_radius='abc': expected a number", 2),
    ("aruco_marker_publisher", ["_corner_refinement:=XYZ"],
     "~corner_refinement='XYZ': expected one of 'NONE', 'SUBPIX', 'CONTOUR', 'APRILTAG'", 2),
    ("navigation", ["_k_a:=strong"], "~k_a='strong': expected a number", 2),
    ("navigation", ["_profile:=fast"], "~profile='fast': expected one of 'default', 'report'", 2),
    ("slam_gmapping", ["_map_update_interval:=-1"], "~map_update_interval=-1.0: expected > 0", 2),
    ("path_publisher", ["_rate:=-2"], "~rate=-2.0: expected > 0", 2),
    ("fault_injector", ["_rate:=100"],          # no ~schedule
     "parameter ~schedule is empty: expected the path of a fault schedule YAML", 2),
    ("fault_injector", ["_rate:=-1", "_schedule:=/nonexistent/faults.yaml"],
     "~rate=-1.0: expected > 0", 2),
    ("mission_supervisor", ["_record:=maybe"], "~record='maybe': expected true or false", 2),
    ("map_saver", ["--occ", "high"], "threshold_occupied (--occ): expected an integer, got 'high'", 1),
    ("bench/square", ["--real-time-factor", "-1"], "--real-time-factor=-1.0: expected a number >= 0", 2),
]


@pytest.mark.parametrize("node,args,expected,status", NODE_CASES,
                         ids=["%s%s" % (c[0], c[1][0]) for c in NODE_CASES])
def test_bad_parameter_is_one_line_and_nonzero(ros_env, node, args, expected, status):
    # a name per case: a private parameter a case set stays on the master
    name = "bad_%s_%d_%d" % (node, os.getpid(), NODE_CASES.index((node, args, expected, status)))
    ros_args = ["__name:=%s" % name] if args[0].startswith("_") else []
    command = [os.path.join(PKG, node)] if node.startswith("bench/") else [
        "rosrun", "apf_explorer", node]
    proc = subprocess.run(command + args + ros_args, env=ros_env.env,
                          capture_output=True, text=True, timeout=120,
                          stdin=subprocess.DEVNULL)
    lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert proc.returncode == status, proc.stderr
    assert len(lines) == 1 and expected in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    if ros_args:     # a node started as roslaunch does leaves its line for the supervisor
        records = [r for r in node_errors() if r["node"] == "/" + name]
        assert records and records[-1]["message"] == lines[0].replace(": error: ", ": ", 1)


def test_bad_parameter_of_a_node_that_is_not_required_ends_the_launch(ros_env, tmp_path):
    """The odometry node is not required in mission.launch; its refusal still ends the
    launch, through the supervisor, with the line as the reason."""
    text, result, run_dir = run_mission_launch(ros_env, tmp_path, "odometry_foo",
                                               odometry="foo", marker_id="8")
    lines = error_lines(text, "odometry")
    assert len(lines) == 1 and "~yaw_source='foo': expected one of 'imu', 'encoders'" in lines[0], \
        text[-3000:]
    assert result is not None and result["outcome"] == "aborted", result
    assert result["reason"] == lines[0].replace(": error: ", ": ", 1)
    assert result["failed_node"] == "/odometry"
