"""Success over unseen worlds: the Monte-Carlo benchmark's logic (issue 9).

``bench/montecarlo N`` is a thin wrapper around :func:`main`, which runs the campaign
``campaigns/montecarlo.yaml`` (its ``montecarlo`` world entry set to N random worlds,
``--trap`` trap worlds and ``--seed``) on the campaign runner
(:mod:`apf_explorer.campaign`: Dask, a LocalCluster of one worker per 2 cores unless
``--scheduler``; the campaign folder ``--out`` is resumed when it exists). It

1. plans N runs from one seed (:func:`plan_runs`): per run a world seed, a noise seed
   (``mission.launch seed:=``, the sensors' noise and the random escapes) and the
   marker id to search, one of the world's three or, one time in ten, an id in no
   room; plus ``--trap`` runs on trap worlds, searching the trap room's marker;
2. generates each world with :mod:`apf_explorer.worlds.generator` into the run's folder;
3. runs ``mission.launch`` headless on a private master (real_time_factor 0, lockstep
   as the launch's default, recording the bag, run_dir = the run's folder), waits for
   it to end by itself (generous wall timeout): :func:`apf_explorer.campaign.task.execute`
   with :func:`.runner.run_mission`, as bench/mission does;
4. scores the run (:func:`score_run`) from its result.json, navigation_result.json
   (the local minima with their times) and the bag's ground truth
   (/ground_truth/odom, /sim/contacts) with the checks bench/mission makes too
   (:func:`.mission_checks.check_mission`, each a column of the table): the right
   outcome (``found`` in the marker's room, ``not_found`` for the absent id), the robot
   back within ``base_tolerance`` of the base by ground truth, and no contact, counted
   as the larger of the supervisor's and the bag's counts. A trap run must also meet the U (enter its pocket, or meet a local
   minimum near it: a run that never does has not tested the trap and fails) and get
   through it (``trap_through_margin`` past its back along the leg) within
   ``trap_window`` of simulated time after the first local minimum near it or after
   entering it (:func:`trap_timing`), whichever came first;
5. keeps each failed run's folder (world, metadata, bag, logs, result, status.log and
   the bag analysis drawn over the generated world), deletes successful ones unless
   ``--keep-all``; prints the table and the summary (:func:`summarize`): success rate,
   contacts, local minima, the mission-time distribution (min / median / p90 / max
   simulated seconds); writes bench/results/montecarlo.json and montecarlo.md, and
   the campaign's report (DIR/report.md, :mod:`apf_explorer.campaign.report`).

Exit status 0 when the goals are met (success rate >= ``goal_rate``, every trap run a
success, no contact in any run), 1 otherwise, 2 for bad input. Every figure is in
simulated time except the wall time shown for information.
"""
import math
import os
import sys
import time
from dataclasses import asdict, dataclass
from typing import Optional

import numpy as np

from apf_explorer.analysis.mission_checks import (HOME_TOLERANCE, Track, bag_of,
                                                  check_mission, contacts_cell, marked,
                                                  read_bag_truth, row_fields)
from apf_explorer.bench import PKG_DIR, RESULTS_DIR
from apf_explorer.bench.runner import expected_outcome
from apf_explorer.errors import ArgumentParser, UserError
from apf_explorer.jsonio import read_json, write_json
from apf_explorer.params import ParamError, check_value

DEFAULT_RUNS = 20        # issue 9: 19 successes in 20 runs
DEFAULT_TRAPS = 2
SEED_RANGE = 10 ** 6          # world and noise seeds are drawn in 0 .. SEED_RANGE - 1
DEFAULT_CAMPAIGN = os.path.join(PKG_DIR, "campaigns", "montecarlo.yaml")


# ----------------------------------------------------------------------- configuration


@dataclass(frozen=True)
class BenchConfig:
    """The ``bench`` section of config/montecarlo.yaml (units and reasons there)."""
    absent_id: int = 99
    absent_probability: float = 0.1
    base_tolerance: float = HOME_TOLERANCE
    trap_window: float = 60.0
    trap_entry_margin: float = 0.5
    trap_minimum_radius: float = 3.0
    trap_through_margin: float = 0.5
    goal_rate: float = 0.95
    wall_timeout: float = 5400.0


