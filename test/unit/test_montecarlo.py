"""The Monte-Carlo benchmark's plan, scoring and summary (apf_explorer.bench.montecarlo),
on synthetic run results: no simulator. Criteria from issue 9: the right outcome in the
right room, back at the base within 0.5 m by ground truth, no contact; trap runs through
the U within 60 s simulated of meeting it; goals 19 of 20 and no contact anywhere."""
import json
import math
import os

import numpy as np
import pytest

from apf_explorer.bench import montecarlo as mc
from apf_explorer.bench import runner
from apf_explorer.params import ParamError

META = {"base": [0.0, 0.0],
        "markers": [{"id": 582, "room": "room1"}, {"id": 26, "room": "room2"},
                    {"id": 8, "room": "room3"}],
        "trap": None}
# a U whose back's inner face is at x = -3 (axis -x: the robot comes from +x),
# 1.8 m wide, 1.2 m deep, 0.2 m thick
TRAP = {"back": [-3.0, -1.5], "direction": [-1.0, 0.0], "left": [0.0, -1.0],
        "inner_width": 1.8, "depth": 1.2, "thickness": 0.2, "marker_id": 26,
        "marker_room": "room2"}
CFG = mc.BenchConfig()


def track(points, dt=0.1, t0=0.0):
    """Ground truth through ``points`` (x, y), one sample every dt."""
    p = np.asarray(points, dtype=float)
    return mc.Track(t0 + dt * np.arange(len(p)), p[:, 0], p[:, 1])


def result(outcome="found", room="room1", contacts=0, sim_time=100.0, minima=0):
    return {"outcome": outcome, "found_in_room": room, "contacts": contacts,
            "sim_time_s": sim_time, "local_minima": minima, "reason": "r"}


HOME = track([(3.0, 0.0), (1.0, 0.0), (0.1, 0.05)])
SPEC = mc.RunSpec("world_01", "random", 1, 2, 582)


# -------------------------------------------------------------------------------- plan


def test_plan_is_deterministic_and_absent_one_time_in_ten():
    a = mc.plan_runs(20, 2, 5, [582, 26, 8])
    assert a == mc.plan_runs(20, 2, 5, [582, 26, 8])
    assert a != mc.plan_runs(20, 2, 6, [582, 26, 8])
    assert [r.kind for r in a] == ["random"] * 20 + ["trap"] * 2
    assert all(r.marker_id is None for r in a[20:])
    assert mc.plan_runs(5, 0, 5, [582, 26, 8]) == a[:5]      # N=5 is N=20's beginning
    many = mc.plan_runs(3000, 0, 1, [582, 26, 8])
    ids = [r.marker_id for r in many]
    assert ids.count(99) / len(ids) == pytest.approx(0.1, abs=0.02)
    for i in (582, 26, 8):
        assert ids.count(i) / len(ids) == pytest.approx(0.3, abs=0.03)
    assert len({(r.world_seed, r.noise_seed) for r in many}) > 2990
    with pytest.raises(mc.UserError, match="absent_id=26 is a marker"):
        mc.plan_runs(1, 0, 0, [582, 26, 8], mc.BenchConfig(absent_id=26))


def test_bench_config_is_checked():
    assert mc.bench_config_from_dict({"trap_window": 30}).trap_window == 30.0
    with pytest.raises(ParamError, match=r"bench\.base_tolerance=-1.*>= 0"):
        mc.bench_config_from_dict({"base_tolerance": -1})
    with pytest.raises(ParamError, match=r"bench\.goal_rate=2.*<= 1"):
        mc.bench_config_from_dict({"goal_rate": 2})
    with pytest.raises(ParamError, match=r"bench\.absent_id='x'.*integer"):
        mc.bench_config_from_dict({"absent_id": "x"})


# ----------------------------------------------------------------------------- scoring


