"""bench/rtf's figures are the machine's own (issue 13): over its window, the CPU of the
stack's processes plus the benchmark's own agrees with the busy time the kernel counted
for the whole machine (/proc/stat), less what the machine's other processes were seen to
use in the window, within 10 %; and the budget table covers every row.

A short window of the full mission stack (marker 8, recording on). The other processes
are taken out so that a load beside the suite (a CI machine's) does not fail it; a node
missing from the table still does (it is below the launch, so not among the others). The goals
themselves (0.6 CPU s per simulated s, a real-time factor of 3) are the benchmark's
verdict, not this test's: it asserts only what holds on any machine."""
import json
import os
import subprocess
import sys

import pytest

from apf_explorer.bench import perf

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
WALL_LIMIT = 900.0          # [s] wall-clock timeout only


@pytest.mark.serial          # the whole machine's busy time: nothing else may run beside it
def test_rtf_rows_agree_with_the_machines_accounting(tmp_path):
    out = tmp_path / "rtf.json"
    proc = subprocess.run(
        [sys.executable, os.path.join(ROOT, "bench", "rtf"), "--record", "--warmup", "3",
         "--duration", "10", "--out", str(out)],
        stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=WALL_LIMIT)
    assert proc.returncode in (0, 1), proc.stderr[-2000:]    # 1: a goal missed
    assert "budget group" in proc.stdout and "machine accounting" in proc.stdout
    result = json.loads(out.read_text())
    assert result["sim_seconds"] >= 9.5
    assert result["machine_busy_cpu_s"] > 0
    assert abs(result["accounting"] - 1.0) <= perf.ACCOUNTING_TOLERANCE, (
        result["accounting"], result["machine_busy_cpu_s"], result["bench_cpu_s"],
        [(n["node"], n["cpu_s"]) for n in result["nodes"]])
    grouped = sum(b["cpu_per_sim_s"] for b in result["budgets"])
    assert abs(grouped - result["total_cpu_per_sim_s"]) < 1e-9
    assert {n["node"] for n in result["nodes"]} == {
        label for b in result["budgets"] for label in b["rows"]}
    assert (proc.returncode == 1) == bool(result["missed"])


def test_profile_writes_a_flame_graph_and_the_top_functions_of_every_python_node(tmp_path):
    """bench/rtf --profile: py-spy on each Python node through the window; the profiles,
    their flame graphs and the printed top functions (the figures need no idle machine)."""
    import xml.etree.ElementTree as ET
    from apf_explorer.bench import profile
    out = tmp_path / "rtf.json"
    proc = subprocess.run(
        [sys.executable, os.path.join(ROOT, "bench", "rtf"), "--warmup", "3",
         "--duration", "5", "--profile", "--out", str(out)],
        stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=WALL_LIMIT)
    assert proc.returncode in (0, 1), proc.stderr[-2000:]
    result = json.loads(out.read_text())
    profiles = result["profiles"]
    # the simulator is busy through any window; a node that py-spy saw idle in every
    # sample of this short window (the odometry on a loaded CI machine: its one
    # receiving thread waits in select between messages) is noted as idle instead
    assert "sim" in profiles, (profiles, result["notes"])
    for node in ("odometry", "slam_gmapping", "mobile_navigation_node"):
        assert node in profiles or "%s: no samples (idle through the window)" % node \
            in result["notes"], (node, profiles, result["notes"])
    assert any(n.startswith("robot_state_publisher: not a CPython process")
               for n in result["notes"]), result["notes"]
    for label, path in profiles.items():
        assert os.path.dirname(path) == os.path.join(result["logs"], "profile")
        stacks = profile.read_collapsed(path)
        assert sum(stacks.values()) > 0, label
        with open(path[:-4] + ".svg") as fh:
            ET.fromstring(fh.read())
        assert "\n%s: %d samples\n" % (label, sum(stacks.values())) in proc.stdout
    assert "profiles (py-spy, 100 Hz" in proc.stdout
    sim = profile.top_functions(profile.read_collapsed(profiles["sim"]), 50)
    assert any("apf_explorer/sim/" in f for f, *_ in sim), sim