def bench_config_from_dict(section):
    """A checked :class:`BenchConfig`; ParamError naming the parameter for a bad value."""
    d = dict(section or {})
    default = BenchConfig()
    values = {}
    for key, value in asdict(default).items():
        kind = int if isinstance(value, int) else float
        limits = {"minimum": 0}
        if key in ("absent_probability", "goal_rate"):
            limits["maximum"] = 1.0
        if key == "absent_id":
            limits = {"minimum": 0, "maximum": 1023}
        values[key] = check_value("bench." + key, d.get(key, value), kind, **limits)
    return BenchConfig(**values)


def load_bench_config(path):
    from apf_explorer.worlds.config import read_yaml
    doc = read_yaml(path, "configuration")
    try:
        return bench_config_from_dict(doc.get("bench"))
    except ParamError as err:
        raise UserError("%s: %s" % (path, err)) from None


# ---------------------------------------------------------------------------- plan


@dataclass(frozen=True)
class RunSpec:
    """One planned run: ``kind`` 'random' (a generated world) or 'trap'."""
    name: str
    kind: str
    world_seed: int
    noise_seed: int
    marker_id: Optional[int]     # None for trap runs: the trap room's marker
    variant: Optional[int] = None   # trap runs: index into worlds.config.trap_variants


def plan_runs(n, traps, seed, ids, cfg=BenchConfig(), variants=0, variant=None):
    """The runs of one benchmark: ``n`` random worlds (ids drawn among ``ids``, the absent
    id with probability ``absent_probability``), then ``traps`` trap worlds, cycling
    through the ``variants`` trap variants (worlds.config.trap_variants: every leg, mid-leg
    and at a door, U and L) from a random one, so that a run of ``variants`` traps or
    more meets each; 0 variants: the configured default U; ``variant`` (an index): every
    trap run of that variant."""
    if cfg.absent_id in ids:
        raise UserError("bench.absent_id=%d is a marker of the world (%s): choose another"
                        % (cfg.absent_id, ", ".join(map(str, ids))))
    rng = np.random.default_rng(int(seed))
    runs = []
    for i in range(n):
        world_seed, noise_seed = (int(v) for v in rng.integers(0, SEED_RANGE, size=2))
        absent = rng.random() < cfg.absent_probability
        pick = int(rng.integers(0, len(ids)))
        runs.append(RunSpec("world_%02d" % (i + 1), "random", world_seed, noise_seed,
                            cfg.absent_id if absent else int(ids[pick])))
    # the first variant from a stream of its own: the seeds stay those of the plan
    # without variants
    first = int(np.random.default_rng([int(seed), 14]).integers(0, variants)) if variants else 0
    for i in range(traps):
        world_seed, noise_seed = (int(v) for v in rng.integers(0, SEED_RANGE, size=2))
        which = variant if variant is not None else (first + i) % variants if variants else None
        runs.append(RunSpec("trap_%02d" % (i + 1), "trap", world_seed, noise_seed, None, which))
    return runs


# ---------------------------------------------------------------------------- scoring


def marker_rooms(meta):
    """{marker id: room} of a generated world's metadata."""
    return {int(m["id"]): m["room"] for m in meta["markers"]}