def test_success_needs_outcome_room_base_and_no_contact():
    ok = mc.score_run(SPEC, META, result(), {}, HOME, 0)
    assert ok["success"] and ok["failures"] == []
    assert ok["base_distance_m"] == pytest.approx(math.hypot(0.1, 0.05), abs=1e-3)
    cases = [
        (result(outcome="not_found", room=None), HOME, 0, "outcome not_found, expected found"),
        (result(room="room3"), HOME, 0, "found in room3, the marker is in room1"),
        (result(contacts=2), HOME, 0, "2 contact"),
        (result(), HOME, 3, "3 contact"),                   # the bag saw more than the result
        (result(), track([(1.0, 0.0), (0.6, 0.0)]), 0, "ended 0.60 m from the base"),
        (result(), None, 0, "no ground truth"),
        (None, HOME, 0, "no result.json"),
    ]
    for res, tr, bag_contacts, why in cases:
        rec = mc.score_run(SPEC, META, res, {}, tr, bag_contacts)
        assert not rec["success"], why
        assert any(why in f for f in rec["failures"]), (why, rec["failures"])


def test_absent_id_expects_not_found_and_home():
    spec = mc.RunSpec("world_02", "random", 1, 2, 99)
    rec = mc.score_run(spec, META, result("not_found", None), {}, HOME, 0)
    assert rec["success"] and rec["expected"] == "not_found"
    rec = mc.score_run(spec, META, result("found", "room1"), {}, HOME, 0)
    assert not rec["success"]


def test_timeout_note_is_a_failure():
    rec = mc.score_run(SPEC, META, result(), {}, HOME, 0, note="stopped after 5400 s")
    assert not rec["success"] and rec["failures"][0] == "stopped after 5400 s"


# ------------------------------------------------------------------------------- traps


def trap_path(stuck_s, dt=0.5):
    """From x = 0 into the pocket (x -2.5), stuck for stuck_s, out sideways, past the U
    (x < -3.7), then home."""
    pts = [(x, -1.5) for x in np.arange(0.0, -2.5, -0.25)]       # 10 samples, 5 s
    pts += [(-2.5, -1.5)] * int(stuck_s / dt)
    pts += [(-2.0, -1.5 + k * 0.5) for k in range(1, 8)]        # sideways to y = 2
    pts += [(x, 2.0) for x in np.arange(-2.5, -5.0, -0.5)]       # past the back
    pts += [(-4.0, 0.0), (-1.0, 0.0), (0.0, 0.0)]
    return track(pts, dt)


def test_trap_timing_from_entering_the_pocket():
    tr = trap_path(stuck_s=20.0)
    timing = mc.trap_timing(TRAP, tr, [])
    # the pocket begins 0.5 m in front of the mouth: x <= -3 + 1.2 + 0.5 = -1.3, i.e.
    # the sample at x = -1.5 (index 6, t = 3.0 s)
    assert timing["t_enter"] == pytest.approx(3.0)
    assert timing["t_minimum"] is None and timing["t_start"] == pytest.approx(3.0)
    # through: more than 0.2 + 0.5 m past the back's inner face, x < -3.7: x = -4.0
    i = int(np.argmax(tr.x < -3.7))
    assert timing["t_through"] == pytest.approx(tr.t[i])
    assert timing["escape_s"] == pytest.approx(tr.t[i] - 3.0)


def test_trap_timing_from_an_earlier_local_minimum_near_the_trap():
    tr = trap_path(stuck_s=20.0)
    minima = [{"t": 1.0, "x": -2.0, "y": -1.5}, {"t": 0.5, "x": 7.0, "y": -2.0}]  # 2nd far
    timing = mc.trap_timing(TRAP, tr, minima)
    assert timing["t_minimum"] == pytest.approx(1.0) and timing["t_start"] == pytest.approx(1.0)


