"""A campaign file read, checked and expanded into its runs (rospy-free, Dask-free).

::

    name: sweep                      # a label for the report
    scoring: ../config/montecarlo.yaml   # generator + bench sections: how worlds are
                                     #   made and runs scored (default: the package's)
    keep: all                        # run folders kept: all | failed (default all)
    goals: false                     # the report judges bench's goals (exit 1 if missed)
    markers: [582]                   # ids searched in generated and given worlds
    seeds: [0]                       # noise seeds (mission.launch seed:=), default [0]
    spawns: [[0.0, 0.0, 0.0]]        # x [m], y [m], yaw [rad] (mission.launch x y yaw);
                                     #   [0, 0, 0] (the default) = the world's own spawn
    launch_args: {}                  # more mission.launch arguments for every run
    worlds:
      - generated: {seeds: {start: 0, stop: 5}}   # or a list [3, 17]
      - trap: {seeds: [1, 2], variants: [0, 4]}   # variants: trap_variants indices
      - file: ../worlds/rooms.world  # relative to this file; markers: [..] may be given;
                                     #   its mission file (rooms.mission.yaml) beside it
      - montecarlo: {random: 20, traps: 2, seed: 0}   # bench/montecarlo's plan: world,
                                     #   noise seed and id drawn per run
    parameters:                      # applied with mission.launch config:= (launchconfig)
      grid:                          # every combination ...
        mobile_navigation_node: {k_a: [1.2, 1.6, 2.0], eta_0: [1.5, 2.0]}
      # sets: [{}, {mobile_navigation_node: {k_a: 1.2}}]   # ... or a list of overlays

The runs are worlds x markers x seeds x spawns x parameter sets; a trap world searches
its trap room's marker, a ``montecarlo`` entry brings its own ids and seeds (``markers``
and ``seeds`` do not multiply it). An entry may give its own ``markers``, ``seeds`` or
``spawns``. Run names are the world's (``world_01``, ``gen_s3``, ``trap_s1_v4``,
``rooms``) with a suffix per axis that has more than one value (``_m26``, ``_n7``,
``_sp1``, ``_p2``). Every overlay is checked against the nodes and parameters
mission.launch declares (:func:`apf_explorer.launchconfig.check_overlay`) before
anything runs; a bad entry is one line naming it.
"""
import hashlib
import itertools
import json
import os
from dataclasses import asdict, dataclass, field
from typing import Dict, List, Optional, Tuple

import yaml

from apf_explorer.errors import UserError
from apf_explorer.package import package_path

PKG_DIR = package_path()
LAUNCH = "mission.launch"
DEFAULT_SCORING = os.path.join(PKG_DIR, "config", "montecarlo.yaml")
KEEP = ("all", "failed")
WORLD_KINDS = ("generated", "trap", "file", "montecarlo")
TOP_KEYS = ("name", "scoring", "keep", "goals", "markers", "seeds", "spawns", "launch_args",
            "worlds", "parameters")


class CampaignError(UserError):
    """A campaign file that cannot be run: one line naming the entry."""


@dataclass(frozen=True)
class Run:
    """One mission of a campaign. ``kind``: 'random' (a generated world), 'trap' or
    'file'; ``marker_id`` None: the trap room's marker; ``params``: the config overlay
    ({node: {param: value}}) of parameter set ``param_set`` (its label ``param_label``)."""
    name: str
    kind: str
    world_seed: Optional[int]
    noise_seed: int
    marker_id: Optional[int]
    variant: Optional[int] = None
    world_file: Optional[str] = None
    spawn: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    param_set: str = "p0"
    param_label: str = "defaults"
    params: dict = field(default_factory=dict)

    def as_dict(self):
        return asdict(self)

    @classmethod
    def from_dict(cls, d):
        d = dict(d)
        d["spawn"] = tuple(d.get("spawn") or (0.0, 0.0, 0.0))
        return cls(**d)

    def digest(self):
        """A short hash of everything that makes the run (resume compares it)."""
        text = json.dumps(self.as_dict(), sort_keys=True, default=list)
        return hashlib.sha1(text.encode()).hexdigest()[:12]


@dataclass(frozen=True)
class ParamSet:
    """A parameter set: id ('p0', ...), label ('k_a=1.2 eta_0=1.5'), the overlay, and the
    values of the swept parameters ({'node/param': value})."""
    id: str
    label: str
    overlay: dict
    values: dict


