"""A campaign's output folder: nothing a finished task said is lost.

::

    DIR/campaign.yaml        the campaign file as run (copied at the first run)
    DIR/plan.json            every run's spec and digest (a resume must plan the same runs)
    DIR/results/<run>.json   the run's record, written (atomically) as soon as its task ends
    DIR/results.csv          append-only table, one row per ended task (a retried run
                             has a row per attempt that ended; the latest is its state)
    DIR/attempts/<run>.jsonl start and end of every attempt (session, host, pid)
    DIR/logs/<run>-<session>-<attempt>.log   the mission process's output
    DIR/runs/<run>/          the run folder (world, bag, result.json, ROS logs)
    DIR/lost/<run>-...       the run folder of an attempt whose worker died

A record's ``status`` is ``done`` (the mission ran and was scored: ``success`` says how
it went) or ``error`` (the task could not finish: its worker was lost twice, the mission
process failed, the run was interrupted); ``run`` on an existing DIR skips ``done`` runs
and runs the others again. A worker killed mid-mission leaves a start without an end
in the attempts file: the next attempt of the same session sees it (one retry, then
``error``).
"""
import csv
import json
import os
import shutil
import socket
import time

from apf_explorer.errors import UserError
from apf_explorer.jsonio import read_json, write_json

DONE, ERROR = "done", "error"
MAX_LOST = 2      # attempts of one session lost with their worker before the run fails
TABLE_COLUMNS = ("run", "status", "success", "kind", "world_seed", "noise_seed", "marker_id",
                 "param_set", "param_label", "outcome", "found_in_room", "sim_time_s",
                 "path_length_m", "contacts", "base_distance_m", "local_minima", "wall_s",
                 "session", "attempt", "host", "ended", "failures")


