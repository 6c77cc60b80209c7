"""apf_explorer.bench.perf: /proc parsing, node discovery, the cost table (bench/rtf)."""
import os
import struct
import time

import pytest

from apf_explorer.bench import perf


def stat_line(pid, comm, ppid, utime, stime, cutime=0, cstime=0, start=1000, state="S"):
    # fields 1..22 of proc(5): pid (comm) state ppid pgrp session tty tpgid flags minflt
    # cminflt majflt cmajflt utime stime cutime cstime priority nice threads itreal start
    return ("%d (%s) %s %d 1 1 0 -1 4194304 10 0 0 0 %d %d %d %d 20 0 5 0 %d 1000 200 "
            "18446744073709551615 1 1 0 0 0 0 0 0 0 0 0 0 17 1 0 0 0 0 0\n"
            % (pid, comm, state, ppid, utime, stime, cutime, cstime, start))


def test_parse_stat_with_spaces_and_parentheses_in_the_name():
    st = perf.parse_stat(stat_line(42, "py (x) 1", 7, 250, 50, 10, 5, start=777), clk_tck=100)
    assert (st.pid, st.comm, st.state, st.ppid, st.starttime) == (42, "py (x) 1", "S", 7, 777)
    assert (st.utime, st.stime, st.cutime, st.cstime) == (2.5, 0.5, 0.1, 0.05)
    assert st.cpu == pytest.approx(3.15)


def test_parse_stat_of_this_process_counts_cpu():
    before = perf.read_proc(os.getpid())
    assert before is not None and before.stat.ppid == os.getppid()
    t = time.process_time()
    while time.process_time() - t < 0.05:      # burn CPU (not wall-clock based)
        sum(range(1000))
    after = perf.read_proc(os.getpid())
    assert after.stat.cpu > before.stat.cpu
    assert perf.read_proc(2 ** 22 + 12345) is None


def fake_proc(root, procs):
    """procs: (pid, ppid, comm, cmdline list, utime ticks)."""
    for pid, ppid, comm, cmdline, utime in procs:
        d = root / str(pid)
        d.mkdir()
        (d / "stat").write_text(stat_line(pid, comm, ppid, utime, 0, start=pid * 10))
        (d / "cmdline").write_bytes(b"\0".join(a.encode() for a in cmdline) + b"\0")


STACK = [
    (100, 1, "roslaunch", ["python3", "/usr/bin/roslaunch", "apf_explorer", "m.launch"], 5),
    (101, 100, "sim", ["python3", "/src/nodes/sim", "__name:=sim", "__log:=/x"], 500),
    (102, 101, "python3", ["python3", "-c", "from multiprocessing.spawn import spawn_main; "
                                            "spawn_main(tracker_fd=5)", "--multiprocessing-fork"], 800),
    (103, 101, "python3", ["python3", "-c", "from multiprocessing.resource_tracker import main;"
                                            "main(4)"], 1),
    (104, 100, "odometry", ["python3", "/src/nodes/odometry", "__name:=odometry"], 150),
    (105, 100, "robot_state_pub", ["/opt/ros/lib/robot_state_publisher",
                                   "__name:=robot_state_publisher"], 80),
    (200, 1, "roscore", ["python3", "/usr/bin/roscore", "-p", "1234"], 3),
    (201, 200, "rosmaster", ["/usr/bin/python3", "/usr/bin/rosmaster", "--core", "-p", "1234"], 40),
    (202, 200, "rosout", ["/opt/ros/lib/rosout/rosout", "__name:=rosout"], 20),
    (300, 1, "other", ["python3", "/elsewhere/nodes/sim", "__name:=sim"], 9999),   # not ours
]


def test_discover_names_nodes_and_their_children(tmp_path):
    fake_proc(tmp_path, STACK)
    procs = perf.read_all(str(tmp_path))
    nodes = perf.discover(procs, [100, 200])
    labels = {n.label: n for n in nodes}
    assert set(labels) == {"sim", "sim: render child", "sim: resource tracker", "odometry",
                           "robot_state_publisher", "rosmaster", "rosout"}
    assert labels["sim: render child"].child and labels["sim: render child"].node == "sim"
    assert labels["sim"].pid == 101 and not labels["sim"].child
    assert perf.node_name(["python3", "/usr/bin/roslaunch"]) is None


