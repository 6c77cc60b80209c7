"""bench/rtf --profile's pieces (apf_explorer.bench.profile): reading py-spy's collapsed
stacks, ranking functions, the SVG flame graph, and recording a real process."""
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import pytest

from apf_explorer.bench import profile
from apf_explorer.bench.perf import NodeProc

RAW = """\
thread (11);main (node.py:10);spin (node.py:40);step (apf.py:5) 30
thread (11);main (node.py:10);spin (node.py:41);step (apf.py:7) 10
thread (11);main (node.py:10);spin (node.py:42) 20
thread (12);recv (tcpros.py:99) 40
"""


@pytest.fixture
def raw(tmp_path):
    path = tmp_path / "nav.txt"
    path.write_text(RAW)
    return str(path)


def test_collapsed_stacks_are_read_with_their_counts(raw):
    stacks = profile.read_collapsed(raw)
    assert sum(stacks.values()) == 100
    assert stacks[("thread (12)", "recv (tcpros.py:99)")] == 40
    assert len(stacks) == 4


def test_a_malformed_line_names_the_file_and_line(tmp_path):
    path = tmp_path / "bad.txt"
    path.write_text("thread (1);f (a.py:1) 3\nno count here\n")
    with pytest.raises(profile.ProfileError, match=r"bad.txt line 2"):
        profile.read_collapsed(str(path))


def test_functions_are_ranked_by_own_samples_lines_merged(raw):
    rows = profile.top_functions(profile.read_collapsed(raw))
    names = [r[0] for r in rows]
    assert names[0] in ("step (apf.py)", "recv (tcpros.py)")
    by_name = {r[0]: r for r in rows}
    step = by_name["step (apf.py)"]
    assert step[1] == 40 and step[3] == pytest.approx(0.4)          # lines 5 and 7 merged
    spin = by_name["spin (node.py)"]
    assert spin[1] == 20 and spin[2] == 60 and spin[4] == pytest.approx(0.6)
    assert "main (node.py)" not in by_name                         # never a leaf


def test_recursion_counts_once_in_the_inclusive_share(tmp_path):
    path = tmp_path / "rec.txt"
    path.write_text("thread (1);f (a.py:1);f (a.py:1);f (a.py:2) 10\n")
    rows = profile.top_functions(profile.read_collapsed(str(path)))
    assert rows == [("f (a.py)", 10, 10, 1.0, 1.0)]


def test_flame_graph_boxes_are_as_wide_as_their_samples(raw):
    svg = profile.flamegraph_svg(profile.read_collapsed(raw), "navigation", width=1000)
    root = ET.fromstring(svg)
    ns = "{http://www.w3.org/2000/svg}"
    boxes = {}
    for g in root.iter(ns + "g"):
        name = g.find(ns + "title").text.split(":")[0]
        boxes[name] = float(g.find(ns + "rect").get("width"))
    assert boxes["thread (11)"] == pytest.approx(600.0)
    assert boxes["thread (12)"] == pytest.approx(400.0)
    assert boxes["step (apf.py)"] == pytest.approx(400.0)
    assert "navigation (100 samples)" in svg


def test_frames_too_narrow_to_see_are_left_out(tmp_path):
    path = tmp_path / "wide.txt"
    path.write_text("thread (1);big (a.py:1) 100000\nthread (1);tiny (a.py:2) 1\n")
    svg = profile.flamegraph_svg(profile.read_collapsed(str(path)), "x", width=1000)
    assert "big (a.py)" in svg and "tiny (a.py)" not in svg


def test_labels_become_file_names():
    assert profile.safe_name("sim: render child") == "sim_render_child"
    assert profile.safe_name("navigation (123)") == "navigation_123"


BUSY = """
import time
def burn():
    return sum(i * i for i in range(20000))
while True:
    burn()
"""