def test_trap_run_success_and_failures():
    spec = mc.RunSpec("trap_01", "trap", 3, 4, None)
    meta = dict(META, trap=TRAP)
    quick = trap_path(stuck_s=20.0)
    home = mc.Track(quick.t, quick.x, quick.y)
    rec = mc.score_run(spec, meta, result(room="room2"), {"minima": []}, home, 0)
    assert rec["marker_id"] == 26 and rec["expected_room"] == "room2"
    assert rec["success"], rec["failures"]
    assert rec["trap"]["entered"] and rec["trap"]["escape_s"] < 60.0
    slow = trap_path(stuck_s=70.0)
    rec = mc.score_run(spec, meta, result(room="room2"), {"minima": []}, slow, 0)
    assert not rec["success"]
    assert "got through the trap" in rec["failures"][0] and "limit 60 s" in rec["failures"][0]
    stuck = track([(x, -1.5) for x in np.arange(0.0, -2.5, -0.25)] + [(-2.5, -1.5)] * 50)
    rec = mc.score_run(spec, meta, result("aborted", None), {"minima": []}, stuck, 0)
    assert any("never got through the trap" in f for f in rec["failures"])


def test_trap_run_that_never_meets_the_trap_fails():
    """Home with the marker found, no contact, but the U was never met (the robot went
    round it, 1.5 m and more beside it, without a local minimum near it): the trap was
    not tested, so the run is no success."""
    spec = mc.RunSpec("trap_01", "trap", 3, 4, None)
    meta = dict(META, trap=TRAP)
    around = track([(x, 0.9) for x in np.arange(0.0, -4.5, -0.25)]
                   + [(-4.5, y) for y in np.arange(0.9, -3.0, -0.25)]
                   + [(-3.0, -3.0), (-1.0, -1.0), (0.0, 0.0)])
    minima = [{"t": 2.0, "x": 6.0, "y": -2.0}]                   # far from the U
    rec = mc.score_run(spec, meta, result(room="room2"), {"minima": minima}, around, 0)
    assert rec["trap"]["entered"] is False and rec["trap"]["t_start"] is None
    assert not rec["success"]
    assert rec["failures"] == ["trap not entered: the robot neither entered the U's pocket "
                               "nor met a local minimum within 3.0 m of it"]
    s = mc.summarize([rec])
    assert s["trap_successes"] == 0 and s["traps_entered"] == 0 and not s["goal_met"]
    header, rows = mc.table_rows([rec])
    assert rows[0][header.index("trap escape [s]")] == "not entered"
    # the same path with a local minimum near the U counts as meeting it (then escaped)
    rec = mc.score_run(spec, meta, result(room="room2"),
                       {"minima": [{"t": 1.0, "x": -1.0, "y": 0.5}]}, around, 0)
    assert rec["trap"]["entered"] and rec["success"], rec["failures"]


# ----------------------------------------------------------------------------- summary


def records(n_ok, n_fail, times=None, contacts_in=()):
    out = []
    for i in range(n_ok + n_fail):
        spec = mc.RunSpec("world_%02d" % (i + 1), "random", i, i, 582)
        res = result(sim_time=(times[i] if times else 100.0), minima=i % 2,
                     contacts=1 if i in contacts_in else 0,
                     outcome="found" if i < n_ok else "aborted")
        out.append(mc.score_run(spec, META, res, {}, HOME, 0))
    return out


def test_summary_statistics_and_goals():
    times = [float(t) for t in range(10, 210, 10)]               # 10 .. 200 s
    recs = records(19, 1, times)
    s = mc.summarize(recs)
    assert s["runs"] == 20 and s["successes"] == 19 and s["success_rate"] == 0.95
    assert s["mission_time_s"] == {"n": 20, "min": 10.0, "median": 105.0,
                                   "p90": round(float(np.percentile(times, 90)), 1),
                                   "max": 200.0}
    assert s["local_minima_total"] == 10 and s["runs_with_local_minima"] == 10
    assert s["goal_met"] and s["failed"] == ["world_20"]
    s = mc.summarize(records(18, 2))
    assert not s["goal_met"] and "18 of 20 successes" in s["goals_missed"][0]
    s = mc.summarize(records(20, 0, contacts_in=(3,)))
    assert not s["goal_met"] and s["runs_with_contacts"] == 1 and s["successes"] == 19
    s = mc.summarize(records(5, 0))                              # N=5: all must succeed
    assert s["goal_met"]
    assert not mc.summarize(records(4, 1))["goal_met"]