def trap_timing(trap, track, minima, cfg=BenchConfig()):
    """When the robot met the U and when it got past it (simulated seconds).

    ``t_enter``: first ground-truth sample in the pocket (between the arms, from
    ``trap_entry_margin`` in front of the mouth to the back); ``t_minimum``: first local
    minimum (navigation_result.json's ``minima``) within ``trap_minimum_radius`` of the
    U's centre; ``t_start`` the earlier of the two; ``t_through``: first sample after it
    more than ``trap_through_margin`` past the back's outer face along the U's axis;
    ``escape_s`` = t_through - t_start. None where it did not happen.
    """
    back, d, l = (np.asarray(trap[k], dtype=float) for k in ("back", "direction", "left"))
    w, depth, thick = trap["inner_width"], trap["depth"], trap["thickness"]
    out = {"t_enter": None, "t_minimum": None, "t_start": None, "t_through": None,
           "escape_s": None}
    if len(track.t):
        rel = np.column_stack((track.x, track.y)) - back
        a, b = rel @ d, rel @ l
        pocket = (a >= -depth - cfg.trap_entry_margin) & (a <= 0.0) & (np.abs(b) <= w / 2.0)
        if pocket.any():
            out["t_enter"] = float(track.t[np.argmax(pocket)])
    centre = back - d * depth / 2.0
    near = [m["t"] for m in minima or []
            if math.hypot(m["x"] - centre[0], m["y"] - centre[1]) <= cfg.trap_minimum_radius]
    if near:
        out["t_minimum"] = float(min(near))
    starts = [v for v in (out["t_enter"], out["t_minimum"]) if v is not None]
    if starts and len(track.t):
        out["t_start"] = min(starts)
        after = (track.t >= out["t_start"]) & (a > thick + cfg.trap_through_margin)
        if after.any():
            out["t_through"] = float(track.t[np.argmax(after)])
            out["escape_s"] = round(out["t_through"] - out["t_start"], 2)
    return out


def score_run(spec, meta, result, nav_result, track, contacts_max=None, cfg=BenchConfig(),
              note=None):
    """The record of one run: what was expected, what happened, success, and why not.

    ``result``: the run's result.json (None if missing), ``nav_result``: its
    navigation_result.json (None if missing), ``track``: ground truth (None if no bag),
    ``contacts_max``: the largest /sim/contacts count in the bag.
    """
    marker_id = spec.marker_id if spec.kind != "trap" else meta["trap"]["marker_id"]
    outcome_expected, room_expected = expected_outcome(marker_rooms(meta), marker_id)
    result = result or {}
    failures = []
    rec = {"name": spec.name, "kind": spec.kind, "world_seed": spec.world_seed,
           "noise_seed": spec.noise_seed, "marker_id": marker_id,
           "expected": outcome_expected, "expected_room": room_expected,
           "outcome": result.get("outcome"), "found_in_room": result.get("found_in_room"),
           "reason": result.get("reason"), "rooms_visited": result.get("rooms_visited"),
           "ids_seen": (nav_result or {}).get("ids_seen", result.get("ids_seen")),
           "sim_time_s": result.get("sim_time_s"), "wall_time_s": result.get("wall_time_s"),
           "path_length_m": result.get("path_length_m"),
           "local_minima": result.get("local_minima"),
           "variant": (meta.get("trap") or {}).get("variant"), "trap": None}
    if note:
        failures.append(note)
    checked = check_mission(outcome_expected, room_expected, result or None, track,
                            meta["base"], contacts_max, cfg.base_tolerance)
    failures += checked.failures()
    fields = row_fields(checked)
    del fields["check_failures"]                 # they are in the run's failures
    rec.update(fields, base_distance_m=fields.pop("home_m"))
    if spec.kind == "trap":
        timing = trap_timing(meta["trap"], track if track is not None else
                             Track(np.zeros(0), np.zeros(0), np.zeros(0)),
                             (nav_result or {}).get("minima"), cfg)
        timing["entered"] = timing["t_start"] is not None
        rec["trap"] = timing
        if not timing["entered"]:
            # the trap was not tested: the robot never came into its pocket nor met a
            # local minimum near it (it went round it, or stopped before it)
            failures.append("trap not entered: the robot neither entered the U's pocket nor "
                            "met a local minimum within %.1f m of it" % cfg.trap_minimum_radius)
        else:
            if timing["t_through"] is None:
                failures.append("never got through the trap (met at %.1f s)"
                                % timing["t_start"])
            elif timing["escape_s"] > cfg.trap_window:
                failures.append("got through the trap %.1f s after meeting it (limit %.0f s)"
                                % (timing["escape_s"], cfg.trap_window))
    rec["failures"] = failures
    rec["success"] = not failures
    return rec


