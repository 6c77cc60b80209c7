"""Integration (issue 18): campaigns on Dask distributed, with whole short missions
(marker 582 in room 1: in test/integration/data/tiny.world, a one-room world whose
mission takes ~8 s simulated, and in generated world 3, where it is read on entering
room 1, ~25 s of wall time: long enough to kill a worker in mid-mission).

- a small campaign (2 worlds x 2 parameter sets of the APF's k_a) on a LocalCluster of
  2 workers: every run done and scored, each with its own overlay, its row in the table
  and its record, the report with the swept parameter's figure, nothing left running;
- a worker SIGKILLed mid-mission: the run is run again (attempt 2) and the campaign
  completes; the killed attempt's ROS processes are gone (its mission process saw its
  worker go and stopped its master and launch);
- a campaign interrupted as Ctrl-C does (SIGINT to the runner's process group) after
  its first run: exit 130, nothing left running; run again, it runs only the other.

The runner runs as ``python -m apf_explorer.campaign run`` in a session of its own.
"""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from apf_explorer.campaign.store import Store
from apf_explorer.campaign.task import RUN_ENV, SESSION_ENV
from apf_explorer.testing.rosenv import process_alive, processes_with_env, wait_gone

PKG = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TINY = os.path.join(PKG, "test", "integration", "data", "tiny.world")
WAIT = 600.0          # [s wall] a whole campaign, generous: the machine is shared
SHORT_WORLD = 3       # generated world seed: 582 is read on entering room 1 (~21 s sim)


def campaign_file(tmp_path, body):
    path = tmp_path / "campaign.yaml"
    path.write_text(body)
    return str(path)


def start_runner(campaign, out, *extra):
    log = open(os.path.join(os.path.dirname(out), "runner.log"), "ab")
    proc = subprocess.Popen([sys.executable, "-m", "apf_explorer.campaign", "run", campaign,
                             "--out", out, "--no-report"] + list(extra),
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    proc.log_path = log.name
    return proc


def runner_output(proc):
    with open(proc.log_path, errors="replace") as fh:
        return fh.read()


def wait_for(predicate, timeout, what, proc=None):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            pytest.fail("the runner ended (%s) before %s:\n%s" % (
                proc.returncode, what, runner_output(proc)[-3000:]))
        time.sleep(0.5)
    pytest.fail("timed out waiting for %s" % what)


def _cmdline(pid):
    try:
        with open("/proc/%d/cmdline" % pid, "rb") as fh:
            return fh.read().split(b"\0")
    except OSError:
        return []


def mission_running(session_run):
    """The pids carrying ``APF_CAMPAIGN_RUN=session_run`` once its roslaunch is up and the
    navigation node has started (the mission under way), else []."""
    pids = processes_with_env(RUN_ENV, session_run)
    names = b" ".join(b" ".join(_cmdline(p)) for p in pids)
    return pids if b"roslaunch" in names and b"navigation" in names else []


def session_of(store, name):
    starts = [e for e in store.attempts(name) if e["event"] == "start"]
    return starts[-1]["session"] if starts else None


def finish(proc, timeout=WAIT):
    try:
        return proc.wait(timeout)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)


def nothing_left(session):
    left = wait_gone(processes_with_env(SESSION_ENV, session), 30.0)
    assert not left, "left running: %s" % [b" ".join(_cmdline(p)) for p in left]


def test_small_campaign_two_worlds_two_parameter_sets_on_two_workers(tmp_path):
    campaign = campaign_file(tmp_path, """
name: small
markers: [582]
worlds:
  - file: %s
  - generated: {seeds: [%d]}
parameters:
  grid:
    mobile_navigation_node: {k_a: [1.5, 1.7]}
""" % (TINY, SHORT_WORLD))
    out = str(tmp_path / "out")
    proc = start_runner(campaign, out, "--workers", "2")
    assert finish(proc) == 0, runner_output(proc)[-3000:]
    store = Store(out)
    names = ["tiny_p0", "tiny_p1", "gen_s3_p0", "gen_s3_p1"]
    records = {n: store.record(n) for n in names}
    for name, rec in records.items():
        assert rec["status"] == "done" and rec["attempt"] == 1, (name, rec.get("error"))
        assert rec["success"], (name, rec["failures"])
        assert rec["outcome"] == "found" and rec["found_in_room"] == "room1"
        # the parameter set reached the launch as its config:= overlay
        k_a = {"p0": 1.5, "p1": 1.7}[rec["param_set"]]
        import yaml
        overlay = yaml.safe_load(open(os.path.join(rec["run_dir"], "config.yaml")))
        assert overlay["mobile_navigation_node"] == {"k_a": k_a}
        assert overlay["mission_supervisor"] == {"analyze": False}
    assert sorted(r["run"] for r in store.table()) == sorted(names)
    assert len({records[n]["session"] for n in names}) == 1
    nothing_left(records[names[0]]["session"])
    # the report
    rc = subprocess.run([sys.executable, "-m", "apf_explorer.campaign", "report", out],
                        capture_output=True, text=True, timeout=300)
    assert rc.returncode == 0, rc.stderr
    report = json.load(open(os.path.join(out, "report.json")))
    assert report["done"] == 4 and not report["errors"] and not report["not_run"]
    assert list(report["sweeps"]) == ["mobile_navigation_node/k_a"]
    assert [r["runs"] for r in report["sweeps"]["mobile_navigation_node/k_a"]] == [2, 2]
    md = open(os.path.join(out, "report.md")).read()
    assert "sweep_mobile_navigation_node_k_a.png" in md and "95 % Wilson" in md
    assert os.path.exists(os.path.join(out, "sweep_mobile_navigation_node_k_a.png"))
    assert os.path.exists(os.path.join(out, "distributions.png"))