@dataclass(frozen=True)
class Campaign:
    name: str
    path: str
    scoring: str
    keep: str
    goals: bool
    launch_args: dict
    runs: Tuple[Run, ...]
    param_sets: Tuple[ParamSet, ...]
    swept: Tuple[str, ...]          # 'node/param' names that differ between the sets

    def describe(self):
        kinds = {}
        for r in self.runs:
            kinds[r.kind] = kinds.get(r.kind, 0) + 1
        return "%s: %d runs (%s), %d parameter set(s)" % (
            self.name, len(self.runs), ", ".join("%d %s" % (n, k) for k, n in kinds.items()),
            len(self.param_sets))


# ------------------------------------------------------------------------ small checks


def _int(where, v, minimum=None):
    if isinstance(v, bool) or not isinstance(v, int) or (minimum is not None and v < minimum):
        raise CampaignError("%s=%r: expected an integer%s" % (
            where, v, "" if minimum is None else " >= %d" % minimum))
    return v


def _number(where, v):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise CampaignError("%s=%r: expected a number" % (where, v))
    return float(v)


def _list(where, v):
    if not isinstance(v, list) or not v:
        raise CampaignError("%s=%r: expected a non-empty list" % (where, v))
    return v


def _mapping(where, v, keys=None):
    if not isinstance(v, dict):
        raise CampaignError("%s: expected a mapping, got %r" % (where, v))
    for k in v:
        if keys is not None and k not in keys:
            raise CampaignError("%s: unknown key %r; accepted: %s" % (where, k, ", ".join(keys)))
    return v


def seeds_of(where, v):
    """A seed list: [a, b, ...] or {start: a, stop: b} (b excluded)."""
    if isinstance(v, dict):
        _mapping(where, v, ("start", "stop"))
        start, stop = _int(where + ".start", v.get("start", 0), 0), _int(where + ".stop", v.get("stop"), 0)
        if stop <= start:
            raise CampaignError("%s: stop %d <= start %d: no seeds" % (where, stop, start))
        return list(range(start, stop))
    return [_int("%s[%d]" % (where, i), s, 0) for i, s in enumerate(_list(where, v))]


def markers_of(where, v):
    from apf_explorer.navigation.mission import parse_marker_id
    from apf_explorer.params import ParamError
    out = []
    for i, m in enumerate(_list(where, v)):
        try:
            out.append(parse_marker_id(m, "%s[%d]" % (where, i)))
        except ParamError as err:
            raise CampaignError(str(err)) from None
    return out


def spawns_of(where, v):
    out = []
    for i, s in enumerate(_list(where, v)):
        if not isinstance(s, list) or len(s) != 3:
            raise CampaignError("%s[%d]=%r: expected [x, y, yaw] (m, m, rad)" % (where, i, s))
        out.append(tuple(_number("%s[%d]" % (where, i), c) for c in s))
    return out


# ------------------------------------------------------------------------ parameters


def _flat(where, tree):
    """{'node/param': value} of a {node: {param: value}} mapping."""
    out = {}
    for node, params in _mapping(where, tree).items():
        for param, value in _mapping("%s.%s" % (where, node), params).items():
            out["%s/%s" % (node, param)] = value
    return out


def _overlay(flat):
    tree = {}
    for key, value in flat.items():
        node, param = key.split("/", 1)
        tree.setdefault(node, {})[param] = value
    return tree


def _label(values):
    if not values:
        return "defaults"
    short = [k.split("/", 1)[1] for k in values]
    names = short if len(set(short)) == len(short) else list(values)
    return " ".join("%s=%s" % (n, json.dumps(v)) for n, v in zip(names, values.values()))


def param_sets_of(section):
    """(parameter sets, swept names) of the ``parameters`` section."""
    if section is None:
        return (ParamSet("p0", "defaults", {}, {}),), ()
    _mapping("parameters", section, ("grid", "sets"))
    if ("grid" in section) == ("sets" in section):
        raise CampaignError("parameters: give either grid or sets, not %s"
                            % ("both" if section else "neither"))
    if "grid" in section:
        flat = _flat("parameters.grid", section["grid"])
        for key, values in flat.items():
            _list("parameters.grid.%s" % key.replace("/", "."), values)
        keys = list(flat)
        combos = [dict(zip(keys, c)) for c in itertools.product(*(flat[k] for k in keys))]
    else:
        combos = [_flat("parameters.sets[%d]" % i, s or {})
                  for i, s in enumerate(_list("parameters.sets", section["sets"]))]
    names = []
    for c in combos:
        names += [k for k in c if k not in names]
    swept = tuple(k for k in names
                  if len({json.dumps(c.get(k), sort_keys=True) for c in combos}) > 1)
    sets = tuple(ParamSet("p%d" % i, _label({k: c[k] for k in c if k in swept} or c),
                          _overlay(c), {k: c.get(k) for k in swept})
                 for i, c in enumerate(combos))
    return sets, swept