def test_cost_table_sorted_per_simulated_second(tmp_path):
    fake_proc(tmp_path, STACK)
    nodes = perf.discover(perf.read_all(str(tmp_path)), [100, 200])
    before = perf.snapshot(nodes, str(tmp_path))
    # 20 simulated seconds later: sim +4 s, its render child +10 s, odometry +2 s, ...
    grow = {101: 400, 102: 1000, 104: 200, 105: 0, 201: 60, 202: 20, 103: 0}
    for pid, ticks in grow.items():
        old = perf.read_proc(pid, str(tmp_path)).stat
        (tmp_path / str(pid) / "stat").write_text(
            stat_line(pid, old.comm, old.ppid, round(old.utime * perf.CLK_TCK) + ticks, 0,
                      start=pid * 10))
    after = perf.snapshot(nodes, str(tmp_path))
    table = perf.cost_table(nodes, before, after, sim_seconds=20.0, wall_seconds=40.0)
    assert [r.label for r in table.rows][:3] == ["sim: render child", "sim", "odometry"]
    assert table.rows[0].per_sim_s == pytest.approx(1000 / perf.CLK_TCK / 20.0)
    assert table.total == pytest.approx(sum(grow.values()) / perf.CLK_TCK / 20.0)
    assert sum(r.share for r in table.rows) == pytest.approx(1.0)
    assert table.real_time_factor == pytest.approx(0.5)
    lines = perf.format_table(table, {"model": "Test CPU", "cores": 2, "loadavg": [1, 2, 3]})
    text = "\n".join(lines)
    assert "Test CPU, 2 cores" in text and "real-time factor 0.50" in text
    assert lines[3].startswith("* sim: render child")        # costliest first, marked
    js = perf.table_json(table)
    assert js["costliest"] == "sim: render child" and len(js["nodes"]) == len(nodes)


def test_a_process_that_ended_or_whose_pid_was_reused_is_not_counted(tmp_path):
    fake_proc(tmp_path, STACK[:3])
    nodes = perf.discover(perf.read_all(str(tmp_path)), [100])
    before = perf.snapshot(nodes, str(tmp_path))
    (tmp_path / "102" / "stat").write_text(stat_line(102, "python3", 101, 5, 0, start=99999))
    after = perf.snapshot(nodes, str(tmp_path))
    assert after["sim: render child"] is None
    table = perf.cost_table(nodes, before, after, 10.0, 10.0)
    assert table.missing == ["sim: render child"] and [r.label for r in table.rows] == ["sim"]
    with pytest.raises(ValueError):
        perf.cost_table(nodes, before, after, 0.0, 1.0)


def test_cpu_model_and_clock_bytes(tmp_path):
    assert perf.cpu_model("Architecture: x86_64\nModel name:   Intel(R) Xeon(R) X  \n") \
        == "Intel(R) Xeon(R) X"
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nmodel name\t: AMD Test\n")
    assert perf.cpu_model("", str(info)) == "AMD Test"
    assert perf.cpu_model("", str(tmp_path / "none")) == "unknown"
    assert perf.clock_seconds(struct.pack("<II", 12, 500000000)) == pytest.approx(12.5)
    m = perf.machine_info()
    assert m["cores"] >= 1 and len(m["loadavg"]) == 3


def _table(costs, sim_seconds=10.0, wall_seconds=2.5, machine=None, bench=0.0):
    """A CostTable whose rows cost ``costs`` {label: CPU s per simulated s}."""
    rows = [perf.CostRow(label, label.split(":")[0], c * sim_seconds, c, 0.0, ":" in label)
            for label, c in costs.items()]
    table = perf.CostTable(rows, sum(costs.values()), sim_seconds, wall_seconds)
    table.machine_cpu, table.bench_cpu = machine, bench
    return table


WITHIN = {"sim": 0.18, "slam_gmapping": 0.04, "mobile_navigation_node": 0.07,
          "aruco_marker_publisher": 0.05, "odometry": 0.03, "mission_supervisor: record": 0.04,
          "path_publisher": 0.02, "robot_state_publisher": 0.03, "rosmaster": 0.02,
          "mission_supervisor": 0.02}


def test_rows_fall_into_the_issues_budget_groups():
    groups = {b.group: b for b in perf.budget_rows(_table(WITHIN))}
    assert list(groups) == ["sim", "slam_gmapping", "navigation", "aruco_marker_publisher",
                            "odometry", "rosbag record", "everything else"]
    assert groups["navigation"].labels == ["mobile_navigation_node"]
    assert groups["rosbag record"].labels == ["mission_supervisor: record"]
    assert sorted(groups["everything else"].labels) == [
        "mission_supervisor", "path_publisher", "robot_state_publisher", "rosmaster"]
    assert groups["everything else"].cost == pytest.approx(0.09)
    assert sum(b.cost for b in groups.values()) == pytest.approx(sum(WITHIN.values()))


