"""The world generator's configuration (the ``generator`` section of config/montecarlo.yaml),
read and checked: :func:`load_config` -> :class:`GeneratorConfig` (rooms, margins, the
trap's geometry and its variants, :func:`trap_variants`). The rooms (interiors, arrival
points), the base and the spawn point come from the base world's own mission file
(``NAME.mission.yaml`` beside it, :mod:`apf_explorer.worlds.mission`). :func:`read_yaml`
reads a YAML mapping with one-line errors (also used by the Monte-Carlo benchmark).
"""
import os
from dataclasses import dataclass, field, replace
from typing import Dict, Tuple

from apf_explorer.errors import UserError
from apf_explorer.package import package_path
from apf_explorer.params import ParamError, check_value

PKG_DIR = package_path()
DEFAULT_CONFIG = os.path.join(PKG_DIR, "config", "montecarlo.yaml")


#: the keys of config/montecarlo.yaml's generator section
SECTION_KEYS = ("base_world", "face_snap", "face_tolerance", "marker_z", "marker_end_margin",
                "marker_front_depth", "marker_view_depth", "marker_view_margin",
                "marker_spacing", "cylinder_shift", "robot_radius", "passage_margin",
                "point_margin", "max_tries", "trap")


class GeneratorError(UserError):
    """The generator cannot make a world: one line naming what is wrong."""


@dataclass(frozen=True)
class TrapConfig:
    """The ``generator.trap`` section of config/montecarlo.yaml (see the comments there)."""
    leg_start: Tuple[float, float] = (4.5, -1.5)
    leg_end: object = "room2"
    marker_room: str = "room2"
    along: Tuple[float, float] = (6.5, 8.0)
    lateral: Tuple[float, float] = (-0.2, 0.2)
    yaw_jitter_deg: float = 5.0
    inner_width: Tuple[float, float] = (1.6, 2.0)
    depth: Tuple[float, float] = (1.0, 1.4)
    thickness: float = 0.2
    height: float = 1.0
    rgba: Tuple[float, float, float, float] = (0.55, 0.42, 0.3, 1.0)
    # the class of trap worlds (issue 14): :func:`trap_variants`
    legs: Tuple["TrapLeg", ...] = ()
    shapes: Tuple[str, ...] = ("U", "L")
    mid_along: Tuple[float, float] = (0.35, 0.65)
    door_distance: Tuple[float, float] = (0.6, 2.0)


SHAPES = ("U", "L")


@dataclass(frozen=True)
class TrapLeg:
    """A leg of the tour a trap can be put on: from ``start`` [m] to ``end`` (a room's
    arrival point, 'base', or [x, y]); the trap run searches ``marker_room``'s marker so
    that the mission drives this leg; ``door`` [m]: where the leg passes a door (None:
    no door on it)."""
    name: str
    start: Tuple[float, float]
    end: object
    marker_room: str
    door: object = None
    overrides: Tuple[Tuple[str, Tuple[float, float]], ...] = ()   # (key, range) for this leg


LEG_OVERRIDES = ("mid_along", "lateral", "inner_width", "depth", "door_distance")


@dataclass(frozen=True)
class TrapVariant:
    """One kind of trap world: a ``shape`` (U or L) on a ``leg``, mid-leg or within
    ``door_distance`` of its door (``placement`` 'mid' or 'door')."""
    leg: TrapLeg
    placement: str
    shape: str

    @property
    def name(self):
        return "%s_%s_%s" % (self.leg.name, self.placement, self.shape)


def trap_variants(cfg):
    """Every trap variant of the configuration, in a fixed order (leg, placement, shape)."""
    out = []
    for leg in cfg.trap.legs:
        for placement in ("mid", "door") if leg.door is not None else ("mid",):
            for shape in cfg.trap.shapes:
                out.append(TrapVariant(leg, placement, shape))
    return out


@dataclass(frozen=True)
class GeneratorConfig:
    """The ``generator`` section of config/montecarlo.yaml (units and reasons there)."""
    base_world: str = "worlds/rooms.world"
    face_snap: float = 0.35
    face_tolerance: float = 0.05
    marker_z: Tuple[float, float] = (0.1, 0.5)
    marker_end_margin: float = 0.05
    marker_front_depth: float = 0.3
    marker_view_depth: float = 1.0
    marker_view_margin: float = 0.2
    marker_spacing: float = 0.4
    cylinder_shift: float = 0.5
    robot_radius: float = 0.31
    passage_margin: float = 0.2
    point_margin: float = 0.5
    max_tries: int = 2000
    trap: TrapConfig = TrapConfig()
    # from the base world's mission file (filled by config_from_dict): each room's
    # interior box [x_min, x_max, y_min, y_max] (snapped to the wall faces within
    # face_snap) and arrival point, the base, the spawn point; the mission itself
    mission: object = None
    rooms: Dict[str, Tuple[float, float, float, float]] = field(default_factory=dict)
    arrivals: Dict[str, Tuple[float, float]] = field(default_factory=dict)
    base: Tuple[float, float] = (0.0, 0.0)
    spawn: Tuple[float, float] = (0.0, 0.0)

    @property
    def passage(self):
        """[m] least gap between two obstacles: the robot's width plus a margin."""
        return 2.0 * self.robot_radius + self.passage_margin

    @property
    def point_clearance(self):
        """[m] least distance from the spawn and arrival points to an obstacle."""
        return self.robot_radius + self.point_margin

    def path(self, relative):
        return relative if os.path.isabs(relative) else os.path.join(PKG_DIR, relative)


