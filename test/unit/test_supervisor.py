"""Mission supervisor's ROS-free parts: run folder name, record topic list, summary table,
the outcome taken from the navigation's result record (never its status line), the node
errors it picks up (its own launch's only, on a fake master), whether the mission started, and the
result of a mission that never started."""
import json
import os
import subprocess
import threading
import types

import pytest

from apf_explorer import supervisor
from apf_explorer.errors import UserError, node_error_key

RECORD_YAML = os.path.join(os.path.dirname(__file__), "..", "..", "config", "record.yaml")


def test_default_run_dir_is_dated_under_runs():
    path = supervisor.default_run_dir(now=0)
    assert os.path.basename(os.path.dirname(path)) == "runs"
    assert len(os.path.basename(path)) == len("19700101-000000")


def test_record_topics_checked(tmp_path):
    topics = supervisor.checked_record_topics(RECORD_YAML)
    assert "/odom" in topics and "/ground_truth/odom" in topics
    assert "/camera/rgb/image_raw" not in topics
    assert "/camera/rgb/image_raw" in supervisor.checked_record_topics(RECORD_YAML, images=True)
    bad = tmp_path / "bad.yaml"
    bad.write_text("topics: [odom]\n")
    with pytest.raises(UserError, match="absolute topic names"):
        supervisor.checked_record_topics(str(bad))


def test_summary_table_lists_the_key_figures():
    lines = supervisor.summary_table({"outcome": "found", "target_id": 8, "sim_time_s": 166.9,
                                      "local_minima": 0, "contacts": 0})
    text = "\n".join(lines)
    assert "found" in text and "166.9" in text and "contacts" in text
    assert len({len(line) for line in lines}) == 1        # an aligned table


@pytest.mark.parametrize("status", [
    "done room=room3: found 8 in room3, back at base",
    "done room=-: 99 not found in any room, back at base",
    "done room=room2: aborted: time limit of 900 s (simulated) reached",
    "transit room=room1: going to room1 (7.80, -2.50)",
])
def test_outcome_from_the_result_record_never_from_the_status_line(tmp_path, status):
    # issue 16: the status line is for people; without a record the mission is aborted
    sup = bare_supervisor(tmp_path, status, sim_time=12.5)
    result = sup._result_from_navigation("gone")
    assert result["outcome"] == "aborted"
    assert result["reason"] == "gone (no result record; last status: %s)" % status
    (tmp_path / "navigation_result.json").write_text('{"outcome": "found", "sim_time_s": 3}')
    assert sup._result_from_navigation("gone") == {"outcome": "found", "sim_time_s": 3}
    (tmp_path / "navigation_result.json").write_text('{"outcome": "won", "sim_time_s": 3}')
    assert sup._result_from_navigation("gone")["outcome"] == "aborted"


def test_result_topic_record_is_checked(tmp_path):
    sup = bare_supervisor(tmp_path, "done room=-: x", sim_time=1.0)
    warnings = []
    sup.result, sup.rospy.logwarn = None, warnings.append
    for bad in ("not json", '{"reason": "no outcome"}', '{"outcome": "won"}',
                '{"outcome": "found", "ids_seen": 3}'):
        sup._on_result(types.SimpleNamespace(data=bad))
    assert sup.result is None and len(warnings) == 4
    assert all(w.startswith("mission_supervisor: mission result: ") for w in warnings)
    sup._on_result(types.SimpleNamespace(data='{"outcome": "not_found", "reason": "r"}'))
    assert sup.result == {"outcome": "not_found", "reason": "r"}


# -- node errors, the mission's start, and the results of a mission that did not run -----


def bare_supervisor(tmp_path, status=supervisor.NOT_STARTED, sim_time=0.0, launch_pid=None,
                    start_wall=0.0):
    """A Supervisor without ROS: only what the methods under test read."""
    sup = supervisor.Supervisor.__new__(supervisor.Supervisor)
    sup.__dict__.update(
        run_dir=str(tmp_path), status=status, _lock=threading.Lock(), node_error=None,
        _launch_pid=launch_pid, _start_wall=start_wall, _recorder=None, bag=None, tty=False,
        contacts=0, rospy=types.SimpleNamespace(get_time=lambda: sim_time,
                                                get_name=lambda: "/mission_supervisor",
                                                is_shutdown=lambda: False))
    return sup


