"""apf_explorer.errors without ROS: argparse's one-line error, the node name roslaunch
gave a process, and the node errors left on the parameter server (report_node_error,
node_errors) with a fake ``rosgraph`` standing in for the master."""
import os
import socket
import sys
import types

import pytest

from apf_explorer import errors
from apf_explorer.errors import (NODE_ERRORS_PARAM, ArgumentParser, launched_node_name,
                                 node_error_key, node_errors, report_node_error)


FAKE_URI = "http://127.0.0.1:1"        # never contacted: the fake master stands in
URI = dict(ROS_MASTER_URI=FAKE_URI)


# --------------------------------------------------------------------- one-line errors
def test_argument_parser_errors_are_one_line(capsys):
    parser = ArgumentParser(prog="tool")
    parser.add_argument("--rate", type=float)
    with pytest.raises(SystemExit) as exc:
        parser.parse_args(["--rate", "fast"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.splitlines() == ["tool: error: argument --rate: invalid float value: 'fast'"]


def test_launched_node_name_comes_from_roslaunch_arguments():
    assert launched_node_name(["x", "__name:=sim", "__log:=/l"], {}) == "/sim"
    assert launched_node_name(["x", "__name:=slam_gmapping"], {"ROS_NAMESPACE": "/cmp/"}) \
        == "/cmp/slam_gmapping"
    assert launched_node_name(["x", "_rate:=3"], {}) is None
    assert launched_node_name(["x", "__name:="], {}) is None
    assert node_error_key("/cmp/slam_gmapping") == "/mission/node_errors/cmp__slam_gmapping"


# ------------------------------------------------------------- errors left on the master
def test_report_node_error_records_the_line_for_the_supervisor(master, monkeypatch):
    monkeypatch.setattr(os, "getppid", lambda: 4242)
    old_timeout = socket.getdefaulttimeout()
    assert report_node_error("sim", "world.sdf: no such world file",
                             ["sim", "__name:=sim"], dict(URI, ROS_NAMESPACE="cmp"), timeout=1.5)
    record = master.store["mission"]["node_errors"]["cmp__sim"]
    assert record["node"] == "/cmp/sim" and record["prog"] == "sim"
    assert record["message"] == "sim: world.sdf: no such world file"
    assert record["launch_pid"] == 4242 and isinstance(record["time"], float)
    # it talked to the environment's master as the node, with the short timeout, and
    # put the process's default timeout back
    assert master.calls == [("set", "/cmp/sim", URI["ROS_MASTER_URI"], 1.5)]
    assert socket.getdefaulttimeout() == old_timeout


def test_report_node_error_is_best_effort(master):
    # not a launched node, or no master URI: nothing is tried
    assert not report_node_error("tool", "bad", ["tool", "--x"], URI)
    assert not report_node_error("sim", "bad", ["sim", "__name:=sim"], {})
    assert master.calls == []
    # the master is gone: False, no exception
    master.online = False
    assert not report_node_error("sim", "bad", ["sim", "__name:=sim"], URI)
    assert master.store == {}


def test_node_errors_oldest_first_and_by_launch(master, monkeypatch):
    assert node_errors() == []                   # nothing recorded yet (the key is unset)
    clock = iter([100.0, 50.0, 75.0])
    monkeypatch.setattr(errors, "time", types.SimpleNamespace(time=lambda: next(clock)))
    for name, ppid in (("sim", 1), ("odometry", 2), ("navigation", 1)):
        monkeypatch.setattr(os, "getppid", lambda p=ppid: p)
        assert report_node_error(name, "bad %s" % name, [name, "__name:=" + name], URI)
    assert [r["node"] for r in node_errors()] == ["/odometry", "/navigation", "/sim"]
    assert [r["node"] for r in node_errors(launch_pid=1)] == ["/navigation", "/sim"]
    assert node_errors(launch_pid=3) == []
    # a foreign value under the namespace is not an error record
    master.store["mission"]["node_errors"]["junk"] = "text"
    assert len(node_errors()) == 3
    master.store["mission"]["node_errors"] = "not a namespace"
    assert node_errors() == []
    master.online = False
    assert node_errors() == []
    assert NODE_ERRORS_PARAM == "/mission/node_errors"


def test_run_main_user_error_is_one_line_exit_2_and_recorded(master, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["odometry", "__name:=odometry"])
    monkeypatch.setenv("ROS_MASTER_URI", URI["ROS_MASTER_URI"])

    def main():
        raise errors.UserError("parameter ~rate=-1.0: expected > 0")
    with pytest.raises(SystemExit) as exc:
        errors.run_main(main, "odometry")
    assert exc.value.code == 2
    assert capsys.readouterr().err == "odometry: error: parameter ~rate=-1.0: expected > 0\n"
    assert [r["message"] for r in node_errors()] == ["odometry: parameter ~rate=-1.0: "
                                                      "expected > 0"]
