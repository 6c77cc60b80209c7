"""One run of a campaign: the Dask task (:func:`run_task`, in a worker) and the mission
process it starts (:func:`execute`, ``python -m apf_explorer.campaign.task JOB OUT``).

The task records the attempt's start in the store, starts the mission process in a
session of its own, waits for it, records the end and writes the run's record to DIR
(results/<run>.json) before returning it. The mission process generates the world (or
takes the given file), writes the parameter set's overlay (``config:=``), runs
mission.launch on a private loopback-only master on a free port
(:func:`apf_explorer.bench.runner.run_mission`, :class:`~apf_explorer.testing.rosenv.RosEnv`),
and scores the run as bench/montecarlo always has
(:func:`apf_explorer.bench.montecarlo.score_run`: the checks of
:mod:`apf_explorer.analysis.mission_checks` plus the trap's timing).

Nothing is left running when a worker dies: the mission process watches its parent and,
when it is gone, stops its master and launch (SIGTERM -> :meth:`RosEnv.stop`); every
process below it carries ``APF_CAMPAIGN_RUN=<session>:<run>`` (and
``APF_CAMPAIGN_SESSION``), and the next attempt of the run, and the task itself when the
mission process has ended, sweep what still carries it. A worker lost mid-mission
leaves a start without an end (:meth:`.store.Store.lost_attempts`): the run is retried
once, then recorded as failed with the reason.
"""
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

import yaml

from apf_explorer.bench.runner import run_mission
from apf_explorer.campaign.spec import Run
from apf_explorer.campaign.store import DONE, ERROR, MAX_LOST, Store, lost_reason
from apf_explorer.jsonio import read_json, write_json
from apf_explorer.worlds.mission import mission_path

SESSION_ENV, RUN_ENV = "APF_CAMPAIGN_SESSION", "APF_CAMPAIGN_RUN"
SUPERVISOR = "mission_supervisor"       # mission.launch's supervisor node
PARENT_POLL_S = 0.5     # [s wall] how often the mission process looks at its parent
SWEEP_GRACE_S = 20.0    # [s wall] for what an earlier attempt left to stop by itself


def _now():
    return time.strftime("%Y-%m-%d %H:%M:%S")


def base_record(run, job, attempt):
    """The campaign's fields of a record (beside the scoring's)."""
    return {"run": run.name, "digest": run.digest(), "session": job["session"],
            "attempt": attempt, "host": socket.gethostname(), "ended": _now(),
            "param_set": run.param_set, "param_label": run.param_label,
            "params": run.params, "spawn": list(run.spawn), "world_file": run.world_file}


def error_record(run, job, attempt, reason):
    """The record of a run whose task could not finish: the scoring's fields empty, the
    run failed with ``reason``."""
    rec = {"name": run.name, "kind": run.kind, "world_seed": run.world_seed,
           "noise_seed": run.noise_seed, "marker_id": run.marker_id, "expected": "?",
           "expected_room": None, "outcome": None, "found_in_room": None, "reason": None,
           "rooms_visited": None, "ids_seen": None, "sim_time_s": None, "wall_time_s": None,
           "path_length_m": None, "local_minima": None, "variant": None, "trap": None,
           "contacts": None, "contacts_supervisor": None, "contacts_bag": None,
           "final_xy": None, "base_distance_m": None, "checks": {}, "run_dir": None,
           "failures": [reason], "success": False, "status": ERROR, "error": reason}
    rec.update(base_record(run, job, attempt))
    return rec


# ------------------------------------------------------------------------ processes


def tagged(name, value):
    from apf_explorer.testing.rosenv import processes_with_env
    return processes_with_env(name, value)


def sweep(name, value, grace=SWEEP_GRACE_S):
    """Wait up to ``grace`` s for the processes carrying ``name=value`` to end, then
    SIGKILL them; returns the pids that had to be killed."""
    from apf_explorer.testing.rosenv import wait_gone
    pids = tagged(name, value)
    left = wait_gone(pids, grace) if pids else set()
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    wait_gone(left, 5.0)
    return sorted(left)


def stop_session(session, grace=SWEEP_GRACE_S):
    """SIGTERM every mission process of ``session`` on this host (they stop their ROS
    processes), then sweep (the runner's Ctrl-C; also run on every worker)."""
    for pid in tagged(SESSION_ENV, session):
        try:
            os.kill(pid, signal.SIGTERM)
        except (ProcessLookupError, PermissionError):
            pass
    return sweep(SESSION_ENV, session, grace)