def check_overlays(param_sets):
    """Every overlay against mission.launch's nodes and parameters (launchconfig)."""
    from apf_explorer.launchconfig import ConfigError, check_overlay, read_launch
    nodes = read_launch(os.path.join(PKG_DIR, "launch", LAUNCH), PKG_DIR)
    for ps in param_sets:
        try:
            check_overlay(ps.overlay, nodes, LAUNCH)
        except ConfigError as err:
            raise CampaignError("parameters, set %s (%s): %s" % (ps.id, ps.label, err)) from None


# ------------------------------------------------------------------------ worlds


@dataclass(frozen=True)
class _World:
    """One world of the campaign before the other axes multiply it."""
    base_name: str
    kind: str
    world_seed: Optional[int] = None
    variant: Optional[int] = None
    world_file: Optional[str] = None
    marker_id: Optional[int] = None       # fixed (montecarlo plan, trap: None = its own)
    noise_seed: Optional[int] = None      # fixed (montecarlo plan)
    fixed_marker: bool = False
    markers: Optional[List[int]] = None
    seeds: Optional[List[int]] = None
    spawns: Optional[List[tuple]] = None


def _resolve_path(base_dir, path):
    path = os.path.expanduser(str(path))
    return os.path.normpath(path if os.path.isabs(path) else os.path.join(base_dir, path))


def worlds_of(entries, base_dir, scoring):
    from apf_explorer.worlds.config import load_config, trap_variants
    from apf_explorer.worlds.mission import mission_of
    out = []
    gen_cfg = None
    for i, entry in enumerate(_list("worlds", entries)):
        where = "worlds[%d]" % i
        _mapping(where, entry, WORLD_KINDS + ("markers", "seeds", "spawns"))
        kinds = [k for k in WORLD_KINDS if k in entry]
        if len(kinds) != 1:
            raise CampaignError("%s: expected one of %s, got %s" % (
                where, ", ".join(WORLD_KINDS), ", ".join(kinds) or "none"))
        kind, body = kinds[0], entry[kinds[0]]
        axes = dict(markers=markers_of(where + ".markers", entry["markers"])
                    if "markers" in entry else None,
                    seeds=seeds_of(where + ".seeds", entry["seeds"]) if "seeds" in entry else None,
                    spawns=spawns_of(where + ".spawns", entry["spawns"])
                    if "spawns" in entry else None)
        if kind in ("trap", "montecarlo") and gen_cfg is None:
            gen_cfg = load_config(scoring)
        if kind == "generated":
            _mapping(where + ".generated", body, ("seeds",))
            for s in seeds_of(where + ".generated.seeds", body.get("seeds")):
                out.append(_World("gen_s%d" % s, "random", world_seed=s, **axes))
        elif kind == "trap":
            _mapping(where + ".trap", body, ("seeds", "variants"))
            n = len(trap_variants(gen_cfg))
            variants = [None] if "variants" not in body else [
                _int("%s.trap.variants[%d]" % (where, j), v, 0)
                for j, v in enumerate(_list(where + ".trap.variants", body["variants"]))]
            for v in variants:
                if v is not None and v >= n:
                    raise CampaignError("%s.trap.variants: %d: expected 0..%d" % (where, v, n - 1))
            for s in seeds_of(where + ".trap.seeds", body.get("seeds")):
                for v in variants:
                    out.append(_World("trap_s%d%s" % (s, "" if v is None else "_v%d" % v),
                                      "trap", world_seed=s, variant=v, fixed_marker=True,
                                      **axes))
        elif kind == "file":
            path = _resolve_path(base_dir, body)
            if not os.path.isfile(path):
                raise CampaignError("%s.file: %s: no such file" % (where, path))
            try:
                mission_of(path)          # its rooms and base: the navigation's and scoring's
            except UserError as err:
                raise CampaignError("%s.file: %s" % (where, err)) from None
            name = os.path.splitext(os.path.basename(path))[0]
            out.append(_World(name, "file", world_file=path, **axes))
        else:
            out += _montecarlo_worlds(where, body, gen_cfg, scoring, axes)
    return out