class Store:
    def __init__(self, out_dir):
        self.dir = os.path.abspath(out_dir)
        self.results_dir = os.path.join(self.dir, "results")
        self.table_path = os.path.join(self.dir, "results.csv")
        self.attempts_dir = os.path.join(self.dir, "attempts")
        self.logs_dir = os.path.join(self.dir, "logs")

    # -- folders -------------------------------------------------------------------------
    def run_dir(self, name):
        return os.path.join(self.dir, "runs", name)

    def log_path(self, name, session, attempt):
        return os.path.join(self.logs_dir, "%s-%s-%d.log" % (name, session, attempt))

    def set_aside(self, name, session, attempt):
        """Move a lost attempt's run folder to DIR/lost (kept to look at)."""
        src = self.run_dir(name)
        if os.path.isdir(src):
            dst = os.path.join(self.dir, "lost", "%s-%s-%d" % (name, session, attempt))
            os.makedirs(os.path.dirname(dst), exist_ok=True)
            shutil.move(src, dst)
            return dst
        return None

    # -- the plan ------------------------------------------------------------------------
    def write_plan(self, campaign):
        """Copy the campaign and its plan in; UserError when DIR holds another campaign
        (a run of the same name planned differently)."""
        os.makedirs(self.dir, exist_ok=True)
        plan_path = os.path.join(self.dir, "plan.json")
        old = read_json(plan_path) or {}
        old_runs = {r["name"]: r for r in old.get("runs", [])}
        for run in campaign.runs:
            was = old_runs.get(run.name)
            if was is not None and was.get("digest") != run.digest():
                raise UserError("%s holds another campaign: its run %s was planned "
                                "differently (%s); use another --out" % (
                                    self.dir, run.name, plan_path))
        for run in campaign.runs:
            old_runs[run.name] = dict(run.as_dict(), digest=run.digest())
        write_json(plan_path, {"campaign": campaign.name, "file": campaign.path,
                               "scoring": campaign.scoring, "keep": campaign.keep,
                               "goals": campaign.goals, "swept": list(campaign.swept),
                               "param_sets": [dict(id=p.id, label=p.label, values=p.values)
                                              for p in campaign.param_sets],
                               "runs": list(old_runs.values())})
        if os.path.isfile(campaign.path):           # (not for a campaign made in code)
            shutil.copyfile(campaign.path, os.path.join(self.dir, "campaign.yaml"))

    def plan(self):
        plan = read_json(os.path.join(self.dir, "plan.json"))
        if not isinstance(plan, dict):
            raise UserError("%s: not a campaign folder (no plan.json)" % self.dir)
        return plan

    # -- records -------------------------------------------------------------------------
    def record_path(self, name):
        return os.path.join(self.results_dir, name + ".json")

    def record(self, name):
        rec = read_json(self.record_path(name))
        return rec if isinstance(rec, dict) else None

    def records(self):
        if not os.path.isdir(self.results_dir):
            return []
        out = [self.record(f[:-5]) for f in sorted(os.listdir(self.results_dir))
               if f.endswith(".json")]
        return [r for r in out if r]

    def finished(self, name, digest=None):
        rec = self.record(name)
        return bool(rec) and rec.get("status") == DONE and (
            digest is None or rec.get("digest") == digest)

    def write_record(self, rec):
        write_json(self.record_path(rec["run"]), rec)

    # -- the table -----------------------------------------------------------------------
    def table(self):
        try:
            with open(self.table_path, newline="") as fh:
                return list(csv.DictReader(fh))
        except OSError:
            return []

    def append_row(self, rec):
        """One row for an ended task, written through to the disk."""
        new = not os.path.exists(self.table_path)
        os.makedirs(self.dir, exist_ok=True)
        row = {k: rec.get(k) for k in TABLE_COLUMNS}
        row["failures"] = "; ".join(rec.get("failures") or [])
        with open(self.table_path, "a", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=TABLE_COLUMNS)
            if new:
                writer.writeheader()
            writer.writerow({k: "" if v is None else v for k, v in row.items()})
            fh.flush()
            os.fsync(fh.fileno())

    def reconcile(self):
        """Rows for records whose task ended while no runner was there to add them (a
        runner stopped while a worker finished): returns how many were added."""
        have = {(r["run"], r["session"], str(r["attempt"])) for r in self.table()}
        added = 0
        for rec in self.records():
            if (rec.get("run"), rec.get("session"), str(rec.get("attempt"))) not in have:
                self.append_row(rec)
                added += 1
        return added

    # -- attempts ------------------------------------------------------------------------
    def _attempts_path(self, name):
        return os.path.join(self.attempts_dir, name + ".jsonl")

    def attempts(self, name):
        try:
            with open(self._attempts_path(name)) as fh:
                return [json.loads(line) for line in fh if line.strip()]
        except (OSError, ValueError):
            return []

    def _append_attempt(self, name, event):
        os.makedirs(self.attempts_dir, exist_ok=True)
        with open(self._attempts_path(name), "a") as fh:
            fh.write(json.dumps(event) + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def lost_attempts(self, name, session):
        """Attempts of ``session`` that started and never ended (their worker died)."""
        events = [e for e in self.attempts(name) if e.get("session") == session]
        ended = {e["attempt"] for e in events if e.get("event") == "end"}
        return [e for e in events if e.get("event") == "start" and e["attempt"] not in ended]

    def start_attempt(self, name, session):
        """Record the start of an attempt; returns its number in the session (1, 2, ...)."""
        n = 1 + sum(1 for e in self.attempts(name)
                    if e.get("session") == session and e.get("event") == "start")
        self._append_attempt(name, {"session": session, "attempt": n, "event": "start",
                                    "host": socket.gethostname(), "pid": os.getpid(),
                                    "time": time.strftime("%Y-%m-%d %H:%M:%S")})
        return n

    def end_attempt(self, name, session, attempt, status):
        self._append_attempt(name, {"session": session, "attempt": attempt, "event": "end",
                                    "status": status, "time": time.strftime("%Y-%m-%d %H:%M:%S")})


def lost_reason(lost):
    """The reason text of a run whose attempts were lost with their workers."""
    return "worker lost during %s" % ", ".join(
        "attempt %d (%s, pid %s, started %s)" % (e["attempt"], e.get("host"), e.get("pid"),
                                                  e.get("time")) for e in lost)
