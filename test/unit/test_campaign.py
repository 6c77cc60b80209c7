"""Campaigns (issue 18) without ROS or Dask: the campaign file's expansion and checks,
the store's records, table, attempts and resume rules, the mission's overlay, the
report's interval and groups; the runner in this process (``workers=0``) with the
mission replaced by a stand-in."""
import json
import math
import os

import pytest
import yaml

from apf_explorer.bench import montecarlo as mc
from apf_explorer.bench import runner as mission_runner
from apf_explorer.campaign import report, runner, spec, task
from apf_explorer.campaign.store import MAX_LOST, Store

PKG = spec.PKG_DIR
ROOMS = os.path.join(PKG, "worlds", "rooms.world")


def campaign(doc, path="/tmp/campaign.yaml"):
    return spec.campaign_from_dict(doc, path)


def test_a_grid_of_two_parameters_gives_every_combination_per_world():
    c = campaign({"markers": [582], "worlds": [{"file": ROOMS}, {"generated": {"seeds": [3]}}],
                  "parameters": {"grid": {"mobile_navigation_node": {
                      "k_a": [1.2, 1.6, 2.0], "eta_0": [1.5, 2.0]}}}})
    assert len(c.param_sets) == 6 and len(c.runs) == 12
    assert c.swept == ("mobile_navigation_node/k_a", "mobile_navigation_node/eta_0")
    assert [p.label for p in c.param_sets[:2]] == ["k_a=1.2 eta_0=1.5", "k_a=1.2 eta_0=2.0"]
    assert c.param_sets[5].overlay == {"mobile_navigation_node": {"k_a": 2.0, "eta_0": 2.0}}
    assert [r.name for r in c.runs[:2]] == ["rooms_p0", "rooms_p1"]
    assert {r.kind for r in c.runs} == {"file", "random"}
    assert all(r.world_file == ROOMS for r in c.runs if r.kind == "file")


def test_axes_with_one_value_add_nothing_to_the_names_and_others_do():
    c = campaign({"markers": [582, 26], "seeds": {"start": 5, "stop": 7},
                  "spawns": [[0, 0, 0]], "worlds": [{"generated": {"seeds": [1]}}]})
    assert [r.name for r in c.runs] == ["gen_s1_m582_n5", "gen_s1_m582_n6", "gen_s1_m26_n5",
                                        "gen_s1_m26_n6"]
    assert c.param_sets[0].label == "defaults" and c.swept == ()


def test_the_montecarlo_entry_is_bench_montecarlos_plan():
    c = spec.load_campaign(os.path.join(PKG, "campaigns", "montecarlo.yaml"))
    assert (c.keep, c.goals, len(c.runs)) == ("failed", True, 22)
    from apf_explorer.worlds.config import load_config, trap_variants
    plan = mc.plan_runs(20, 2, 0, [582, 26, 8], mc.BenchConfig(),
                        len(trap_variants(load_config())))
    assert [(r.name, r.kind, r.world_seed, r.noise_seed, r.marker_id, r.variant)
            for r in c.runs] == [(p.name, p.kind, p.world_seed, p.noise_seed, p.marker_id,
                                  p.variant) for p in plan]


def test_trap_entries_search_their_own_marker_for_each_variant():
    c = campaign({"worlds": [{"trap": {"seeds": [1, 2], "variants": [0, 3]}}]})
    assert [r.name for r in c.runs] == ["trap_s1_v0", "trap_s1_v3", "trap_s2_v0",
                                        "trap_s2_v3"]
    assert all(r.marker_id is None and r.kind == "trap" for r in c.runs)


