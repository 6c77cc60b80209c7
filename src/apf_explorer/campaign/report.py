"""A campaign folder's report: ``DIR/report.md``, ``report.json`` and the figures.

- the success rate with its 95 % Wilson score interval (:func:`wilson`), over all runs,
  per world kind and per parameter set; runs in error count as failures and are listed;
- the mission time [s simulated] and path length [m] distributions (min / median / p90
  / max) per world kind and per parameter set, and their histograms
  (``distributions.png``);
- a figure per swept parameter (``sweep_<node>_<param>.png``): the success rate with
  its interval per value, each run's mission time per value;
- every run's row as bench/montecarlo prints it, and its summary
  (:func:`apf_explorer.bench.montecarlo.summarize`), with its goals judged when the
  campaign sets ``goals: true``.

Reads only DIR (results/<run>.json, plan.json); rospy-free.
"""
import json
import math
import os
import time

from apf_explorer.campaign.store import DONE, Store
from apf_explorer.jsonio import write_json

Z95 = 1.959964         # the standard normal's 97.5 % quantile


def wilson(successes, n, z=Z95):
    """The Wilson score interval (lo, hi) of a success rate; None for n = 0."""
    if n <= 0:
        return None
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def rate_row(label, records):
    n = len(records)
    ok = sum(1 for r in records if r.get("success"))
    return {"group": label, "runs": n, "successes": ok,
            "errors": sum(1 for r in records if r.get("status") != DONE),
            "rate": ok / n if n else None, "ci95": wilson(ok, n)}


def distribution_row(label, records):
    from apf_explorer.bench.montecarlo import distribution
    done = [r for r in records if r.get("status") == DONE]
    return {"group": label, "mission_time_s": distribution(r.get("sim_time_s") for r in done),
            "path_length_m": distribution(r.get("path_length_m") for r in done)}


def groups(records, plan):
    """[(title, [(label, records)])]: all runs, per world kind, per parameter set."""
    kinds = sorted({r.get("kind") for r in records}, key=str)
    sets = [(p["id"], p["label"]) for p in plan.get("param_sets", [])]
    out = [("all runs", [("all", records)]),
           ("per world kind", [(k, [r for r in records if r.get("kind") == k]) for k in kinds])]
    if len(sets) > 1:
        out.append(("per parameter set", [("%s: %s" % s, [r for r in records
                                                         if r.get("param_set") == s[0]])
                                          for s in sets]))
    return out


def _value_key(text):
    try:
        return (0, float(json.loads(text)), text)
    except (TypeError, ValueError):
        return (1, 0.0, text)


def sweeps(records, plan):
    """{'node/param': [(value text, records)]} of the swept parameters."""
    values = {p["id"]: p.get("values", {}) for p in plan.get("param_sets", [])}
    out = {}
    for name in plan.get("swept", []):
        by = {}
        for r in records:
            v = values.get(r.get("param_set"), {}).get(name)
            by.setdefault(json.dumps(v), []).append(r)
        out[name] = sorted(by.items(), key=lambda kv: _value_key(kv[0]))
    return out


def _pct(v):
    return "-" if v is None else "%.0f %%" % (100 * v)


def _ci(c):
    return "-" if c is None else "%.0f-%.0f %%" % (100 * c[0], 100 * c[1])


def _dist(d):
    return "-" if not d else "%.1f / %.1f / %.1f / %.1f (%d)" % (
        d["min"], d["median"], d["p90"], d["max"], d["n"])


def build(out_dir):
    """(report dict, records) of a campaign folder."""
    from apf_explorer.bench import montecarlo as mc
    store = Store(out_dir)
    plan = store.plan()
    planned = [r["name"] for r in plan["runs"]]
    by_name = {r["run"]: r for r in store.records() if r.get("run") in planned}
    records = [by_name[n] for n in planned if n in by_name]
    cfg = mc.load_bench_config(plan["scoring"]) if os.path.isfile(plan["scoring"]) \
        else mc.BenchConfig()
    summary = mc.summarize(records, cfg)
    report = {
        "campaign": plan["campaign"], "dir": store.dir, "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "planned": len(planned), "recorded": len(records),
        "done": sum(1 for r in records if r.get("status") == DONE),
        "errors": [{"run": r["run"], "error": r.get("error")} for r in records
                   if r.get("status") != DONE],
        "not_run": [n for n in planned if n not in by_name],
        "success": [{"title": t, "rows": [rate_row(lbl, rs) for lbl, rs in g]}
                    for t, g in groups(records, plan)],
        "distributions": [{"title": t, "rows": [distribution_row(lbl, rs) for lbl, rs in g]}
                          for t, g in groups(records, plan)],
        "sweeps": {name: [dict(rate_row(v, rs), value=v) for v, rs in vals]
                   for name, vals in sweeps(records, plan).items()},
        "goals": plan.get("goals", False), "summary": summary,
    }
    return report, records