# ------------------------------------------------------------------------ the task


def run_task(job):
    """The Dask task of one run (``job``: out, session, run, scoring, keep, launch_args,
    inline); returns its record, also written to DIR/results/<run>.json."""
    store = Store(job["out"])
    run = Run.from_dict(job["run"])
    session = job["session"]
    lost = store.lost_attempts(run.name, session)
    attempt = store.start_attempt(run.name, session)
    tag = "%s:%s" % (session, run.name)
    if lost:
        sweep(RUN_ENV, tag)               # what the lost attempt left on this host
        store.set_aside(run.name, session, lost[-1]["attempt"])
    if len(lost) >= MAX_LOST:
        rec = error_record(run, job, attempt, lost_reason(lost) + "; not retried again")
    elif job.get("inline"):
        rec = dict(execute(dict(job, run_dir=store.run_dir(run.name))),
                   **base_record(run, job, attempt))
    else:
        rec = _isolated(store, run, job, attempt, tag)
    store.write_record(rec)
    store.end_attempt(run.name, session, attempt, rec["status"])
    return rec


def _isolated(store, run, job, attempt, tag):
    """:func:`execute` in a mission process of its own session; its record."""
    log_path = store.log_path(run.name, job["session"], attempt)
    os.makedirs(os.path.dirname(log_path), exist_ok=True)
    job_path, out_path = log_path[:-4] + ".job.json", log_path[:-4] + ".record.json"
    write_json(job_path, dict(job, run_dir=store.run_dir(run.name)))
    env = dict(os.environ, **{SESSION_ENV: job["session"], RUN_ENV: tag})
    with open(log_path, "ab") as log:
        proc = subprocess.Popen([sys.executable, "-m", "apf_explorer.campaign.task",
                                 job_path, out_path], env=env, stdout=log,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True)
    try:
        status = proc.wait()
    finally:
        if proc.poll() is None:           # this thread was interrupted: stop the mission
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(60)
        sweep(RUN_ENV, tag, grace=5.0)
    rec = read_json(out_path)
    if status == 0 and isinstance(rec, dict):
        return dict(rec, **base_record(run, job, attempt))
    if status in (128 + signal.SIGTERM, -signal.SIGTERM, 128 + signal.SIGINT, -signal.SIGINT):
        why = "mission stopped by a signal (%s: the campaign was interrupted or its worker " \
              "stopped)" % status
    else:
        why = "mission process ended with status %s%s" % (status, _last_line(log_path))
    return error_record(run, job, attempt, "%s (log %s)" % (why, log_path))


def _last_line(path):
    try:
        with open(path, errors="replace") as fh:
            lines = [line.strip() for line in fh if line.strip()]
    except OSError:
        return ""
    return ": %s" % lines[-1] if lines else ""


# ------------------------------------------------------------------------ the mission


def prepare_world(run, run_dir, gen_cfg):
    """(world path, metadata) of the run: generated into ``run_dir`` (with its mission
    file, which the navigation reads), or the given file with its generator metadata,
    else the markers' rooms and the base of its own mission file."""
    from apf_explorer.analysis.mission_checks import world_base
    from apf_explorer.errors import UserError
    from apf_explorer.worlds import generator
    if run.kind == "file":
        meta = read_json(generator.metadata_path(run.world_file))
        if not isinstance(meta, dict) or "markers" not in meta or "base" not in meta:
            rooms = generator.marker_rooms(run.world_file)
            if rooms is None:
                raise UserError("%s: cannot score a run in it: no mission file (%s) and no "
                                "generator metadata" % (run.world_file, os.path.basename(
                                    mission_path(run.world_file))))
            meta = {"kind": "file", "markers": [{"id": i, "room": r} for i, r in rooms.items()],
                    "base": list(world_base(run.world_file))}
        return run.world_file, meta
    world_path = os.path.join(run_dir, "world.world")
    if run.kind == "trap":
        gen = generator.trap_world(run.world_seed, gen_cfg, variant=run.variant)
    else:
        gen = generator.generate_world(run.world_seed, gen_cfg)
    generator.save(gen, world_path)
    return world_path, gen.metadata


