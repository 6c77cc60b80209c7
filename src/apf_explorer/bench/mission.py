"""bench/mission: whole missions measured against issue 5's goal (worst case, id 8, in
at most 200 s of simulated time with zero contacts; the technical report's run took
316 s, chapter 8).

Each mission is ``launch/mission.launch`` on its own private master, headless, as fast
as the machine allows (real_time_factor 0, the launch file's default lockstep, so the
load does not change the run), recording a bag (record:=true) so that the supervisor's
bag analysis (:mod:`.report`) runs: :func:`apf_explorer.bench.runner.run_mission`.
The lockstep topics reported are the simulator's ``lockstep_topics`` parameter as the
launch set it. What each id should end with comes from the world
(:func:`apf_explorer.worlds.generator.marker_rooms`: the generator's metadata beside a
generated world, else the rooms of the world's own mission file); when the world's
rooms cannot be told, the outcome is not judged. Issue 5's time goal and the
report's 316 s are about the original world only. From each run folder:

- ``result.json`` (navigation node + supervisor): outcome, room, simulated and wall
  time of the mission (first planner cycle to the end), odometry path length, local
  minima, contacts;
- ``analysis.json`` (analyze_bag): odometry error against ground truth (mean, max),
  ground-truth path length;
- ``mission.bag``: the ground truth (/ground_truth/odom: where the robot ended, the
  path the lidar saw the walls from) and the simulator's contact count (/sim/contacts);
- ``map.yaml`` (map_saver): the map's scores against the SDF geometry
  (:mod:`.map_scores`, as bench/map_accuracy and the bag report score maps): occupied
  precision, wall recall along the ground-truth path, false-occupied rate, wall
  displacement.

Each mission is checked on ground truth (:mod:`.mission_checks`, as the Monte-Carlo
run is): outcome, room, home within 0.5 m of the base, contacts the larger of the
supervisor's and the bag's count; each is a column and a goal, as are the map goals.

The real-time factor is simulated over wall time of the mission itself. The JSON names
the machine (:func:`apf_explorer.bench.perf.machine_info`). Rospy is only imported
to run missions; the table, JSON and goal code is plain Python (tested by
test/unit/test_mission_bench.py).
"""
import math
import os
import sys
import time
from dataclasses import asdict

from apf_explorer.analysis import map_scores
from apf_explorer.analysis.mission_checks import (CONTACT_LIMIT, HOME_TOLERANCE, bag_of,
                                                  check_mission, contacts_cell, marked,
                                                  read_bag_truth, row_fields, world_base)
from apf_explorer.bench import PKG_DIR, RESULTS_DIR
from apf_explorer.bench.perf import machine_info
from apf_explorer.bench.runner import expected_outcome, run_mission
from apf_explorer.errors import ArgumentParser, UserError
from apf_explorer.jsonio import read_json, write_json
from apf_explorer.worlds.generator import marker_rooms

DEFAULT_WORLD = os.path.join(PKG_DIR, "worlds", "rooms.world")
DEFAULT_OUT = os.path.join(RESULTS_DIR, "mission.json")
DEFAULT_IDS = (582, 26, 8)

LOCKSTEP_PARAM = "/sim/lockstep_topics"      # the simulator's, as the launch set it
#: Issue 5's goal (in the original world): the worst case ...
WORST_CASE_ID = 8
WORST_CASE_LIMIT = 200.0        # [s] simulated
#: ... with zero contacts (every mission here): mission_checks.CONTACT_LIMIT
#: The technical report's worst-case run (chapter 8: "The whole simulation lasts 316 s").
REPORT_SIM_TIME = {8: 316.0}

ODOM_ERROR_KEY = "Odometry error norm, mean / max [m]"       # analysis.report.key_figures
TRUTH_PATH_KEY = "Path length, ground truth [m]"


# --------------------------------------------------------------------- measuring