def test_goals_met_only_when_every_budget_the_total_and_the_factor_are():
    assert perf.verdicts(_table(WITHIN)) == []            # 0.50 total, factor 4
    over = dict(WITHIN, odometry=0.05)                    # one group over its budget
    assert [m.split(":")[0] for m in perf.verdicts(_table(over))] == ["odometry"]
    slow = perf.verdicts(_table(WITHIN, wall_seconds=5.0))    # factor 2
    assert len(slow) == 1 and slow[0].startswith("real-time factor 2.00")
    heavy = dict(WITHIN, **{"sim: render child": 0.15})    # a child of the sim: its group
    missed = perf.verdicts(_table(heavy))
    assert [m.split(":")[0] for m in missed] == ["sim", "total"]
    text = "\n".join(perf.format_budgets(_table(heavy)))
    assert "NO" in text and "yes" in text


def test_machine_accounting_counts_the_rows_and_the_benchmark():
    table = _table(WITHIN, machine=5.5, bench=0.5)        # rows 5.0 s + 0.5 s own
    assert table.accounting == pytest.approx(1.0)
    assert "more than" not in "\n".join(perf.format_budgets(table))
    loaded = _table(WITHIN, machine=8.0, bench=0.5)       # someone else used 2.5 s
    assert loaded.accounting == pytest.approx(5.5 / 8.0)
    assert "another load" in "\n".join(perf.format_budgets(loaded))
    assert _table(WITHIN).accounting is None


def test_machine_busy_reads_proc_stat(tmp_path):
    stat = tmp_path / "stat"
    stat.write_text("cpu  100 5 50 1000 7 3 2 9 0 0\ncpu0 50 2 25 500 3 1 1 4 0 0\n")
    assert perf.machine_busy(str(stat), clk_tck=100) == pytest.approx(1.60)
    live = perf.machine_busy()
    assert live > 0 and perf.machine_busy() >= live
    stat.write_text("intr 1 2 3\n")
    with pytest.raises(ValueError):
        perf.machine_busy(str(stat))


def test_reference_speed_is_a_positive_rate_and_is_printed():
    speed = perf.reference_speed(0.02)
    assert speed > 0
    table = _table(WITHIN, machine=5.5, bench=0.5)
    table.speed = (speed, speed)
    text = "\n".join(perf.format_budgets(table))
    assert "machine speed" in text and ("%.1f before" % speed) in text
    assert perf.table_json(table)["reference_speed_before_after"] == [speed, speed]


def test_the_speed_sampler_measures_while_the_window_runs():
    sampler = perf.SpeedSampler(period=0.02, cpu_seconds=0.002)
    assert sampler.mean() is None
    sampler.start()
    time.sleep(0.3)
    sampler.stop()
    assert len(sampler.samples) >= 3 and sampler.mean() > 0
    table = _table(WITHIN, machine=5.5, bench=0.5)
    table.speed, table.speed_during = (20.0, 30.0), 12.5
    text = "\n".join(perf.format_budgets(table))
    assert "20.0 before, 30.0 after the window, 12.5 in it" in text
    assert perf.table_json(table)["reference_speed_during"] == 12.5


def test_other_processes_load_is_measured_and_left_out_of_the_accounting(tmp_path):
    before_dir, after_dir = tmp_path / "before", tmp_path / "after"
    before_dir.mkdir()
    after_dir.mkdir()
    bench = (400, 1, "bench", ["python3", "bench/rtf"], 70)
    kernel = (2, 0, "kthreadd", [], 50)
    fake_proc(before_dir, STACK + [bench])
    grown = [p[:4] + (p[4] + 1000,) for p in STACK]          # every process used 10 s more
    fake_proc(after_dir, grown + [bench, (500, 1, "make", ["make", "test-unit"], 300)])
    (before_dir / "2").mkdir()
    (before_dir / "2" / "stat").write_text(stat_line(2, "kthreadd", 0, 50, 0, start=20))
    (before_dir / "2" / "cmdline").write_bytes(b"")
    r0 = perf.outside(perf.read_all(str(before_dir)), [100, 200], exclude=(400,))
    r1 = perf.outside(perf.read_all(str(after_dir)), [100, 200], exclude=(400,))
    assert set(r0) == {300} and set(r1) == {300, 500}      # not the stack, bench, kernel
    assert kernel[0] not in r0
    # pid 300 grew by 10 s; 500 started in the window: all its 3 s are the window's
    assert perf.others_cpu(r0, r1) == pytest.approx(13.0)
    reused = {300: (1, 99.0)}                              # a pid reused: all of the new one
    assert perf.others_cpu(reused, r1) == pytest.approx(r1[300][1] + 3.0)
    table = _table(WITHIN, machine=8.0, bench=0.5)         # rows 5.0 + 0.5 own
    table.others_cpu = 2.5
    assert table.accounting == pytest.approx(1.0)
    assert "2.5 of it other processes'" in "\n".join(perf.format_budgets(table))
