"""The rostest files (test/rostest/*.test, registered with add_rostest for `catkin_make
run_tests`) that `make test` runs, once each, on the session's private master
(`rostest --reuse-master`: rostest's own master would take the fixed port 22422, shared
by every environment on the machine), the simulator as fast as possible.

short_mission.test is not run here: test_navigation.py's short mission runs the same
582 mission and checks more. The hztest files replace test_sim.py's encoder-rate test.
"""
import os
import re
import subprocess

import pytest

ROSTEST_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "rostest")
MAKE_TEST_FILES = ["sim_topics.test", "odometry.test"]
WALL_LIMIT = 300.0         # [s wall] a generous timeout only


@pytest.mark.parametrize("name", MAKE_TEST_FILES)
def test_rostest_file_passes(ros_env, tmp_path, name):
    argv = ["rostest", "--reuse-master", "--text",
            "--results-base-dir", str(tmp_path), "apf_explorer", name, "real_time_factor:=0"]
    out = subprocess.run(argv, capture_output=True, text=True, timeout=WALL_LIMIT,
                         stdin=subprocess.DEVNULL)
    text = out.stdout + out.stderr
    assert out.returncode == 0, text[-4000:]
    summary = re.sub(r"\x1b\[[0-9;]*m", "", text.split("SUMMARY")[-1])   # no colours
    counts = {k: int(v) for k, v in re.findall(r"\* (TESTS|ERRORS|FAILURES): (\d+)", summary)}
    assert "RESULT: SUCCESS" in summary, text[-4000:]
    assert counts.get("TESTS", 0) >= 1 and counts.get("ERRORS") == 0 \
        and counts.get("FAILURES") == 0, text[-4000:]