@pytest.mark.parametrize("doc, words", [
    ({"worlds": [{"generated": {"seeds": [1]}}]}, "no marker ids"),
    ({"markers": [582], "worlds": [{"file": "nowhere.world"}]}, "no such file"),
    ({"markers": [582], "worlds": [{"generated": {"seeds": [1]}}], "colour": 1},
     "unknown key 'colour'"),
    ({"markers": ["abc"], "worlds": [{"generated": {"seeds": [1]}}]}, "markers[0]"),
    ({"markers": [582], "worlds": [{"generated": {"seeds": [1]}}],
      "parameters": {"grid": {"mobile_navigation_node": {"k_aa": [1.0]}}}},
     "did you mean 'k_a'"),
    ({"markers": [582], "worlds": [{"generated": {"seeds": [1]}}],
      "parameters": {"grid": {"navigator": {"k_a": [1.0]}}}}, "starts no node 'navigator'"),
    ({"markers": [582], "worlds": [{"generated": {"seeds": [1]}}],
      "parameters": {"grid": {"mobile_navigation_node": {"k_a": 1.0}}}},
     "expected a non-empty list"),
    ({"markers": [582], "worlds": [{"file": ROOMS}, {"file": ROOMS}]}, "run rooms twice"),
    ({"markers": [582], "worlds": [{"trap": {"seeds": [1], "variants": [99]}}]},
     "variants: 99"),
    ({"markers": [582], "worlds": [{"generated": {"seeds": {"start": 3, "stop": 3}}}]},
     "no seeds"),
    ({"markers": [582], "worlds": [{"generated": {"seeds": [1]}}], "keep": "some"},
     "keep='some'"),
])
def test_a_bad_campaign_is_one_line_naming_the_entry(doc, words):
    with pytest.raises(spec.CampaignError) as err:
        campaign(doc)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_the_overlay_carries_the_set_and_turns_the_supervisors_analysis_off(tmp_path):
    c = campaign({"markers": [582], "worlds": [{"file": ROOMS}],
                  "spawns": [[1.0, -0.5, 0.25]],
                  "parameters": {"sets": [{"mobile_navigation_node": {"k_a": 1.2}}]}})
    args = task.mission_args(c.runs[0], str(tmp_path), {"odometry": "passive"})
    assert yaml.safe_load(open(args["config"])) == {
        "mobile_navigation_node": {"k_a": 1.2}, "mission_supervisor": {"analyze": False}}
    assert (args["x"], args["y"], args["yaw"], args["odometry"]) == ("1.0", "-0.5", "0.25",
                                                                    "passive")


def _record(run, success=True, status="done", session="s1", attempt=1, sim=50.0, path=20.0):
    return dict(task.base_record(run, {"session": session}, attempt), name=run.name,
                kind=run.kind, world_seed=run.world_seed, noise_seed=run.noise_seed,
                marker_id=582, expected="found", expected_room="room1", outcome="found",
                found_in_room="room1", sim_time_s=sim, path_length_m=path, local_minima=0,
                contacts=0, base_distance_m=0.1, variant=None, trap=None,
                checks={}, failures=[] if success else ["ended 0.9 m from the base"],
                success=success, status=status)


def test_a_lost_attempt_is_retried_once_then_the_run_fails_with_the_reason(tmp_path):
    store = Store(str(tmp_path))
    c = campaign({"markers": [582], "worlds": [{"file": ROOMS}]})
    run = c.runs[0]
    job = runner.job_of(c, run, store, "s1")
    # two attempts of the session started and never ended: their workers died
    for _ in range(MAX_LOST):
        store.start_attempt(run.name, "s1")
    rec = task.run_task(job)
    assert rec["status"] == "error" and rec["attempt"] == 3 and not rec["success"]
    assert "worker lost during attempt 1" in rec["error"] and "attempt 2" in rec["error"]
    assert store.record(run.name) == rec
    # another session (a resume) runs it again: its lost attempts are not this one's
    assert store.lost_attempts(run.name, "s2") == []