def draw(report, records, out_dir):
    """The figures; returns [(title, file name)]."""
    from apf_explorer.analysis import figures
    from apf_explorer.campaign.store import Store
    done = [r for r in records if r.get("status") == DONE]
    kinds = sorted({r.get("kind") for r in done}, key=str)
    series = [(k, [r["sim_time_s"] for r in done if r.get("kind") == k
                   and r.get("sim_time_s") is not None],
               [r["path_length_m"] for r in done if r.get("kind") == k
                and r.get("path_length_m") is not None]) for k in kinds]
    out = []
    if done:
        figures.distributions_figure(os.path.join(out_dir, "distributions.png"), series)
        out.append(("Mission time and path length", "distributions.png"))
    plan = Store(out_dir).plan()
    for name, vals in sweeps(records, plan).items():
        fname = "sweep_%s.png" % name.replace("/", "_")
        figures.sweep_figure(
            os.path.join(out_dir, fname), name, [v for v, _ in vals],
            [rate_row(v, rs)["rate"] for v, rs in vals],
            [rate_row(v, rs)["ci95"] for v, rs in vals],
            [[(r["sim_time_s"], bool(r.get("success"))) for r in rs
              if r.get("sim_time_s") is not None] for _, rs in vals])
        out.append(("Swept parameter %s" % name, fname))
    return out


def markdown(report, records, images):
    from apf_explorer.bench import montecarlo as mc
    lines = ["# Campaign %s" % report["campaign"], "",
             "%s; %d runs planned, %d done, %d in error, %d not run yet (`%s`)." % (
                 report["date"], report["planned"], report["done"], len(report["errors"]),
                 len(report["not_run"]), report["dir"]), "",
             "## Success rate (95 % Wilson score interval)", "",
             "| group | runs | successes | rate | 95 % interval | in error |",
             "|---|---:|---:|---:|---:|---:|"]
    for block in report["success"]:
        for row in block["rows"]:
            lines.append("| %s | %d | %d | %s | %s | %d |" % (
                row["group"], row["runs"], row["successes"], _pct(row["rate"]),
                _ci(row["ci95"]), row["errors"]))
    lines += ["", "## Mission time and path length", "",
              "min / median / p90 / max (runs) of the runs done:", "",
              "| group | mission time [s simulated] | path length [m] |", "|---|---|---|"]
    for block in report["distributions"]:
        for row in block["rows"]:
            lines.append("| %s | %s | %s |" % (row["group"], _dist(row["mission_time_s"]),
                                               _dist(row["path_length_m"])))
    for name, rows in report["sweeps"].items():
        lines += ["", "## %s" % name, "", "| value | runs | successes | rate | 95 % interval |",
                  "|---|---:|---:|---:|---:|"]
        lines += ["| %s | %d | %d | %s | %s |" % (r["value"], r["runs"], r["successes"],
                                                 _pct(r["rate"]), _ci(r["ci95"])) for r in rows]
    lines += [""]
    for title, fname in images:
        lines += ["![%s](%s)" % (title, fname), ""]
    lines += ["## Runs", "", mc.markdown(records, report["summary"]).rstrip()]
    if not report["goals"]:
        lines.append("- (the goals line is bench/montecarlo's; this campaign does not judge it)")
    if report["errors"]:
        lines += ["", "## Runs in error (run the campaign again to retry them)", ""]
        lines += ["- %s: %s" % (e["run"], e["error"]) for e in report["errors"]]
    if report["not_run"]:
        lines += ["", "Not run yet: %s" % ", ".join(report["not_run"])]
    return "\n".join(lines) + "\n"


def write(out_dir, log=print):
    """report.md, report.json and the figures into ``out_dir``; returns the report."""
    report, records = build(out_dir)
    images = draw(report, records, out_dir)
    with open(os.path.join(out_dir, "report.md"), "w") as fh:
        fh.write(markdown(report, records, images))
    write_json(os.path.join(out_dir, "report.json"), report)
    for block in report["success"][:1]:
        for row in block["rows"]:
            log("success: %d of %d (%s, 95 %% interval %s), %d in error, %d not run" % (
                row["successes"], row["runs"], _pct(row["rate"]), _ci(row["ci95"]),
                row["errors"], len(report["not_run"])))
    log("wrote %s" % os.path.join(out_dir, "report.md"))
    return report


def main(out_dir):
    """``report DIR``: 0, or 1 when the campaign judges its goals and misses them."""
    from apf_explorer.bench.montecarlo import summary_lines
    report = write(out_dir)
    if report["goals"]:
        print(summary_lines(report["summary"])[-1])
        return 0 if report["summary"]["goal_met"] else 1
    return 0
