"""Whole missions run for the benchmarks (bench/mission, bench/montecarlo), and what a
mission in a given world should end with.

:func:`run_mission` runs ``launch/mission.launch`` headless on a private master
(:class:`apf_explorer.testing.rosenv.RosEnv`), as fast as possible (real_time_factor 0,
the launch file's own lockstep default), recording the bag into the run folder, and
waits until the launch ends by itself or a wall-time limit passes. On its way it reads
parameters off the master as the launch set them (e.g. the simulator's
``/sim/lockstep_topics``, so a benchmark reports the lockstep the run really had) and,
at the end, the one-line errors nodes left there (:func:`apf_explorer.errors.node_errors`).

:func:`expected_outcome` is the one rule both benchmarks score by: a marker of the
world must be ``found`` in its room, any other id ``not_found``; when the world's rooms
are not known, nothing is expected. rospy and roslaunch are imported only to run.
"""
import os
import time
from dataclasses import dataclass, field
from typing import Dict, List, Optional

POLL_S = 0.5            # [s wall] how often the launch and the parameters are looked at


def expected_outcome(marker_rooms, marker_id):
    """('found', room) for a marker of the world, ('not_found', None) for an id in no
    room, (None, None) when ``marker_rooms`` ({id: room}) is None: the rooms are unknown."""
    if marker_rooms is None:
        return None, None
    room = marker_rooms.get(int(marker_id))
    return ("found", room) if room else ("not_found", None)


@dataclass
class MissionRun:
    """How a launch went: roslaunch's exit status (None if it was stopped at the time
    limit), whether it timed out, its wall time [s], the parameters read (name -> value;
    a name missing: never set while it ran), the errors its nodes left, its log."""
    status: Optional[int]
    timed_out: bool
    wall_s: float
    params: Dict[str, object] = field(default_factory=dict)
    node_errors: List[dict] = field(default_factory=list)
    log_path: str = ""


def launch_args(marker_id, run_dir, world=None, seed=None, extra=None):
    """mission.launch's arguments for a benchmark run (strings)."""
    args = dict(marker_id=str(marker_id), real_time_factor="0", record="true",
                run_dir=run_dir)
    if world:
        args["world"] = world
    if seed is not None:
        args["seed"] = str(seed)
    args.update({k: str(v) for k, v in (extra or {}).items()})
    return args


def run_mission(marker_id, run_dir, wall_timeout, world=None, seed=None, extra_args=None,
                set_params=None, read_params=(), log=print):
    """mission.launch for ``marker_id`` on a private master until it ends by itself or
    ``wall_timeout`` seconds of wall time pass (then it is stopped); returns a
    :class:`MissionRun`. ``set_params`` ({name: value}) go on the master before the launch
    starts; ``read_params`` are read while it runs. ROS logs go to ``run_dir``/ros."""
    import rosgraph
    from apf_explorer.errors import node_errors
    from apf_explorer.testing.rosenv import RosEnv
    os.makedirs(run_dir, exist_ok=True)
    args = launch_args(marker_id, run_dir, world, seed, extra_args)
    started = time.monotonic()
    with RosEnv(log_dir=os.path.join(run_dir, "ros")) as env:
        master = rosgraph.Master("/apf_bench", master_uri=env.uri)
        for name, value in (set_params or {}).items():
            master.setParam(name, value)
        launch = env.launch("mission.launch", log_name="mission.log", **args)
        log("mission %s: running (log %s)" % (marker_id, launch.log_path))
        params, pending = {}, list(read_params)
        deadline = started + wall_timeout
        while launch.poll() is None and time.monotonic() < deadline:
            pending = _read_params(master, pending, params)
            time.sleep(POLL_S)
        timed_out = launch.poll() is None
        errors = node_errors(launch.pid, master_uri=env.uri)
        status = env.terminate(launch)
    return MissionRun(None if timed_out else status, timed_out,
                      round(time.monotonic() - started, 1), params, errors, launch.log_path)


def _read_params(master, names, into):
    """Read ``names`` into ``into``; returns the names not set yet."""
    left = []
    for name in names:
        try:
            into[name] = master.getParam(name)
        except Exception:  # noqa: BLE001 - not set yet (a master error): try again later
            left.append(name)
    return left