def _number(value):
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def measure_run(marker_id, run_dir, world_path=DEFAULT_WORLD, launch_wall=None, rooms=None,
                truth=None, base=None):
    """One table row (dict) from a finished mission's run folder. ``rooms``: {id: room}
    of the world (None: outcomes not judged); ``truth``: its
    :class:`~.map_scores.TrueWorld` (default: loaded from ``world_path``); ``base``: the
    mission's base (default :func:`.mission_checks.world_base`)."""
    result = read_json(os.path.join(run_dir, "result.json")) or {}
    analysis = read_json(os.path.join(run_dir, "analysis.json")) or {}
    if not isinstance(result, dict):
        result = {}
    figures = {}
    runs = analysis.get("runs") if isinstance(analysis, dict) else None
    if isinstance(runs, list) and runs and isinstance(runs[0], dict):
        figures = runs[0].get("key_figures") or {}
    odom_error = figures.get(ODOM_ERROR_KEY) if isinstance(figures, dict) else None
    sim, wall = result.get("sim_time_s"), result.get("wall_time_s")
    bag = read_bag_truth(bag_of(run_dir, result))
    expected, room = expected_outcome(rooms, marker_id)
    checked = check_mission(expected, room, result or None, bag.track,
                            base if base is not None else world_base(world_path),
                            bag.contacts)
    truth = truth or map_scores.TrueWorld.from_sdf(world_path)
    path = bag.track.poses() if bag.track is not None else None
    scores = map_scores.score_map_file(os.path.join(run_dir, "map.yaml"), truth, path=path)
    row = {
        "marker_id": int(marker_id),
        "outcome": result.get("outcome", "no result"),
        "reason": result.get("reason"),
        "found_in_room": result.get("found_in_room"),
        "rooms_visited": result.get("rooms_visited"),
        "sim_time_s": sim if _number(sim) else None,
        "wall_time_s": wall if _number(wall) else None,
        "real_time_factor": sim / wall if _number(sim) and _number(wall) and wall > 0 else None,
        "launch_wall_s": launch_wall,
        "path_length_m": result.get("path_length_m"),
        "path_length_truth_m": figures.get(TRUTH_PATH_KEY) if figures else None,
        "local_minima": result.get("local_minima"),
        "odom_error_mean_m": odom_error.get("mean") if isinstance(odom_error, dict) else None,
        "odom_error_max_m": odom_error.get("max") if isinstance(odom_error, dict) else None,
        "bag_note": bag.note,
        "map_scores": scores.as_dict() if scores else None,
        "map_failures": map_scores.failures(scores),
        "run_dir": run_dir,
    }
    row.update(row_fields(checked))
    row["check_ok"] = checked.ok and not row["map_failures"]
    return row


def _map_score(row, key):
    scores = row.get("map_scores")
    return scores.get(key) if isinstance(scores, dict) else None


def run_and_measure(marker_id, run_dir, world, wall_timeout, log=print, rooms=None,
                    truth=None):
    """One mission (:func:`~apf_explorer.bench.runner.run_mission`) and its table row,
    with the lockstep topics it ran with. UserError if it did not end in time."""
    run = run_mission(marker_id, run_dir, wall_timeout, world=world,
                      read_params=[LOCKSTEP_PARAM], log=log)
    if run.timed_out:
        raise UserError("mission.launch for %s did not end within %.0f s of wall time; see %s"
                        % (marker_id, wall_timeout, run.log_path))
    row = measure_run(marker_id, run_dir, world, run.wall_s, rooms=rooms, truth=truth)
    row["lockstep_topics"] = run.params.get(LOCKSTEP_PARAM)
    row["node_errors"] = [e.get("message") for e in run.node_errors]
    return row


# --------------------------------------------------------------------- goals, table


def check_goals(rows, marker_rooms, original_world=True):
    """[(goal, measured text, met: True/False/None = not measured)]. ``marker_rooms``:
    {id: room} of the world (None: unknown, outcomes not judged); ``original_world``:
    issue 5's time goal applies (it is about the original world)."""
    goals = []
    for row in rows:
        outcome, room = expected_outcome(marker_rooms, row["marker_id"])
        got = "%s%s" % (row["outcome"], " in %s" % row["found_in_room"]
                        if row.get("found_in_room") else "")
        if outcome is None:
            goals.append(("id %d: outcome" % row["marker_id"], got + " (rooms unknown)", None))
        else:
            want = "found in %s" % room if room else "not_found"
            goals.append(("id %d: %s" % (row["marker_id"], want), got,
                          row["outcome"] == outcome and row.get("found_in_room") == room))
        contacts = row.get("contacts")
        goals.append(("id %d: %d contacts" % (row["marker_id"], CONTACT_LIMIT),
                      "%s contacts" % contacts_cell(row),
                      contacts is not None and contacts <= CONTACT_LIMIT))
        home = row.get("home_m")
        goals.append(("id %d: home <= %.1f m (truth)" % (row["marker_id"], HOME_TOLERANCE),
                      "-" if home is None else "%.2f m" % home,
                      home is not None and home <= HOME_TOLERANCE))
        scores = row.get("map_scores")
        for name, measured, met in map_scores.check(
                map_scores.MapScores(**scores) if isinstance(scores, dict) else None):
            goals.append(("id %d: %s" % (row["marker_id"], name), measured, met))
    worst = [r for r in rows if r["marker_id"] == WORST_CASE_ID]
    name = "id %d: <= %.0f s simulated" % (WORST_CASE_ID, WORST_CASE_LIMIT)
    if not original_world:
        goals.append((name, "another world", None))
        return goals
    if not worst:
        goals.append((name, "not run", None))
    for row in worst:
        sim = row.get("sim_time_s")
        goals.append((name, "-" if sim is None else "%.1f s" % sim,
                      sim is not None and sim <= WORST_CASE_LIMIT
                      and row["outcome"] == "found"))
    return goals