def distribution(values):
    """n, min, median, p90, max of the values that are not None; None without any."""
    v = np.asarray([x for x in values if x is not None], dtype=float)
    if not len(v):
        return None
    return {"n": int(len(v)), "min": round(float(v.min()), 1),
            "median": round(float(np.median(v)), 1),
            "p90": round(float(np.percentile(v, 90)), 1), "max": round(float(v.max()), 1)}


def summarize(records, cfg=BenchConfig()):
    """Totals over the run records, and whether the goals are met."""
    random_runs = [r for r in records if r["kind"] == "random"]
    traps = [r for r in records if r["kind"] == "trap"]
    ok = sum(1 for r in random_runs if r["success"])
    contacts = [r["contacts"] for r in records]
    summary = {
        "runs": len(random_runs), "successes": ok,
        "success_rate": round(ok / len(random_runs), 4) if random_runs else None,
        "trap_runs": len(traps), "trap_successes": sum(1 for r in traps if r["success"]),
        "traps_entered": sum(1 for r in traps if r["trap"] and r["trap"]["entered"]),
        "trap_escape_s": distribution(r["trap"]["escape_s"] for r in traps if r["trap"]),
        "runs_with_contacts": sum(1 for c in contacts if c is None or c > 0),
        "contacts_total": int(sum(c for c in contacts if c is not None)),
        "local_minima_total": int(sum(r["local_minima"] or 0 for r in records)),
        "runs_with_local_minima": sum(1 for r in records if r["local_minima"]),
        "mission_time_s": distribution(r["sim_time_s"] for r in random_runs),
        "mission_time_all_s": distribution(r["sim_time_s"] for r in records),
        "absent_id_runs": sum(1 for r in random_runs if r["expected"] == "not_found"),
        "failed": [r["name"] for r in records if not r["success"]],
    }
    missed = []
    if random_runs and ok < math.ceil(cfg.goal_rate * len(random_runs) - 1e-9):
        missed.append("%d of %d successes (goal %.0f %%)" % (ok, len(random_runs),
                                                            100 * cfg.goal_rate))
    if summary["trap_successes"] < len(traps):
        missed.append("%d of %d trap runs failed" % (len(traps) - summary["trap_successes"],
                                                     len(traps)))
    if summary["runs_with_contacts"]:
        missed.append("%d run(s) with contacts" % summary["runs_with_contacts"])
    if not records:
        missed.append("no runs")
    summary["goals_missed"] = missed
    summary["goal_met"] = not missed
    return summary


def _cell(v, fmt="%s"):
    return "-" if v is None else fmt % v


def table_rows(records):
    """(header, rows) of the per-run table."""
    header = ["run", "world seed", "noise seed", "id", "expected", "outcome", "room",
              "sim time [s]", "local minima", "contacts (sup/bag)", "home [m] (truth)",
              "trap escape [s]", "result"]
    rows = []
    for r in records:
        trap = r["trap"]
        escape = None if trap is None else (
            "not entered" if not trap["entered"] else
            "%.1f" % trap["escape_s"] if trap["escape_s"] is not None else "stuck")
        rows.append([r["name"] + (" (%s)" % r["variant"] if r.get("variant") else ""),
                     _cell(r["world_seed"]), _cell(r["noise_seed"]),
                     _cell(r["marker_id"]),
                     r["expected"] + ("" if r["expected_room"] is None
                                      else " (%s)" % r["expected_room"]),
                     marked(r, "outcome", _cell(r["outcome"])),
                     marked(r, "room", _cell(r["found_in_room"])),
                     _cell(r["sim_time_s"], "%.1f"), _cell(r["local_minima"]),
                     marked(r, "contacts", contacts_cell(r)),
                     marked(r, "home", _cell(r["base_distance_m"], "%.2f")),
                     _cell(escape), "ok" if r["success"] else "FAIL: " + "; ".join(
                         r["failures"])])
    return header, rows


