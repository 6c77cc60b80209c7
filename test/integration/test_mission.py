"""Integration: the whole mission.launch (camera + ArUco, mapping, navigation, recording,
supervisor) for marker 582 ends by itself and leaves the run folder complete."""
import json
import os

from apf_explorer.testing.probe import wait_until


def test_mission_582_run_folder(ros_env, tmp_path):
    run_dir = tmp_path / "run"
    launch = ros_env.launch("mission.launch", log_name="mission_582.log", marker_id="582",
                            real_time_factor="0", record="true", run_dir=str(run_dir))
    try:
        # generous: about 45 s of simulated time, at a real-time factor of 0.4 on a loaded machine
        wait_until(lambda: launch.poll() is not None, 900, "mission.launch to end by itself")
    finally:
        ros_env.terminate(launch)
    result = json.loads((run_dir / "result.json").read_text())
    assert result["outcome"] == "found", result
    assert result["found_in_room"] == "room1"
    assert result["contacts"] == 0
    for name in ("mission.bag", "map.pgm", "map.yaml", "map.png", "report.md", "fig17_path.png"):
        assert (run_dir / name).exists(), name
    assert "| Mission time" in (run_dir / "report.md").read_text()