def overlay_of(run):
    """The run's ``config:=`` overlay: its parameter set, and the supervisor's own bag
    analysis off (it would draw the path over rooms.world, and failed runs are analysed
    over their own world here) unless the set says otherwise. (A parameter set on the
    master before the launch would not do: the supervisor's <rosparam> of
    config/supervisor.yaml loads over it.)"""
    overlay = {node: dict(params) for node, params in run.params.items()}
    overlay.setdefault(SUPERVISOR, {}).setdefault("analyze", False)
    return overlay


def mission_args(run, run_dir, launch_args=None):
    """mission.launch's extra arguments of the run: spawn pose, parameter overlay
    (run_dir/config.yaml)."""
    extra = dict(launch_args or {})
    path = os.path.join(run_dir, "config.yaml")
    with open(path, "w") as fh:
        fh.write("# parameter set %s: %s\n" % (run.param_set, run.param_label))
        yaml.safe_dump(overlay_of(run), fh, default_flow_style=False)
    extra["config"] = path
    if any(run.spawn):
        extra.update(x=repr(run.spawn[0]), y=repr(run.spawn[1]), yaw=repr(run.spawn[2]))
    return extra


def execute(job, log=print):
    """Make the world of ``job``'s run, run the mission, score it; returns the record."""
    from apf_explorer.bench import montecarlo as mc
    from apf_explorer.worlds.config import load_config
    run = Run.from_dict(job["run"])
    run_dir = job["run_dir"]
    gen_cfg = load_config(job["scoring"])
    cfg = mc.load_bench_config(job["scoring"])
    if os.path.exists(run_dir):
        shutil.rmtree(run_dir)
    os.makedirs(run_dir)
    world_path, meta = prepare_world(run, run_dir, gen_cfg)
    marker_id = run.marker_id if run.marker_id is not None else meta["trap"]["marker_id"]
    log("%s: %s world %s, marker %s, noise seed %d, %s ..." % (
        run.name, run.kind, world_path if run.kind == "file" else "(seed %d%s)" % (
            run.world_seed, ", %s" % meta["trap"]["variant"]
            if (meta.get("trap") or {}).get("variant") else ""),
        marker_id, run.noise_seed, run.param_label))
    mission = run_mission(marker_id, run_dir, cfg.wall_timeout, world=world_path,
                          seed=run.noise_seed, extra_args=mission_args(
                              run, run_dir, job.get("launch_args")), log=log)
    result, nav, track, contacts, statuses = mc.read_run(run_dir)
    mc.write_status_log(run_dir, statuses)
    note = ("stopped after %.0f s of wall time (bench.wall_timeout)" % mission.wall_s
            if mission.timed_out else None)
    spec = mc.RunSpec(run.name, run.kind, run.world_seed, run.noise_seed, run.marker_id,
                      run.variant)
    rec = mc.score_run(spec, meta, result, nav, track, contacts, cfg, note)
    rec.update(wall_s=mission.wall_s, launch_status=mission.status, status=DONE,
               node_errors=[e.get("message") for e in mission.node_errors])
    if rec["success"] and job.get("keep") == "failed":
        shutil.rmtree(run_dir, ignore_errors=True)
        rec["run_dir"] = None
    else:
        rec["run_dir"] = run_dir
        if not rec["success"]:
            problem = mc.analyse_failure(run_dir, world_path)
            if problem:
                rec["analysis"] = problem
    log("%s: %s (%s, %.1f s simulated, %.0f s wall)%s" % (
        run.name, "ok" if rec["success"] else "FAIL", rec["outcome"],
        rec["sim_time_s"] or float("nan"), mission.wall_s,
        "" if rec["success"] else ": " + "; ".join(rec["failures"])))
    return rec


def _watch_parent(ppid):
    """SIGTERM this process when its parent (the worker) is gone: the RosEnv of a running
    mission turns it into SystemExit and stops everything it started."""
    while os.getppid() == ppid:
        time.sleep(PARENT_POLL_S)
    os.kill(os.getpid(), signal.SIGTERM)


def main(argv=None):
    """``python -m apf_explorer.campaign.task JOB.json RECORD.json``: the mission process."""
    from apf_explorer.errors import UserError, run_main
    argv = sys.argv[1:] if argv is None else argv

    def go():
        if len(argv) != 2:
            raise UserError("usage: python -m apf_explorer.campaign.task JOB.json RECORD.json")
        threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()
        job = read_json(argv[0])
        if not isinstance(job, dict):
            raise UserError("%s: not a job file" % argv[0])
        write_json(argv[1], execute(job, log=lambda line: print(line, flush=True)))
    run_main(go, "campaign task")


if __name__ == "__main__":
    main()