def _number_pair(name, value, ordered=True):
    pair = check_value(name, value, list)
    if len(pair) != 2:
        raise ParamError("parameter %s=%r: expected two numbers [low, high]" % (name, value))
    pair = tuple(check_value(name, v, float) for v in pair)
    if ordered and pair[0] > pair[1]:
        raise ParamError("parameter %s=%r: expected [low, high] with low <= high"
                         % (name, value))
    return pair


def read_yaml(path, what):
    import yaml
    try:
        with open(path) as fh:
            doc = yaml.safe_load(fh)
    except FileNotFoundError:
        raise GeneratorError("%s: no such %s" % (path, what)) from None
    except (OSError, yaml.YAMLError) as err:
        raise GeneratorError("%s: cannot read the %s: %s"
                             % (path, what, str(err).splitlines()[0])) from None
    return doc if isinstance(doc, dict) else {}


def mission_rooms(mission):
    """{room name: interior box} of a base world's mission; GeneratorError for a room
    whose interior is not a box (the generator snaps box sides to wall faces)."""
    rooms = {}
    for r in mission.rooms:
        if r.box is None:
            raise GeneratorError("%s: room %s: the generator needs a box interior [x_min, "
                                 "x_max, y_min, y_max], not a polygon" % (mission.path, r.name))
        rooms[r.name] = r.box
    return rooms