def test_a_running_python_process_is_profiled_an_idle_and_a_native_one_noted(tmp_path):
    busy = subprocess.Popen([sys.executable, "-c", BUSY])
    native = subprocess.Popen(["sleep", "60"])
    idle = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        time.sleep(0.5)                   # the interpreter is up
        nodes = [NodeProc("busy node", "busy", busy.pid, 0),
                 NodeProc("native", "native", native.pid, 0),
                 NodeProc("idle", "idle", idle.pid, 0)]
        rec = profile.Profiler(nodes, str(tmp_path / "profile"), rate=200).start()
        time.sleep(2.0)
        written = rec.stop()
    finally:
        for p in (busy, native, idle):
            p.kill()
            p.wait()
    assert list(written) == ["busy node"], rec.notes
    assert written["busy node"].endswith("busy_node.txt")
    assert rec.notes == ["native: not a CPython process, not profiled",
                         "idle: no samples (idle through the window)"]
    stacks = profile.read_collapsed(written["busy node"])
    assert sum(stacks.values()) > 50
    top = profile.top_functions(stacks, 3)
    assert any("burn" in f or "<genexpr>" in f for f, *_ in top), top
    lines = profile.write_reports(written)
    assert lines[0].startswith("busy node: ")
    with open(written["busy node"][:-4] + ".svg") as fh:
        ET.fromstring(fh.read())


@pytest.mark.parametrize("rate", ["0", "5000"])
def test_bench_rtf_refuses_a_profile_rate_out_of_range(rate, capsys):
    from apf_explorer.bench import rtf
    with pytest.raises(SystemExit) as exc:
        rtf.parse_args(["--profile", "--profile-rate", rate])
    assert exc.value.code == 2
    assert "--profile-rate must be 1 to 1000" in capsys.readouterr().err


class _Run:
    """A stack whose window never ends: wait_sim fails at the window's end."""
    sim_time = 5.0

    def wait_sim(self, t, wall_timeout, what):
        if what == "end of the window":
            raise RuntimeError("the stack died")
        return True

    def nodes(self):
        return []

    def roots(self):
        return ()


def test_a_window_that_fails_stops_its_profiler():
    from apf_explorer.bench import perf
    stopped = []

    class Recorder:
        notes = []

        def stop(self):
            stopped.append(True)
            return {}

    with pytest.raises(RuntimeError, match="the stack died"):
        perf.measure(_Run(), 2.0, 1.0, 10.0, profiler=lambda nodes: Recorder())
    assert stopped == [True]


FLAKY_PY_SPY = """#!/bin/sh
# a py-spy stand-in: the first run panics as py-spy 0.3.14 sometimes does; later runs
# record until SIGINT, then write a collapsed stack to the -o file
count="$(cat "$0.count" 2>/dev/null || echo 0)"
echo $((count + 1)) > "$0.count"
out=""
while [ $# -gt 0 ]; do [ "$1" = "-o" ] && out="$2"; shift; done
if [ "$count" = 0 ]; then
  echo "thread '<unnamed>' panicked at 'index out of bounds: the len is 2 but the index is 2'"
  exit 101
fi
trap 'echo "main;work (x.py:1) 7" > "$out"; echo "Samples: 7 Errors: 0"; exit 0' INT
while true; do sleep 0.05; done
"""


def test_a_recorder_that_crashes_mid_window_is_started_again(tmp_path):
    """py-spy 0.3.14 can panic on a process whose code objects change under it (CI saw it
    on the simulator): the profiler starts it again on the same process, the node keeps
    a profile of the rest of the window, and a note says so with py-spy's own line."""
    fake = tmp_path / "py-spy"
    fake.write_text(FLAKY_PY_SPY)
    fake.chmod(0o755)
    target = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        time.sleep(0.3)
        rec = profile.Profiler([NodeProc("sim", "sim", target.pid, 0)],
                               str(tmp_path / "profile"), py_spy=str(fake),
                               check_period=0.1).start()
        time.sleep(1.0)
        written = rec.stop()
    finally:
        target.kill()
        target.wait()
    assert list(written) == ["sim"], rec.notes
    assert profile.read_collapsed(written["sim"]) == {("main", "work (x.py:1)"): 7}
    assert len(rec.notes) == 1 and "started again" in rec.notes[0]
    assert "panicked at 'index out of bounds" in rec.notes[0]