def _montecarlo_worlds(where, body, gen_cfg, scoring, axes):
    """bench/montecarlo's plan (:func:`apf_explorer.bench.montecarlo.plan_runs`)."""
    from apf_explorer.bench.montecarlo import load_bench_config, plan_runs
    from apf_explorer.worlds.config import trap_variants
    from apf_explorer.worlds.scene import analyse
    from apf_explorer.worlds.sdf_reader import load_world
    _mapping(where + ".montecarlo", body, ("random", "traps", "seed", "variant"))
    n = _int(where + ".montecarlo.random", body.get("random", 0), 0)
    traps = _int(where + ".montecarlo.traps", body.get("traps", 0), 0)
    seed = _int(where + ".montecarlo.seed", body.get("seed", 0), 0)
    variants = len(trap_variants(gen_cfg))
    variant = body.get("variant")
    if variant is not None and not 0 <= _int(where + ".montecarlo.variant", variant, 0) < variants:
        raise CampaignError("%s.montecarlo.variant %d: expected 0..%d" % (where, variant,
                                                                          variants - 1))
    if n + traps == 0:
        raise CampaignError("%s.montecarlo: no runs (random and traps both 0)" % where)
    ids = [m.id for m in analyse(load_world(gen_cfg.path(gen_cfg.base_world)), gen_cfg).markers]
    plan = plan_runs(n, traps, seed, ids, load_bench_config(scoring), variants, variant)
    return [_World(p.name, p.kind, world_seed=p.world_seed, variant=p.variant,
                   marker_id=p.marker_id, noise_seed=p.noise_seed, fixed_marker=True,
                   spawns=axes["spawns"]) for p in plan]


# ------------------------------------------------------------------------ the whole file


def _expand(worlds, markers, seeds, spawns, param_sets):
    runs = []
    for w in worlds:
        m_axis = [w.marker_id] if w.fixed_marker else (w.markers or markers)
        if m_axis is None:
            raise CampaignError("world %s: no marker ids (give markers: at the top or in "
                                "its entry)" % w.base_name)
        n_axis = [w.noise_seed] if w.noise_seed is not None else (w.seeds or seeds)
        s_axis = w.spawns or spawns
        for m, n, (k, sp), ps in itertools.product(m_axis, n_axis, enumerate(s_axis),
                                                   param_sets):
            name = w.base_name
            name += "_m%d" % m if len(m_axis) > 1 else ""
            name += "_n%d" % n if len(n_axis) > 1 else ""
            name += "_sp%d" % k if len(s_axis) > 1 else ""
            name += "_%s" % ps.id if len(param_sets) > 1 else ""
            runs.append(Run(name, w.kind, w.world_seed, int(n), m, w.variant, w.world_file,
                            tuple(sp), ps.id, ps.label, ps.overlay))
    seen = set()
    for r in runs:
        if r.name in seen:
            raise CampaignError("run %s twice: the worlds list names the same world twice"
                                % r.name)
        seen.add(r.name)
    return tuple(runs)


def campaign_from_dict(doc, path="<campaign>"):
    """A checked :class:`Campaign` from a parsed YAML mapping; paths relative to ``path``'s
    folder."""
    _mapping(path, doc, TOP_KEYS)
    base_dir = os.path.dirname(os.path.abspath(path))
    scoring = _resolve_path(base_dir, doc["scoring"]) if doc.get("scoring") else DEFAULT_SCORING
    if not os.path.isfile(scoring):
        raise CampaignError("scoring: %s: no such file" % scoring)
    keep = doc.get("keep", "all")
    if keep not in KEEP:
        raise CampaignError("keep=%r: expected one of %s" % (keep, ", ".join(KEEP)))
    goals = doc.get("goals", False)
    if not isinstance(goals, bool):
        raise CampaignError("goals=%r: expected true or false" % (goals,))
    launch_args = _mapping("launch_args", doc.get("launch_args") or {})
    markers = markers_of("markers", doc["markers"]) if "markers" in doc else None
    seeds = seeds_of("seeds", doc["seeds"]) if "seeds" in doc else [0]
    spawns = spawns_of("spawns", doc["spawns"]) if "spawns" in doc else [(0.0, 0.0, 0.0)]
    param_sets, swept = param_sets_of(doc.get("parameters"))
    check_overlays(param_sets)
    worlds = worlds_of(doc.get("worlds"), base_dir, scoring)
    runs = _expand(worlds, markers, seeds, spawns, param_sets)
    name = str(doc.get("name") or os.path.splitext(os.path.basename(path))[0])
    return Campaign(name, os.path.abspath(path), scoring, keep, goals,
                    {str(k): str(v) for k, v in launch_args.items()}, runs, param_sets, swept)


def read_campaign_yaml(path):
    try:
        with open(path) as fh:
            doc = yaml.safe_load(fh)
    except OSError as err:
        raise CampaignError("%s: %s" % (path, err.strerror or err)) from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        raise CampaignError("%s: not valid YAML%s" % (
            path, " (line %d)" % (mark.line + 1) if mark is not None else "")) from None
    return doc


def load_campaign(path, edit=None):
    """The campaign of the file at ``path``; ``edit(doc)`` may change the parsed YAML
    first (bench/montecarlo sets its counts so)."""
    doc = read_campaign_yaml(path)
    if edit is not None:
        edit(doc)
    return campaign_from_dict(doc, path)
