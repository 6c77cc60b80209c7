"""Run a campaign on Dask distributed: every run not yet ``done`` in DIR one task.

Without a scheduler address :func:`run_campaign` starts a ``LocalCluster`` on loopback
(its HTTP endpoints too, on a free port), ``workers`` worker processes of one thread
each (default :func:`default_workers`: one mission per 2 cores, as a mission keeps two
busy); with
one it connects to that cluster (``dask scheduler``, dask-jobqueue, dask-kubernetes:
anything whose workers can import apf_explorer, i.e. have env.sh sourced, and see DIR
at the same path). ``workers=0`` runs the missions one after another in this process,
without Dask (for debugging and the unit tests).

Each record is written to DIR when its task ends (the task writes results/<run>.json
itself, then this process appends its row to results.csv). A worker lost mid-mission:
the scheduler runs the task again (``distributed.scheduler.allowed-failures`` 1 on the
local cluster: one retry; the task itself allows one retry per session whatever the
scheduler's setting, :data:`.store.MAX_LOST`), then the run is recorded failed with the
reason. Ctrl-C (or SIGTERM) stops the session's mission processes on every worker and
leaves DIR ready to resume: ``run`` again skips what is done.
"""
import os
import signal
import time
import uuid

from apf_explorer.campaign.store import DONE, Store, lost_reason
from apf_explorer.campaign.task import error_record, run_task, stop_session

ALLOWED_FAILURES = 1      # local cluster: a task whose worker died is run once more


def default_workers(cores=None):
    """One mission per 2 cores (a mission keeps about two busy), at least one."""
    return max(1, (cores or os.cpu_count() or 2) // 2)


def new_session():
    return time.strftime("%Y%m%d%H%M%S") + "-" + uuid.uuid4().hex[:6]


def job_of(campaign, run, store, session, inline=False):
    return {"out": store.dir, "session": session, "run": run.as_dict(),
            "scoring": campaign.scoring, "keep": campaign.keep,
            "launch_args": campaign.launch_args, "inline": inline}


def connect(scheduler=None, workers=None):
    """(client, cluster or None): a LocalCluster of ``workers`` single-threaded worker
    processes on 127.0.0.1, or the cluster at ``scheduler`` (an address or a scheduler
    file)."""
    import dask
    from distributed import Client, LocalCluster
    if scheduler:
        if os.path.isfile(scheduler):
            return Client(scheduler_file=scheduler), None
        return Client(scheduler), None
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
                          # one task on a worker at a time: none waits on a worker that dies
                          "distributed.scheduler.worker-saturation": 1.0,
                          "distributed.worker.daemon": False}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address="127.0.0.1:0",
                               memory_limit=0, silence_logs=40)
        return Client(cluster), cluster


def _sigterm_to_interrupt(signum, frame):
    raise KeyboardInterrupt


def run_campaign(campaign, out_dir, scheduler=None, workers=None, log=print):
    """Run what is not done yet; returns {'done': n, 'errors': n, 'skipped': n,
    'interrupted': bool}."""
    store = Store(out_dir)
    store.write_plan(campaign)
    added = store.reconcile()
    if added:
        log("campaign: %d record(s) written while no runner was there, added to %s"
            % (added, store.table_path))
    todo = [r for r in campaign.runs if not store.finished(r.name, r.digest())]
    skipped = len(campaign.runs) - len(todo)
    log("campaign %s: %d runs, %d done before, %d to run; out %s" % (
        campaign.name, len(campaign.runs), skipped, len(todo), store.dir))
    counts = {"done": 0, "errors": 0, "skipped": skipped, "interrupted": False}
    if not todo:
        return counts
    session = new_session()

    def finished(run, rec):
        store.write_record(rec)
        store.append_row(rec)
        ok = rec["status"] == DONE
        counts["done" if ok else "errors"] += 1
        log("%s: %s%s [%d of %d]" % (
            run.name, ("success" if rec["success"] else "FAIL: " + "; ".join(rec["failures"]))
            if ok else "ERROR: " + rec.get("error", "?"), "" if rec.get("attempt", 1) == 1
            else " (attempt %d)" % rec["attempt"], counts["done"] + counts["errors"], len(todo)))

    old = signal.signal(signal.SIGTERM, _sigterm_to_interrupt)
    try:
        if workers == 0:
            for run in todo:
                finished(run, run_task(job_of(campaign, run, store, session, inline=True)))
        else:
            _distributed(campaign, store, session, todo, scheduler, workers, finished, log)
    except KeyboardInterrupt:
        counts["interrupted"] = True
        log("campaign: interrupted; %d run(s) finished in this session; run it again to "
            "resume" % (counts["done"] + counts["errors"]))
    finally:
        signal.signal(signal.SIGTERM, old)
    return counts


def _distributed(campaign, store, session, todo, scheduler, workers, finished, log):
    from distributed import as_completed
    from distributed.scheduler import KilledWorker
    n = default_workers() if workers is None and not scheduler else workers
    client, cluster = connect(scheduler, n)
    try:
        log("campaign: dask scheduler %s, %d worker(s), session %s" % (
            client.scheduler.address, len(client.scheduler_info()["workers"]), session))
        futures = {client.submit(run_task, job_of(campaign, run, store, session),
                                 key="%s-%s" % (run.name, session), pure=False): run
                   for run in todo}
        for future in as_completed(futures):
            run = futures[future]
            try:
                rec = future.result()
            except KilledWorker:
                lost = store.lost_attempts(run.name, session)
                rec = error_record(run, {"session": session}, len(lost) or None,
                                   lost_reason(lost) if lost else "worker lost")
                store.end_attempt(run.name, session, rec["attempt"], rec["status"])
            except Exception as err:  # noqa: BLE001 - the task's error is the run's
                rec = error_record(run, {"session": session}, None, "%s: %s" % (
                    type(err).__name__, (str(err).splitlines() or [""])[0]))
            finished(run, rec)
    except KeyboardInterrupt:
        _stop(client, session, log)
        raise
    finally:
        _close(client, cluster, session)


def _stop(client, session, log):
    """Stop this session's missions on every worker (they leave nothing running)."""
    log("campaign: stopping the missions of session %s ..." % session)
    try:
        client.run(stop_session, session, 5.0, wait=True)
    except Exception:  # noqa: BLE001 - a worker already gone stopped its own
        pass


def _close(client, cluster, session):
    try:
        client.close(timeout=10)
    finally:
        if cluster is not None:
            cluster.close(timeout=30)
            stop_session(session)     # the local workers' mission processes, if any left
