"""Integration (issue 14): the global fallback gets the robot past a generated trap.

A U on the mission's first leg (trap variant base_room1_mid_U of
apf_explorer.worlds.generator: between the spawn and cylinder 1, its mouth toward the
spawn) and room 1's marker searched (582: the mission ends after room 1, so the run is
short). mission.launch (simulator with the real camera, ArUco, mapping - the /map the
fallback plans on -, navigation, supervisor), headless, as fast as possible.

Behaviour asserted: the robot meets the U (a local minimum near it, answered with a
path on the map: 'global' in the result's minima), gets past it within 60 s of simulated
time of meeting it (issue 14's bound, scored by the Monte-Carlo benchmark's own
apf_explorer.bench.montecarlo.trap_timing on the ground truth), finds 582 in room 1,
comes back to the base, no contact. Wall-clock figures are only timeouts.
"""
import json
import math

from nav_msgs.msg import Odometry
import numpy as np
from std_msgs.msg import UInt32

from apf_explorer.bench import montecarlo as mc
from apf_explorer.testing.probe import TopicLog, wait_until
from apf_explorer.worlds import generator
from apf_explorer.worlds.config import load_config, trap_variants

VARIANT = 'base_room1_mid_U'
WORLD_SEED = 100
TRAP_WINDOW = 60.0          # [s] simulated, issue 14: past the trap this soon after meeting it
BASE_TOLERANCE = 0.5        # [m] issue 5: ground truth this close to the origin at the end
WALL_LIMIT = 1800.0         # [s] wall-clock timeout only (a loaded 2-core machine)


def test_trap_on_the_first_leg_is_passed_on_a_planned_path(ros_env, tmp_path):
    cfg = load_config()
    index = [v.name for v in trap_variants(cfg)].index(VARIANT)
    gen = generator.trap_world(WORLD_SEED, cfg, variant=index)
    world = str(tmp_path / 'trap.world')
    generator.save(gen, world)
    trap = gen.metadata['trap']
    assert trap['marker_id'] == 582
    run_dir = tmp_path / 'run'
    contacts = TopicLog('/sim/contacts', UInt32)
    truth = TopicLog('/ground_truth/odom', Odometry)
    launch = ros_env.launch('mission.launch', log_name='mission_trap.log', marker_id='582',
                            world=world, real_time_factor='0', record='false',
                            run_dir=str(run_dir))
    try:
        wait_until(lambda: launch.poll() is not None, WALL_LIMIT,
                   "mission.launch on the trap world to end by itself (log %s)"
                   % launch.log_path)
    finally:
        ros_env.terminate(launch)
        for log in (contacts, truth):
            log.unregister()
    result_path = run_dir / 'result.json'
    assert result_path.exists(), open(launch.log_path).read()[-3000:]
    result = json.loads(result_path.read_text())
    assert result['outcome'] == 'found' and result['found_in_room'] == 'room1', result
    assert 'global' in [m['escape'] for m in result['minima']], result['minima']
    assert any(p['status'] == 'ok' for p in result['plans']), result['plans']
    # the simulator's view: past the U in time, no contact, back at the base
    msgs = truth.messages()
    assert msgs, "no ground truth received"
    track = mc.Track(np.array([m.header.stamp.to_sec() for m in msgs]),
                     np.array([m.pose.pose.position.x for m in msgs]),
                     np.array([m.pose.pose.position.y for m in msgs]))
    timing = mc.trap_timing(trap, track, result['minima'])   # both in simulated time
    assert timing['t_start'] is not None, (timing, result['minima'])
    assert timing['escape_s'] is not None and timing['escape_s'] <= TRAP_WINDOW, timing
    values = [m.data for m in contacts.messages()]
    assert values and values[0] == values[-1] == 0 and result['contacts'] == 0, values[-1:]
    p = msgs[-1].pose.pose.position
    assert math.hypot(p.x, p.y) < BASE_TOLERANCE, (p.x, p.y)