def config_from_dict(section, base_dir=PKG_DIR, mission=None):
    """A checked :class:`GeneratorConfig` from the ``generator`` mapping; ParamError
    (one line naming the parameter) for a bad value. ``mission``: the base world's
    :class:`~apf_explorer.worlds.mission.WorldMission` (default: read from its file)."""
    from apf_explorer.worlds.mission import mission_of
    d = dict(section or {})
    default = GeneratorConfig()
    get = d.get
    extra = sorted(set(d) - set(SECTION_KEYS))
    if extra:
        raise ParamError("parameter generator.%s: unknown (the rooms, arrival points, base "
                         "and spawn come from the base world's mission file; accepted: %s)"
                         % (extra[0], ", ".join(SECTION_KEYS)))
    base_world = check_value("generator.base_world", get("base_world", default.base_world), str)
    if mission is None:
        mission = mission_of(base_world if os.path.isabs(base_world)
                             else os.path.join(base_dir, base_world))

    def num(key, minimum=None, allow_equal_min=True, kind=float):
        return check_value("generator." + key, get(key, getattr(default, key)), kind,
                           minimum=minimum, allow_equal_min=allow_equal_min)

    rooms = mission_rooms(mission)
    trap_in = get("trap", {}) or {}
    if not isinstance(trap_in, dict):
        raise ParamError("parameter generator.trap=%r: expected a mapping" % (trap_in,))
    tdef = TrapConfig()

    def tnum(key, minimum=None, allow_equal_min=True):
        return check_value("generator.trap." + key, trap_in.get(key, getattr(tdef, key)),
                           float, minimum=minimum, allow_equal_min=allow_equal_min)

    def tpair(key, minimum=None):
        pair = _number_pair("generator.trap." + key, trap_in.get(key, list(getattr(tdef, key))))
        if minimum is not None and pair[0] < minimum:
            raise ParamError("parameter generator.trap.%s=%r: expected values >= %s"
                             % (key, list(pair), minimum))
        return pair

    leg_end = trap_in.get("leg_end", tdef.leg_end)
    if not isinstance(leg_end, str):
        leg_end = _number_pair("generator.trap.leg_end", leg_end, ordered=False)
    elif leg_end not in rooms:
        raise ParamError("parameter generator.trap.leg_end=%r: expected a room name (%s) or "
                         "[x, y]" % (leg_end, ", ".join(rooms)))
    marker_room = check_value("generator.trap.marker_room",
                              trap_in.get("marker_room", tdef.marker_room), str,
                              choices=list(rooms))
    rgba = check_value("generator.trap.rgba", trap_in.get("rgba", list(tdef.rgba)), list)
    if len(rgba) != 4 or not all(isinstance(c, (int, float)) and not isinstance(c, bool)
                                 and 0.0 <= c <= 1.0 for c in rgba):
        raise ParamError("parameter generator.trap.rgba=%r: expected [r, g, b, a] in 0..1"
                         % (rgba,))
    trap = TrapConfig(
        leg_start=_number_pair("generator.trap.leg_start",
                               trap_in.get("leg_start", list(tdef.leg_start)), ordered=False),
        leg_end=leg_end, marker_room=marker_room,
        along=tpair("along", 0.0), lateral=tpair("lateral"),
        yaw_jitter_deg=tnum("yaw_jitter_deg", 0.0),
        inner_width=tpair("inner_width", 0.0), depth=tpair("depth", 0.0),
        thickness=tnum("thickness", 0.0, False), height=tnum("height", 0.0, False),
        rgba=tuple(float(c) for c in rgba))
    if trap.inner_width[0] <= 0.0 or trap.depth[0] <= 0.0:
        raise ParamError("parameter generator.trap.inner_width / depth: expected > 0")
    shapes = check_value("generator.trap.shapes", trap_in.get("shapes", list(tdef.shapes)), list)
    if not shapes or any(v not in SHAPES for v in shapes):
        raise ParamError("parameter generator.trap.shapes=%r: expected a non-empty list of %s"
                         % (shapes, " and ".join(SHAPES)))
    legs = []
    for i, leg in enumerate(check_value("generator.trap.legs", trap_in.get("legs", []), list)):
        key = "generator.trap.legs[%d]" % i
        if not isinstance(leg, dict) or not {"name", "start", "end", "marker_room"} <= set(leg):
            raise ParamError("parameter %s=%r: expected {name, start: [x, y], end: room | "
                             "base | [x, y], marker_room, door: [x, y] | null}" % (key, leg))
        end = leg["end"]
        if isinstance(end, str):
            if end != "base" and end not in rooms:
                raise ParamError("parameter %s.end=%r: expected a room name (%s), base or "
                                 "[x, y]" % (key, end, ", ".join(rooms)))
        else:
            end = _number_pair(key + ".end", end, ordered=False)
        door = leg.get("door")
        extra = set(leg) - {"name", "start", "end", "marker_room", "door"} - set(LEG_OVERRIDES)
        if extra:
            raise ParamError("parameter %s: unknown key(s) %s (ranges that may be set per leg: "
                             "%s)" % (key, ", ".join(sorted(extra)), ", ".join(LEG_OVERRIDES)))
        overrides = tuple((k, _number_pair("%s.%s" % (key, k), leg[k]))
                          for k in LEG_OVERRIDES if k in leg)
        legs.append(TrapLeg(
            check_value(key + ".name", leg["name"], str),
            _number_pair(key + ".start", leg["start"], ordered=False), end,
            check_value(key + ".marker_room", leg["marker_room"], str, choices=list(rooms)),
            None if door is None else _number_pair(key + ".door", door, ordered=False),
            overrides))
    mid_along = tpair("mid_along", 0.0)
    if mid_along[1] > 1.0:
        raise ParamError("parameter generator.trap.mid_along=%r: expected fractions in 0..1"
                         % (list(mid_along),))
    trap = replace(trap, legs=tuple(legs), shapes=tuple(shapes), mid_along=mid_along,
                   door_distance=tpair("door_distance", 0.0))
    marker_z = _number_pair("generator.marker_z", get("marker_z", list(default.marker_z)))
    if marker_z[0] < 0.0:
        raise ParamError("parameter generator.marker_z=%r: expected heights >= 0"
                         % (list(marker_z),))
    cfg = GeneratorConfig(
        base_world=base_world,
        face_snap=num("face_snap", 0.0, False), face_tolerance=num("face_tolerance", 0.0),
        marker_z=marker_z,
        marker_end_margin=num("marker_end_margin", 0.0),
        marker_front_depth=num("marker_front_depth", 0.0, False),
        marker_view_depth=num("marker_view_depth", 0.0),
        marker_view_margin=num("marker_view_margin", 0.0),
        marker_spacing=num("marker_spacing", 0.0),
        cylinder_shift=num("cylinder_shift", 0.0),
        robot_radius=num("robot_radius", 0.0, False),
        passage_margin=num("passage_margin", 0.0),
        point_margin=num("point_margin", 0.0),
        max_tries=num("max_tries", 1, kind=int),
        trap=trap)
    return with_mission(cfg, mission)


def with_mission(cfg, mission, base_world=None):
    """``cfg`` with the rooms, arrival points, base and spawn of ``mission`` (and
    ``base_world`` when given: another base world and its mission)."""
    return replace(cfg, mission=mission, rooms=mission_rooms(mission),
                   arrivals={r.name: tuple(r.arrival) for r in mission.rooms},
                   base=tuple(mission.base), spawn=tuple(mission.spawn[:2]),
                   base_world=base_world or cfg.base_world)


def load_config(path=None, base_world=None):
    """The checked generator configuration of ``path`` (default config/montecarlo.yaml);
    ``base_world``: a world file in place of its ``generator.base_world``."""
    path = path or DEFAULT_CONFIG
    doc = read_yaml(path, "configuration")
    section = dict(doc.get("generator") or {})
    if base_world:
        section["base_world"] = os.path.abspath(base_world)
    try:
        return config_from_dict(section)
    except ParamError as err:
        raise GeneratorError("%s: %s" % (path, err)) from None