def summary_lines(summary):
    s = summary
    t = s["mission_time_s"]
    lines = ["successes: %s of %d random worlds (%s), %d of %d trap worlds" % (
        s["successes"], s["runs"], "-" if s["success_rate"] is None
        else "%.0f %%" % (100 * s["success_rate"]), s["trap_successes"], s["trap_runs"]),
        "contacts: %d in total, %d run(s) with contacts" % (s["contacts_total"],
                                                             s["runs_with_contacts"]),
        "local minima: %d in total, in %d run(s)" % (s["local_minima_total"],
                                                    s["runs_with_local_minima"])]
    if t:
        lines.append("mission time (random worlds, simulated): min %.1f / median %.1f / "
                     "p90 %.1f / max %.1f s (%d runs)" % (t["min"], t["median"], t["p90"],
                                                         t["max"], t["n"]))
    if s["trap_runs"]:
        e = s["trap_escape_s"]
        lines.append("traps entered: %d of %d; escape time %s" % (
            s["traps_entered"], s["trap_runs"], "-" if not e else
            "min %.1f / median %.1f / max %.1f s" % (e["min"], e["median"], e["max"])))
    lines.append("goals: %s" % ("met" if s["goal_met"] else "MISSED: " + "; ".join(
        s["goals_missed"])))
    return lines


def markdown(records, summary):
    """The Monte-Carlo table and summary as markdown."""
    header, rows = table_rows(records)
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(c.replace("|", "/") for c in row) + " |" for row in rows]
    out.append("")
    out += ["- " + line for line in summary_lines(summary)]
    return "\n".join(out) + "\n"


def text_table(records):
    header, rows = table_rows(records)
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h)
              for i, h in enumerate(header)]
    fmt = "  ".join("%%-%ds" % w for w in widths[:-1]) + "  %s"
    return [fmt % tuple(header)] + [fmt % tuple(r) for r in rows]


# --------------------------------------------------------------------- running missions


def read_run(run_dir):
    """(result, nav_result, track, contacts_max, statuses) of a finished run folder;
    None for what is missing. statuses: [(t, line)] where /mission/status changed."""
    result = read_json(os.path.join(run_dir, "result.json"))
    nav = read_json(os.path.join(run_dir, "navigation_result.json"))
    truth = read_bag_truth(bag_of(run_dir, result))
    return result, nav, truth.track, truth.contacts, truth.statuses


def write_status_log(run_dir, statuses):
    with open(os.path.join(run_dir, "status.log"), "w") as fh:
        for t, line in statuses:
            fh.write("%9.2f  %s\n" % (t, line))


def analyse_failure(run_dir, world):
    """The bag analysis (report.md, figures) of a failed run, over its own world."""
    from apf_explorer.analysis.cli import analyse
    bag = os.path.join(run_dir, "mission.bag")
    if not os.path.exists(bag):
        return "no bag to analyse"
    try:
        analyse([bag], out=run_dir, world=world)
    except Exception as err:  # noqa: BLE001 - the analysis is extra; the run is scored
        return "analysis failed: %s" % (str(err).splitlines() or ["?"])[0]
    return None


def write_results(records, summary, meta, results_dir=RESULTS_DIR, name="montecarlo"):
    """bench/results/<name>.json and .md; returns their paths."""
    json_path = write_json(os.path.join(results_dir, name + ".json"),
                           {"benchmark": meta, "summary": summary, "runs": records})
    md_path = os.path.join(results_dir, name + ".md")
    with open(md_path, "w") as fh:
        fh.write(markdown(records, summary))
    return json_path, md_path