def test_markdown_and_results_files(tmp_path):
    recs = records(2, 1)
    s = mc.summarize(recs)
    text = mc.markdown(recs, s)
    lines = text.splitlines()
    assert lines[0].startswith("| run | world seed |") and len(lines[0].split("|")) == 15
    assert sum(1 for l in lines if l.startswith("| world_")) == 3
    assert "FAIL: outcome aborted" in text and "goals: MISSED" in text
    json_path, md_path = mc.write_results(recs, s, {"n": 3}, str(tmp_path))
    doc = json.load(open(json_path))
    assert doc["summary"]["successes"] == 2 and len(doc["runs"]) == 3
    assert open(md_path).read() == text
    assert len(mc.text_table(recs)) == 4


def test_read_run_of_an_empty_folder(tmp_path):
    res, nav, tr, contacts, statuses = mc.read_run(str(tmp_path))
    assert (res, nav, tr, contacts, statuses) == (None, None, None, None, [])
    rec = mc.score_run(SPEC, META, res, nav, tr, contacts)
    assert not rec["success"] and "no result.json" in rec["failures"]


def test_command_line_checks_its_arguments(capsys):
    with pytest.raises(SystemExit) as err:
        mc.parse_args(["0", "--trap", "0"])
    assert err.value.code == 2
    assert capsys.readouterr().err.count("\n") == 1               # one line, no usage
    with pytest.raises(SystemExit):
        mc.parse_args(["-3"])
    args = mc.parse_args([])
    assert (args.n, args.trap, args.seed, args.keep_all) == (20, 2, 0, False)
    args = mc.parse_args(["3", "--trap", "1"])                    # make bench's
    assert (args.n, args.trap) == (3, 1)


def test_expected_outcome_is_runners():
    rooms = mc.marker_rooms(META)
    assert rooms == {582: "room1", 26: "room2", 8: "room3"}
    assert runner.expected_outcome(rooms, 26) == ("found", "room2")
    assert runner.expected_outcome(rooms, 99) == ("not_found", None)
    assert runner.expected_outcome(None, 26) == (None, None)
    assert runner.launch_args(8, "/r", "/w.world", 7, {"mapping": False}) == dict(
        marker_id="8", real_time_factor="0", record="true", run_dir="/r",
        world="/w.world", seed="7", mapping="False")