def leave(master, node, launch_pid, t, message="bad"):
    """The record errors.report_node_error leaves for ``node``, put on the fake master."""
    prog = node.strip("/")
    master("/test").setParam(node_error_key(node), {
        "node": node, "prog": prog, "message": "%s: %s" % (prog, message),
        "launch_pid": launch_pid, "time": t})


def test_node_errors_of_this_launch_only(tmp_path, master):
    sup = bare_supervisor(tmp_path, launch_pid=100)
    assert sup._check_node_errors() is None                  # none yet
    leave(master, "/odometry", 200, 1.0)                     # another launch's
    leave(master, "/mission_supervisor", 100, 2.0)           # its own (an earlier run)
    assert sup._check_node_errors() is None
    leave(master, "/sim", 100, 5.0, "world.sdf: no such world file")
    leave(master, "/aruco", 100, 6.0)
    assert sup._check_node_errors()["node"] == "/sim"        # the first one of the launch
    leave(master, "/mapping", 100, 3.0)                      # older, but seen later: kept
    assert sup._check_node_errors()["message"] == "sim: world.sdf: no such world file"


def test_node_errors_without_a_launch_count_from_the_start(tmp_path, master):
    # started by rosrun (no roslaunch parent): errors left before it started are old
    sup = bare_supervisor(tmp_path, launch_pid=None, start_wall=10.0)
    leave(master, "/sim", 1, 5.0)
    assert sup._check_node_errors() is None
    leave(master, "/odometry", 2, 12.0)
    assert sup._check_node_errors()["node"] == "/odometry"
    master.online = False                                    # the first error stays
    assert sup._check_node_errors()["node"] == "/odometry"


@pytest.mark.parametrize("status,sim_time,started", [
    (supervisor.NOT_STARTED, 5.0, False),      # navigation not up (still at its prompt)
    ("start room=-: waiting for odometry and lidar", 0.0, False),   # time does not run
    ("transit room=room1: going to room1 (7.80, -2.50)", 0.5, True),
])
def test_mission_started(tmp_path, status, sim_time, started):
    assert bare_supervisor(tmp_path, status, sim_time).mission_started() is started


def test_result_from_error_names_the_node_and_the_line(tmp_path):
    sup = bare_supervisor(tmp_path, sim_time=12.34567)
    result = sup._result_from_error({"node": "/sim", "message": "sim: x.world: no such world "
                                     "file", "launch_pid": 1, "time": 0.0})
    assert result == {"outcome": "aborted", "reason": "sim: x.world: no such world file",
                      "failed_node": "/sim", "sim_time_s": 12.346}


def test_unstarted_mission_leaves_only_result_json(tmp_path, capsys):
    """No bag (the recorder is stopped and what it began is removed), no map, no report:
    result.json with mission_started false, one line, exit status 1."""
    sup = bare_supervisor(tmp_path)
    sup.bag = str(tmp_path / "mission.bag")
    (tmp_path / "mission.bag").write_bytes(b"#ROSBAG V2.0\n")    # closed at once, empty
    (tmp_path / "rosbag.log").write_text("")
    sup._recorder = subprocess.Popen(["sleep", "60"], start_new_session=True)
    recorder = sup._recorder
    status = sup.finish({"outcome": "aborted", "reason": "navigation: ~k_a='x': expected a "
                         "number", "sim_time_s": 0.0})
    assert status == 1
    assert recorder.poll() is not None                         # stopped
    assert sorted(os.listdir(tmp_path)) == ["result.json"]
    with open(tmp_path / "result.json") as fh:
        result = json.load(fh)
    assert result["outcome"] == "aborted" and result["mission_started"] is False
    assert result["contacts"] == 0 and result["run_dir"] == str(tmp_path)
    out = capsys.readouterr().out.splitlines()
    assert out == ["mission aborted before it started: navigation: ~k_a='x': expected a "
                   "number (wrote %s)" % (tmp_path / "result.json")]