def parse_args(argv):
    p = ArgumentParser(
        prog="bench/montecarlo",
        description="Run the mission on N generated worlds (markers moved on their rooms' "
                    "walls, cylinders moved, a new noise seed each) and on trap worlds, as "
                    "the campaign campaigns/montecarlo.yaml on the campaign runner; print "
                    "the success rate, contacts, local minima and mission times.")
    p.add_argument("n", nargs="?", type=int, default=DEFAULT_RUNS,
                   help="number of generated worlds (default %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    p.add_argument("--trap", type=int, default=DEFAULT_TRAPS, metavar="N",
                   help="number of trap worlds (default %(default)s)")
    p.add_argument("--variant", type=int, metavar="I",
                   help="every trap run of trap variant I (see --list-variants)")
    p.add_argument("--list-variants", action="store_true",
                   help="print the trap variants' indices and names, and exit")
    p.add_argument("--out", metavar="DIR",
                   help="the campaign folder (default runs/montecarlo-<date-time>; an "
                        "existing one is resumed)")
    p.add_argument("--keep-all", action="store_true",
                   help="keep every run's folder, not only the failures'")
    p.add_argument("--campaign", default=DEFAULT_CAMPAIGN,
                   help="the campaign file (default campaigns/montecarlo.yaml)")
    p.add_argument("--config", default=None,
                   help="scoring and generator configuration (default the campaign's, "
                        "config/montecarlo.yaml)")
    p.add_argument("--results", default=RESULTS_DIR, metavar="DIR",
                   help="where montecarlo.json/.md go (default bench/results)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="LocalCluster workers (default one per 2 cores; 0: in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler to run on")
    args = p.parse_args(argv)
    if args.list_variants:
        return args
    if args.n < 0 or args.trap < 0 or args.n + args.trap == 0:
        p.error("expected N >= 0 and --trap >= 0, not both 0 (got %d and %d)"
                % (args.n, args.trap))
    return args


def _set_plan(args):
    """The campaign file's edit: its montecarlo entry's counts, seed and variant, the
    configuration and what is kept, as the command line says."""
    def edit(doc):
        entries = [w for w in doc.get("worlds") or [] if isinstance(w, dict)
                   and "montecarlo" in w]
        if len(entries) != 1:
            raise UserError("%s: expected one 'montecarlo' entry in worlds"
                            % args.campaign)
        entries[0]["montecarlo"] = dict(random=args.n, traps=args.trap, seed=args.seed,
                                        variant=args.variant)
        if args.config:
            doc["scoring"] = os.path.abspath(args.config)
        if args.keep_all:
            doc["keep"] = "all"
    return edit


def main(argv=None):
    """bench/montecarlo: see the module docstring; returns the exit status."""
    from apf_explorer.campaign import report
    from apf_explorer.campaign.runner import run_campaign
    from apf_explorer.campaign.spec import load_campaign
    from apf_explorer.campaign.store import Store
    from apf_explorer.worlds.config import load_config, trap_variants
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if args.list_variants:
        for i, v in enumerate(trap_variants(load_config(args.config))):
            print("%2d %s" % (i, v.name))
        return 0
    campaign = load_campaign(args.campaign, _set_plan(args))
    cfg = load_bench_config(campaign.scoring)
    out_dir = os.path.abspath(args.out or os.path.join(
        PKG_DIR, "runs", "montecarlo-" + time.strftime("%Y%m%d-%H%M%S")))
    print("montecarlo: %d generated worlds + %d trap worlds, seed %d, runs in %s"
          % (args.n, args.trap, args.seed, out_dir))
    started = time.monotonic()
    counts = run_campaign(campaign, out_dir, args.scheduler, args.workers)
    if counts["interrupted"]:
        return 130
    store = Store(out_dir)
    records = [store.record(r.name) for r in campaign.runs]
    records = [r for r in records if r is not None]
    summary = summarize(records, cfg)
    meta = {"n": args.n, "traps": args.trap, "seed": args.seed, "out": out_dir,
            "campaign": os.path.relpath(campaign.path, PKG_DIR),
            "config": os.path.relpath(campaign.scoring, PKG_DIR)
            if campaign.scoring.startswith(PKG_DIR) else campaign.scoring,
            "bench": asdict(cfg), "wall_time_s": round(time.monotonic() - started, 1),
            "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    paths = write_results(records, summary, meta, args.results)
    report.write(out_dir, log=lambda line: None)
    print()
    for line in text_table(records):
        print(line)
    print()
    for line in summary_lines(summary):
        print(line)
    for path in list(paths) + [os.path.join(out_dir, "report.md")]:
        print("wrote %s" % path)
    return 0 if summary["goal_met"] else 1