def test_a_worker_killed_mid_mission_is_retried_and_the_campaign_completes(tmp_path):
    campaign = campaign_file(tmp_path, """
name: kill
markers: [582]
worlds:
  - generated: {seeds: [%d]}
""" % SHORT_WORLD)
    out = str(tmp_path / "out")
    store = Store(out)
    proc = start_runner(campaign, out, "--workers", "2")
    session = wait_for(lambda: session_of(store, "gen_s3"), 180, "the run to start", proc)
    first = wait_for(lambda: mission_running("%s:gen_s3" % session), 180,
                     "the mission to run", proc)
    mission = [p for p in first if b"apf_explorer.campaign.task" in _cmdline(p)]
    assert len(mission) == 1, [_cmdline(p) for p in first]
    with open("/proc/%d/stat" % mission[0]) as fh:
        worker = int(fh.read().rsplit(")", 1)[1].split()[1])
    assert b"distributed" in b" ".join(_cmdline(worker)) or b"spawn" in b" ".join(
        _cmdline(worker)), _cmdline(worker)
    time.sleep(3.0)                      # well inside the mission (~25 s of wall time)
    os.kill(worker, signal.SIGKILL)
    # the killed attempt's ROS processes end without their worker
    left = wait_gone(first, 60.0)
    assert not left, "left running after the worker died: %s" % [_cmdline(p) for p in left]
    assert finish(proc) == 0, runner_output(proc)[-3000:]
    rec = store.record("gen_s3")
    assert rec["status"] == "done" and rec["success"], rec["failures"]
    assert rec["attempt"] == 2 and rec["session"] == session
    events = [(e["attempt"], e["event"]) for e in store.attempts("gen_s3")]
    assert events == [(1, "start"), (2, "start"), (2, "end")]
    assert os.path.isdir(os.path.join(out, "lost", "gen_s3-%s-1" % session))
    assert [r["attempt"] for r in store.table()] == ["2"]
    nothing_left(session)


def test_an_interrupted_campaign_resumes_without_running_finished_missions(tmp_path):
    campaign = campaign_file(tmp_path, """
name: resume
markers: [582]
worlds:
  - file: %s
parameters:
  sets:
    - {}
    - {mobile_navigation_node: {k_a: 1.6}}
""" % TINY)
    out = str(tmp_path / "out")
    store = Store(out)
    proc = start_runner(campaign, out, "--workers", "1")
    wait_for(lambda: store.finished("tiny_p0"), WAIT, "the first run to finish", proc)
    session = session_of(store, "tiny_p0")
    wait_for(lambda: mission_running("%s:tiny_p1" % session), 180,
             "the second mission to run", proc)
    first = store.record("tiny_p0")
    os.killpg(proc.pid, signal.SIGINT)             # Ctrl-C in the runner's terminal
    assert finish(proc, 120) == 130, runner_output(proc)[-3000:]
    nothing_left(session)
    assert not store.finished("tiny_p1")
    # run again: only the interrupted run
    proc = start_runner(campaign, out, "--workers", "1")
    assert finish(proc) == 0, runner_output(proc)[-3000:]
    assert "1 done before, 1 to run" in runner_output(proc)
    assert store.record("tiny_p0") == first           # not run again
    assert [e["event"] for e in store.attempts("tiny_p0")] == ["start", "end"]
    second = store.record("tiny_p1")
    assert second["status"] == "done" and second["success"], second["failures"]
    assert second["session"] != session
    rows = store.table()
    assert rows[0]["run"] == "tiny_p0" and rows[-1]["run"] == "tiny_p1"
    assert rows[-1]["status"] == "done" and sum(r["run"] == "tiny_p0" for r in rows) == 1
    nothing_left(second["session"])