def missed(goals):
    return [g for g in goals if g[2] is False]


def _cell(value, fmt):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return fmt % value


COLUMNS = [  # (header, row key, format)
    ("id", "marker_id", "%d"),
    ("outcome", "outcome", "%s"),
    ("room", "found_in_room", "%s"),
    ("sim [s]", "sim_time_s", "%.1f"),
    ("wall [s]", "wall_time_s", "%.1f"),
    ("RTF", "real_time_factor", "%.2f"),
    ("path [m]", "path_length_m", "%.1f"),
    ("contacts (sup/bag)", "contacts_text", "%s"),
    ("home [m]", "home_text", "%s"),
    ("minima", "local_minima", "%d"),
    ("odom err mean [m]", "odom_error_mean_m", "%.3f"),
    ("odom err max [m]", "odom_error_max_m", "%.3f"),
    ("map precision", "map_precision_pct", "%.1f %%"),
    ("wall recall", "map_recall_pct", "%.1f %%"),
    ("false occ.", "map_false_occupied_pct", "%.2f %%"),
    ("wall displ. p95 / max [m]", "map_displacement_text", "%s"),
    ("check", "check_text", "%s"),
]


def _pct(value):
    return None if value is None else 100.0 * value


def _display(row):
    """The row with the derived cells of the table (percentages, marks of failed checks)."""
    d, m = _map_score(row, "displacement_m"), _map_score(row, "displacement_max_m")
    home = row.get("home_m")
    return dict(
        row, outcome=marked(row, "outcome", str(row.get("outcome"))),
        found_in_room=None if row.get("found_in_room") is None
        else marked(row, "room", str(row["found_in_room"])),
        contacts_text=marked(row, "contacts", contacts_cell(row)),
        home_text=None if home is None else marked(row, "home", "%.2f" % home),
        map_precision_pct=_pct(_map_score(row, "precision")),
        map_recall_pct=_pct(_map_score(row, "recall")),
        map_false_occupied_pct=_pct(_map_score(row, "false_occupied")),
        map_displacement_text=None if d is None else "%.3f / %.3f" % (d, m),
        check_text=None if "check_ok" not in row else "ok" if row["check_ok"] else
        "FAIL: " + "; ".join(row.get("check_failures", []) + row.get("map_failures", [])))


def table(rows, goals, original_world=True):
    """The printed lines: the table, the report comparison (original world), the goals."""
    cells = [[h for h, _, _ in COLUMNS]]
    for row in rows:
        row = _display(row)
        cells.append([_cell(row.get(k), f) for _, k, f in COLUMNS])
    widths = [max(len(c[i]) for c in cells) for i in range(len(COLUMNS))]
    fmt = lambda c: "| " + " | ".join(v.rjust(w) for v, w in zip(c, widths)) + " |"  # noqa
    rule = "|" + "|".join("-" * (w + 1) + ":" for w in widths) + "|"
    lines = [fmt(cells[0]), rule] + [fmt(c) for c in cells[1:]]
    lines.append("")
    for mid, ref in sorted(REPORT_SIM_TIME.items()) if original_world else ():
        here = [r for r in rows if r["marker_id"] == mid]
        sim = here[0].get("sim_time_s") if here else None
        lines.append("id %d: %s simulated here; the technical report's run: %.0f s "
                     "(chapter 8); goal (issue 5): <= %.0f s simulated, %d contacts"
                     % (mid, "-" if sim is None else "%.1f s" % sim, ref, WORST_CASE_LIMIT,
                        CONTACT_LIMIT))
    for name, got, met in goals:
        lines.append("goal %-40s %-22s %s" % (name, got,
                                               {True: "met", False: "MISSED",
                                                None: "not measured"}[met]))
    return lines


