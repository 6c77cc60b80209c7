"""Integration (issue 17, item 3): the README's "Your own world" commands, run as they are
written there (after `source env.sh`, on the session's master), on the example world
worlds/corridor.world: its mission file checked and printed, then a whole mission
(mission.launch: simulator, camera, ArUco node, mapping, navigation, supervisor) for
marker 101, in the first room of its own mission file, with the spawn pose and the base
from that file. The test only adds real_time_factor:=0 and a run folder to the line.

Bounds: home within 0.5 m of the world's base, no contact (issue 5's, as
test_mission.py); the simulated-time limit is generous (the first room of rooms.world,
582, takes ~45 s).
"""
import json
import math
import os
import re
import subprocess

import rospy
import yaml
from nav_msgs.msg import Odometry

from apf_explorer.testing.probe import TopicLog, wait_until
from apf_explorer.testing.rosenv import forget_sim_time
from apf_explorer.worlds.mission import mission_of, parse_mission

PKG = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CORRIDOR = os.path.join(PKG, "worlds", "corridor.world")
BASE_TOLERANCE = 0.5          # [m] issue 5
SIM_LIMIT = 150.0             # [s simulated]
WALL_LIMIT = 1500.0           # [s wall] timeout only (start-up, a loaded 2-core machine)


def readme_section():
    with open(os.path.join(PKG, "README.md")) as fh:
        text = fh.read()
    return re.search(r"^### Your own world\n(.*?)(?=^#)", text, re.S | re.M).group(1)


def readme_blocks():
    return re.findall(r"^```\n(.*?)^```", readme_section(), re.S | re.M)


def test_the_readmes_mission_file_is_corridor_worlds():
    shown = parse_mission(yaml.safe_load(readme_blocks()[0]), "README")
    real = mission_of(CORRIDOR)
    assert (shown.rooms, shown.base, shown.spawn) == (real.rooms, real.base, real.spawn)


def test_readme_own_world_commands(ros_env, tmp_path):
    env_sh = os.path.join(PKG, "env.sh")
    lines = [ln.strip() for ln in readme_blocks()[1].splitlines() if ln.strip()]
    assert [ln.split()[:3] for ln in lines] == [
        ["python", "-m", "apf_explorer.worlds.mission"],
        ["roslaunch", "apf_explorer", "mission.launch"]]
    check = subprocess.run(["bash", "-c", 'source "$0" && ' + lines[0], env_sh], cwd=PKG,
                           env=ros_env.env, capture_output=True, text=True, timeout=60)
    assert check.returncode == 0, check.stderr
    for room, marker in (("south_west", 101), ("north", 202), ("south_east", 303)):
        assert re.search(r"^  %s: .*; markers %d$" % (room, marker), check.stdout, re.M), \
            check.stdout
    marker_id = int(re.search(r"marker_id:=(\d+)", lines[1]).group(1))
    mission = mission_of(CORRIDOR)
    truth = TopicLog("/ground_truth/odom", Odometry, keep=False)
    spawned = []                        # the first ground truth: where the robot started
    first = rospy.Subscriber("/ground_truth/odom", Odometry,
                             lambda m: spawned or spawned.append(m.pose.pose.position))
    forget_sim_time()
    run_dir = tmp_path / "run"
    proc = ros_env.run(["bash", "-c", 'source "$0" && exec ' + lines[1]
                        + " real_time_factor:=0 run_dir:=%s" % run_dir, env_sh],
                       "readme_own_world.log")
    try:
        wait_until(lambda: proc.poll() is not None, WALL_LIMIT,
                   "the README's mission in corridor.world to end (log %s)" % proc.log_path)
    finally:
        ros_env.terminate(proc)
        truth.unregister()
        first.unregister()
    result = json.loads((run_dir / "result.json").read_text())
    assert result["outcome"] == "found", (result, open(proc.log_path).read()[-3000:])
    assert result["found_in_room"] == "south_west" == mission.rooms[0].name
    # (read on the way in through the door, or at the arrival point or exploring)
    assert result["rooms_visited"] in ([], ["south_west"]) and marker_id in result["ids_seen"]
    assert 0.0 < result["sim_time_s"] < SIM_LIMIT, result
    assert result["contacts"] == 0, result
    s = spawned[0]                      # the mission file's spawn pose, not the origin
    assert math.hypot(s.x - mission.spawn[0], s.y - mission.spawn[1]) < 0.05, s
    p = truth.last.pose.pose.position
    assert math.hypot(p.x - mission.base[0], p.y - mission.base[1]) < BASE_TOLERANCE, p