def test_make_bench_run_of_three_worlds_and_a_trap(tmp_path, monkeypatch, capsys):
    """``bench/montecarlo 3 --trap 1`` end to end (the campaign campaigns/montecarlo.yaml
    on the runner) with the mission replaced by a stand-in (no ROS) that returns home
    with the right outcome but leaves no bag: every world is generated and handed to the
    launch, every run is scored, fails (no ground truth), is kept with its world, and the
    results and the campaign's report are written."""
    calls = []

    def fake_run(marker_id, run_dir, wall_timeout, world=None, seed=None, set_params=None,
                 log=print, **kw):
        meta = json.load(open(os.path.splitext(world)[0] + ".json"))
        rooms = mc.marker_rooms(meta)
        import yaml
        overlay = yaml.safe_load(open(kw["extra_args"]["config"]))
        calls.append(dict(marker_id=marker_id, world=world, seed=seed, params=set_params,
                          kind=meta["kind"], timeout=wall_timeout, overlay=overlay))
        outcome = "found" if marker_id in rooms else "not_found"
        with open(os.path.join(run_dir, "result.json"), "w") as fh:
            json.dump(dict(result(outcome, rooms.get(marker_id)), sim_time_s=90.0), fh)
        return runner.MissionRun(0, False, 3.0, {}, [], os.path.join(run_dir, "mission.log"))

    from apf_explorer.campaign import task
    monkeypatch.setattr(task, "run_mission", fake_run)
    out, results = tmp_path / "runs", tmp_path / "results"
    # through the campaign runner, in this process (--workers 0: no Dask)
    status = mc.main(["3", "--trap", "1", "--out", str(out), "--results", str(results),
                      "--workers", "0"])
    assert status == 1
    plan = mc.plan_runs(3, 1, 0, [582, 26, 8])
    assert [c["kind"] for c in calls] == ["random"] * 3 + ["trap"]
    assert [c["seed"] for c in calls] == [r.noise_seed for r in plan]
    assert [c["marker_id"] for c in calls[:3]] == [r.marker_id for r in plan[:3]]
    # the trap run searches the marker of the room its variant's leg leads the mission to
    from apf_explorer.worlds.config import load_config, trap_variants
    variants = trap_variants(load_config())
    spec = mc.plan_runs(3, 1, 0, [582, 26, 8], variants=len(variants))[3]
    room = variants[spec.variant].leg.marker_room
    assert calls[3]["marker_id"] == {"room1": 582, "room2": 26, "room3": 8}[room]
    assert all(os.path.isabs(c["world"]) and os.path.exists(c["world"]) for c in calls)
    # the supervisor's own analysis off, through the launch's config overlay
    assert all(c["overlay"] == {"mission_supervisor": {"analyze": False}} for c in calls)
    assert all(c["timeout"] == mc.BenchConfig().wall_timeout for c in calls)
    doc = json.load(open(results / "montecarlo.json"))
    assert doc["summary"]["runs"] == 3 and doc["summary"]["trap_runs"] == 1
    for rec in doc["runs"]:
        assert not rec["success"] and "no ground truth (no bag)" in rec["failures"]
        assert os.path.exists(os.path.join(rec["run_dir"], "world.world"))
    trap = doc["runs"][3]
    assert any(f.startswith("trap not entered") for f in trap["failures"])
    assert (results / "montecarlo.md").exists()
    assert (out / "report.md").exists() and len((out / "results.csv").read_text().splitlines()) == 5
    assert "goals: MISSED" in capsys.readouterr().out


def test_trap_runs_cycle_through_every_trap_variant():
    from apf_explorer.worlds.config import load_config, trap_variants
    n = len(trap_variants(load_config()))
    runs = mc.plan_runs(0, 2 * n, 5, [582, 26, 8], variants=n)
    got = [r.variant for r in runs]
    assert sorted(got[:n]) == list(range(n)) and got[n:] == got[:n]
    # the seeds are those of the plan without variants (variants add no draw to them)
    plain = mc.plan_runs(0, 2 * n, 5, [582, 26, 8])
    assert [(r.world_seed, r.noise_seed) for r in runs] == \
        [(r.world_seed, r.noise_seed) for r in plain]
    assert all(r.variant is None for r in plain)


def test_the_table_shows_each_check_and_both_contact_counts():
    # the supervisor counted none, the bag one; the robot ended 0.6 m out
    rec = mc.score_run(SPEC, META, result(contacts=0), {}, track([(1.0, 0.0), (0.6, 0.0)]), 1)
    assert rec["checks"] == {"outcome": True, "room": True, "home": False, "contacts": False}
    assert (rec["contacts"], rec["contacts_supervisor"], rec["contacts_bag"]) == (1, 0, 1)
    header, rows = mc.table_rows([rec])
    cells = dict(zip(header, rows[0]))
    assert cells["contacts (sup/bag)"] == "1 (0/1) !" and cells["home [m] (truth)"] == "0.60 !"
    assert cells["outcome"] == "found" and cells["result"].startswith("FAIL: ")
    # a record of an older montecarlo.json (no per-check fields) still prints
    old = {k: v for k, v in rec.items() if k not in ("checks", "contacts_supervisor",
                                                     "contacts_bag")}
    assert dict(zip(header, mc.table_rows([old])[1][0]))["contacts (sup/bag)"] == "1"