def test_the_runner_skips_done_runs_reruns_errors_and_keeps_an_append_only_table(
        tmp_path, monkeypatch):
    c = campaign({"markers": [582], "worlds": [{"file": ROOMS}],
                  "parameters": {"sets": [{}, {"mobile_navigation_node": {"k_a": 1.2}},
                                          {"mobile_navigation_node": {"k_a": 2.0}}]}})
    out = str(tmp_path / "out")
    store = Store(out)
    store.write_plan(c)
    store.write_record(_record(c.runs[0]))                      # done: skipped
    store.write_record(_record(c.runs[1], status="error"))      # error: run again
    ran = []

    def fake_execute(job, log=print):
        run = spec.Run.from_dict(job["run"])
        ran.append(run.name)
        return {k: v for k, v in _record(run, success=run.name != "rooms_p2").items()
                if k not in ("session", "attempt")}
    monkeypatch.setattr(task, "execute", fake_execute)
    counts = runner.run_campaign(c, out, workers=0, log=lambda line: None)
    assert ran == ["rooms_p1", "rooms_p2"]
    assert counts == {"done": 2, "errors": 0, "skipped": 1, "interrupted": False}
    # the first record had no row: added on the way (written while no runner was there)
    assert [(r["run"], r["status"]) for r in store.table()] == [
        ("rooms_p0", "done"), ("rooms_p1", "error"), ("rooms_p1", "done"), ("rooms_p2", "done")]
    assert store.record("rooms_p2")["success"] is False and store.finished("rooms_p2")
    # everything done: nothing to run
    ran.clear()
    assert runner.run_campaign(c, out, workers=0, log=lambda line: None)["skipped"] == 3
    assert ran == []
    # the report: per parameter set and per swept value, with the interval
    rep = report.write(out, log=lambda line: None)
    assert rep["done"] == 3 and rep["planned"] == 3
    rows = {r["group"]: r for r in rep["success"][0]["rows"]}
    assert rows["all"]["successes"] == 2 and rows["all"]["runs"] == 3
    assert [(r["value"], r["successes"]) for r in rep["sweeps"]["mobile_navigation_node/k_a"]] \
        == [("1.2", 1), ("2.0", 0), ("null", 1)]
    assert os.path.exists(os.path.join(out, "sweep_mobile_navigation_node_k_a.png"))
    assert "| p2: k_a=2.0 | 1 | 0 | 0 % |" in open(os.path.join(out, "report.md")).read()


def test_a_folder_of_another_campaign_is_refused(tmp_path):
    a = campaign({"markers": [582], "worlds": [{"file": ROOMS}]})
    b = campaign({"markers": [26], "worlds": [{"file": ROOMS}]})
    Store(str(tmp_path)).write_plan(a)
    with pytest.raises(Exception) as err:
        Store(str(tmp_path)).write_plan(b)
    assert "holds another campaign" in str(err.value)


@pytest.mark.parametrize("k, n, lo, hi", [
    (0, 10, 0.0, 0.2775), (10, 10, 0.7225, 1.0), (19, 20, 0.7639, 0.9911), (5, 10, 0.2366, 0.7634)])
def test_wilson_interval_matches_the_closed_form(k, n, lo, hi):
    got = report.wilson(k, n)
    assert got[0] == pytest.approx(lo, abs=1e-4) and got[1] == pytest.approx(hi, abs=1e-4)
    assert report.wilson(0, 0) is None


def test_default_workers_is_one_mission_per_two_cores():
    assert [runner.default_workers(c) for c in (1, 2, 3, 4, 16)] == [1, 1, 1, 2, 8]


def test_a_given_world_without_the_rooms_cannot_be_scored(tmp_path):
    from apf_explorer.errors import UserError
    from apf_explorer.worlds.config import load_config
    empty = os.path.join(PKG, "worlds", "empty.world")
    run = spec.Run("empty", "file", None, 0, 582, world_file=empty)
    with pytest.raises(UserError) as err:
        task.prepare_world(run, str(tmp_path), load_config())
    assert "cannot score" in str(err.value)
    path, meta = task.prepare_world(spec.Run("rooms", "file", None, 0, 582, world_file=ROOMS),
                                    str(tmp_path), load_config())
    assert path == ROOMS and {m["id"]: m["room"] for m in meta["markers"]} == {
        582: "room1", 26: "room2", 8: "room3"} and len(meta["base"]) == 2