def to_json(rows, goals, meta=None):
    return {
        "benchmark": "mission",
        "meta": dict(meta or {}),
        "goal": {"worst_case_id": WORST_CASE_ID, "sim_time_limit_s": WORST_CASE_LIMIT,
                 "contacts": CONTACT_LIMIT, "report_sim_time_s": REPORT_SIM_TIME,
                 "home_tolerance_m": HOME_TOLERANCE,
                 "map": dict(asdict(map_scores.GOALS),
                             displacement_percentile=map_scores.DISPLACEMENT_PERCENTILE,
                             tolerance_cells=map_scores.TOLERANCE_CELLS)},
        "missions": rows,
        "goals": [{"goal": n, "measured": g, "met": m} for n, g, m in goals],
        "all_goals_met": not missed(goals),
    }


# --------------------------------------------------------------------- command line


def parse_ids(text):
    """'582,26 8' -> [582, 26, 8]; UserError (one line) for anything else."""
    from apf_explorer.navigation.mission import parse_marker_id
    from apf_explorer.params import ParamError
    ids = []
    for item in text.replace(",", " ").split():
        try:
            ids.append(parse_marker_id(item, "--ids item"))
        except ParamError as err:
            raise UserError(str(err))
    if not ids:
        raise UserError("--ids %r: expected marker ids, e.g. 582,26,8" % text)
    return ids


def parse_args(argv):
    p = ArgumentParser(prog="bench/mission", description=(
        "Whole missions (mission.launch, headless, real_time_factor 0, lockstep, "
        "recording) for each id; prints a table and the goal of issue 5."))
    p.add_argument("--ids", default=",".join(map(str, DEFAULT_IDS)),
                   help="marker ids, comma separated (default 582,26,8)")
    p.add_argument("--runs-dir", default="",
                   help="folder for the run folders (default runs/bench_mission-<date-time>)")
    p.add_argument("--out", default=DEFAULT_OUT, help="JSON results (default %(default)s)")
    p.add_argument("--world", default="", help="SDF world (default worlds/rooms.world)")
    p.add_argument("--wall-timeout", type=float, default=3600.0,
                   help="per mission, seconds of wall time (default %(default)s)")
    return p.parse_args(argv)


def same_file(a, b):
    return os.path.realpath(a) == os.path.realpath(b)


def main(argv=None):
    """Entry point of bench/mission; returns 0 if every goal is met, 1 otherwise."""
    args = parse_args(sys.argv[1:] if argv is None else argv)
    ids = parse_ids(args.ids)
    runs_dir = os.path.abspath(args.runs_dir or os.path.join(
        PKG_DIR, "runs", time.strftime("bench_mission-%Y%m%d-%H%M%S")))
    world = os.path.abspath(args.world) if args.world else DEFAULT_WORLD
    if not os.path.isfile(world):
        raise UserError("--world %s: no such file" % args.world)
    rooms = marker_rooms(world)
    truth = map_scores.TrueWorld.from_sdf(world)
    original = same_file(world, DEFAULT_WORLD)
    print("bench/mission: world %s; expected rooms %s" % (world, "unknown (outcomes not "
          "judged)" if rooms is None else ", ".join("%d %s" % kv for kv in sorted(rooms.items()))))
    machine_start = machine_info()
    rows = []
    for mid in ids:
        rows.append(run_and_measure(mid, os.path.join(runs_dir, "id_%d" % mid), world,
                                    args.wall_timeout, rooms=rooms, truth=truth))
        print("mission %d: %s, %s s simulated" % (mid, rows[-1]["outcome"],
                                                 rows[-1]["sim_time_s"]))
        sys.stdout.flush()
    goals = check_goals(rows, rooms, original)
    machine = dict(machine_info(), loadavg_start=machine_start["loadavg"])
    print()
    print("\n".join(table(rows, goals, original)))
    print("machine: %s, %d cores, load average %s (at the start %s)" % (
        machine["model"], machine["cores"], " ".join("%.2f" % v for v in machine["loadavg"]),
        " ".join("%.2f" % v for v in machine["loadavg_start"])))
    lockstep = [r["lockstep_topics"] for r in rows]
    write_json(args.out, to_json(rows, goals, {
        "world": world, "original_world": original, "marker_rooms": rooms,
        "runs_dir": runs_dir, "ids": ids, "real_time_factor": 0,
        "lockstep_topics": lockstep[0] if lockstep and all(
            t == lockstep[0] for t in lockstep) else "per mission (see missions)",
        "record": True, "machine": machine, "date": time.strftime("%Y-%m-%d %H:%M:%S")}))
    print("wrote %s" % args.out)
    return 1 if missed(goals) else 0
