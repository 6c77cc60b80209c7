"""Unseen worlds for the Monte-Carlo benchmark (issue 9), rospy-free.

From a base world (``worlds/rooms.world``, read with :mod:`apf_explorer.sim.sdf`) and a
seed, :func:`generate_world` makes a variant in which

- every ArUco marker is moved to a random place on an inner wall face of its own room:
  the plate's back on the face, facing into the room, its centre 0.1..0.5 m high,
  uniform over the usable length of the room's faces; the plate and end margins lie on
  one face (not over a wall end, a corner or a door opening), no wall stands in front
  of it (``marker_front_depth``), no cylinder stands in front of it
  (``marker_view_depth``), and it keeps ``marker_spacing`` from every other marker;
- every cylinder is moved by up to ``cylinder_shift`` (uniform over the disc), keeping
  a passable gap (2 robot radii + ``passage_margin``) to every wall and every other
  cylinder and ``robot_radius + point_margin`` from the spawn point and every arrival
  point, so the rooms stay reachable.

:func:`trap_world` adds a U of three boxes to the base world (markers and cylinders
where they were): across a leg of the mission (from room 1 toward room 2 by default),
its mouth toward the robot coming along the leg, where the APF planner (report eqs.
17-35) meets a local minimum (eq. 35) that the escape manoeuvre of section 6.1.6 has
to get out of.

Rooms come from ``config/montecarlo.yaml``: approximate extents (original-world.md),
each side snapped to the wall faces of the SDF that face into the room; arrival points
and the base come from ``config/navigation.yaml`` (the navigation's only map knowledge).

The world is written as SDF 1.6 that :func:`apf_explorer.sim.sdf.load_world` reads
(:func:`world_to_sdf` writes any world of the loader's subset), with a JSON file of
metadata next to it (marker ids and rooms for scoring, what moved, the trap's geometry).
Same seed and configuration, same bytes.

Command line::

    python -m apf_explorer.worlds.generator OUT.world [--seed N] [--trap]

prints a summary of what moved; bad input is one line and exit status 2.
"""
import argparse
import json
import math
import os
from dataclasses import dataclass, field, replace
from typing import Dict, List, Tuple
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from apf_explorer.errors import UserError, run_main
from apf_explorer.jsonio import read_json, write_json
from apf_explorer.params import ParamError, check_value
from apf_explorer.sim import sdf

PKG_DIR = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))))
DEFAULT_CONFIG = os.path.join(PKG_DIR, "config", "montecarlo.yaml")
APF_NAMESPACE = "https://github.com/apf-explorer/sdf"
PARALLEL = math.cos(math.radians(1.0))   # faces within 1 degree of a room side count
FRONT_GAP = 0.003                        # [m] the front-free check starts this far out
TRAP_MODELS = ("trap_back", "trap_left", "trap_right")
TRAP_APPROACH = 1.5                      # [m] kept clear in front of the trap's mouth


class GeneratorError(UserError):
    """The generator cannot make a world: one line naming what is wrong."""


# ----------------------------------------------------------------------- configuration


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
    navigation_config: str = "config/navigation.yaml"
    rooms: Dict[str, Tuple[float, float, float, float]] = field(default_factory=lambda: {
        "room1": (5.0, 10.0, -10.0, 0.0), "room2": (-10.0, -5.0, -10.0, 0.58),
        "room3": (5.0, 10.0, 0.0, 10.0)})
    face_snap: float = 0.35
    face_tolerance: float = 0.05
    spawn: Tuple[float, float] = (0.0, 0.0)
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
    # goals of the navigation (filled from navigation_config by load_config)
    arrivals: Dict[str, Tuple[float, float]] = field(default_factory=dict)
    base: Tuple[float, float] = (0.0, 0.0)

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


def _read_yaml(path, what):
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


def navigation_goals(path):
    """(arrival point per room name, base) from the navigation's goals file."""
    doc = _read_yaml(path, "navigation parameters")
    arrivals = {}
    for i, room in enumerate(doc.get("rooms") or []):
        try:
            arrivals[str(room["name"])] = tuple(float(v) for v in room["goal"][:2])
        except (KeyError, TypeError, ValueError, IndexError):
            raise GeneratorError("%s: rooms[%d]: expected {name, goal: [x, y]}"
                                 % (path, i)) from None
    if not arrivals:
        raise GeneratorError("%s: no rooms with arrival points" % path)
    base = _number_pair("base", doc.get("base", [0.0, 0.0]), ordered=False)
    return arrivals, base


def config_from_dict(section, base_dir=PKG_DIR, goals=None):
    """A checked :class:`GeneratorConfig` from the ``generator`` mapping; ParamError
    (one line naming the parameter) for a bad value. ``goals`` = (arrivals, base) skips
    reading the navigation file."""
    d = dict(section or {})
    default = GeneratorConfig()
    get = d.get

    def num(key, minimum=None, allow_equal_min=True, kind=float):
        return check_value("generator." + key, get(key, getattr(default, key)), kind,
                           minimum=minimum, allow_equal_min=allow_equal_min)

    rooms_in = get("rooms", default.rooms)
    if not isinstance(rooms_in, dict) or not rooms_in:
        raise ParamError("parameter generator.rooms=%r: expected a mapping name: "
                         "[x_min, x_max, y_min, y_max]" % (rooms_in,))
    rooms = {}
    for name, ext in rooms_in.items():
        key = "generator.rooms.%s" % name
        ext = check_value(key, ext, list)
        if len(ext) != 4:
            raise ParamError("parameter %s=%r: expected [x_min, x_max, y_min, y_max]"
                             % (key, ext))
        ext = tuple(check_value(key, v, float) for v in ext)
        if not (ext[0] < ext[1] and ext[2] < ext[3]):
            raise ParamError("parameter %s=%r: expected x_min < x_max and y_min < y_max"
                             % (key, list(ext)))
        rooms[str(name)] = ext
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
        base_world=check_value("generator.base_world", get("base_world", default.base_world),
                               str),
        navigation_config=check_value("generator.navigation_config",
                                      get("navigation_config", default.navigation_config),
                                      str),
        rooms=rooms,
        face_snap=num("face_snap", 0.0, False), face_tolerance=num("face_tolerance", 0.0),
        spawn=_number_pair("generator.spawn", get("spawn", list(default.spawn)), ordered=False),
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
    if goals is None:
        nav_path = cfg.navigation_config if os.path.isabs(cfg.navigation_config) \
            else os.path.join(base_dir, cfg.navigation_config)
        goals = navigation_goals(nav_path)
    arrivals, base = goals
    missing = [name for name in rooms if name not in arrivals]
    if missing:
        raise GeneratorError("room %s of generator.rooms has no arrival point in %s (it has %s)"
                             % (missing[0], cfg.navigation_config, ", ".join(arrivals)))
    return replace(cfg, arrivals={k: arrivals[k] for k in rooms}, base=tuple(base))


def load_config(path=None):
    """The checked generator configuration of ``path`` (default config/montecarlo.yaml)."""
    path = path or DEFAULT_CONFIG
    doc = _read_yaml(path, "configuration")
    try:
        return config_from_dict(doc.get("generator"))
    except ParamError as err:
        raise GeneratorError("%s: %s" % (path, err)) from None


# ---------------------------------------------------------------------- 2-D geometry


def _cross(a, b):
    return float(a[0] * b[1] - a[1] * b[0])


def ccw(points):
    """The polygon ``points`` (k x 2) in counter-clockwise order."""
    p = np.asarray(points, dtype=float)
    area = sum(_cross(p[i], p[(i + 1) % len(p)]) for i in range(len(p)))
    return p if area >= 0.0 else p[::-1].copy()


def segment_distance(a, b, p):
    """Distance from point ``p`` to the segment ``a``-``b``."""
    a, b, p = (np.asarray(v, dtype=float) for v in (a, b, p))
    ab = b - a
    denom = float(ab @ ab)
    t = 0.0 if denom == 0.0 else min(1.0, max(0.0, float((p - a) @ ab) / denom))
    return float(np.linalg.norm(p - (a + t * ab)))


def inside(poly, p, eps=1e-9):
    """True when ``p`` lies in the convex counter-clockwise polygon ``poly`` (or on it)."""
    n = len(poly)
    return all(_cross(poly[(i + 1) % n] - poly[i], np.asarray(p) - poly[i]) >= -eps
               for i in range(n))


def point_polygon_distance(poly, p):
    """0 inside the convex polygon, else the distance to its outline."""
    if inside(poly, p):
        return 0.0
    n = len(poly)
    return min(segment_distance(poly[i], poly[(i + 1) % n], p) for i in range(n))


def polygons_overlap(a, b, eps=1e-9):
    """True when two convex polygons share interior points (touching is not overlapping):
    the separating axis test."""
    for poly in (a, b):
        n = len(poly)
        for i in range(n):
            edge = poly[(i + 1) % n] - poly[i]
            axis = np.array([-edge[1], edge[0]])
            pa, pb = a @ axis, b @ axis
            if pa.max() <= pb.min() + eps or pb.max() <= pa.min() + eps:
                return False
    return True


def polygon_distance(a, b):
    """Least distance between two convex polygons (0 when they overlap)."""
    if polygons_overlap(a, b):
        return 0.0
    return min(min(point_polygon_distance(b, v) for v in a),
               min(point_polygon_distance(a, v) for v in b))


def frame_rect(origin, t, n, u0, u1, d0, d1):
    """Counter-clockwise rectangle {origin + u t + d n : u0 <= u <= u1, d0 <= d <= d1}."""
    o, t, n = (np.asarray(v, dtype=float) for v in (origin, t, n))
    return ccw([o + u0 * t + d0 * n, o + u1 * t + d0 * n, o + u1 * t + d1 * n,
                o + u0 * t + d1 * n])


def rpy_from_matrix(r):
    """SDF roll, pitch, yaw of a rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = -math.asin(max(-1.0, min(1.0, float(r[2, 0]))))
    if abs(math.cos(pitch)) < 1e-9:                       # gimbal lock: roll = 0
        return 0.0, pitch, math.atan2(-float(r[0, 1]), float(r[1, 1]))
    return (math.atan2(float(r[2, 1]), float(r[2, 2])), pitch,
            math.atan2(float(r[1, 0]), float(r[0, 0])))


def pose_from_matrix(m):
    """6-number SDF pose of a 4x4 transform."""
    return tuple(float(v) for v in m[:3, 3]) + rpy_from_matrix(m[:3, :3])


# ------------------------------------------------------------------------------ scene


@dataclass
class Face:
    """A wall's vertical side: from ``p0`` to ``p1`` on the ground, ``n`` its outward unit
    normal, ``t`` its unit tangent, heights ``zmin``..``zmax``."""
    model: str
    p0: np.ndarray
    p1: np.ndarray
    t: np.ndarray
    n: np.ndarray
    length: float
    zmin: float
    zmax: float


@dataclass
class Room:
    """A room: approximate extent, exact ``interior`` (x0, x1, y0, y1) between the inner
    wall faces, ``arrival`` point, the ``faces`` that bound it (facing into it)."""
    name: str
    approx: Tuple[float, float, float, float]
    interior: Tuple[float, float, float, float]
    arrival: Tuple[float, float]
    faces: List[Face]

    def contains(self, p, tolerance=0.0):
        x0, x1, y0, y1 = self.interior
        return (x0 - tolerance <= p[0] <= x1 + tolerance and
                y0 - tolerance <= p[1] <= y1 + tolerance)

    def polygon(self, tolerance=0.0):
        x0, x1, y0, y1 = self.interior
        return ccw([(x0 - tolerance, y0 - tolerance), (x1 + tolerance, y0 - tolerance),
                    (x1 + tolerance, y1 + tolerance), (x0 - tolerance, y1 + tolerance)])


@dataclass
class Cylinder:
    model: str
    centre: np.ndarray
    radius: float


@dataclass
class Scene:
    """What the generator needs to know about a base world."""
    world: sdf.World
    walls: List[Tuple[str, np.ndarray]]          # (model, ccw polygon) of every box obstacle
    faces: List[Face]
    cylinders: List[Cylinder]
    markers: List[sdf.ArucoMarker]
    rooms: Dict[str, Room]
    marker_room: Dict[int, str]                  # marker id -> room name


_SIDES = (("west", (1.0, 0.0), 0, 0), ("east", (-1.0, 0.0), 0, 1),
          ("south", (0.0, 1.0), 1, 2), ("north", (0.0, -1.0), 1, 3))


def _faces_of(model, poly, zmin, zmax):
    faces = []
    for i in range(len(poly)):
        p0, p1 = poly[i], poly[(i + 1) % len(poly)]
        length = float(np.linalg.norm(p1 - p0))
        if length < 1e-9:
            continue
        t = (p1 - p0) / length
        faces.append(Face(model, p0.copy(), p1.copy(), t, np.array([t[1], -t[0]]), length,
                          zmin, zmax))
    return faces


def _room(name, approx, arrival, faces, cfg):
    interior = list(approx)
    found = {}
    for side, inward, axis, index in _SIDES:
        inward = np.array(inward)
        lateral = 1 - axis
        lo, hi = (approx[0], approx[1]) if lateral == 0 else (approx[2], approx[3])
        coords = []
        for f in faces:
            if float(f.n @ inward) < PARALLEL:
                continue
            coord = 0.5 * (f.p0[axis] + f.p1[axis])
            if abs(coord - approx[index]) > cfg.face_snap:
                continue
            a, b = sorted((f.p0[lateral], f.p1[lateral]))
            if min(b, hi) - max(a, lo) <= 0.0:
                continue
            coords.append(coord)
            found.setdefault(side, []).append(f)
        if not coords:
            raise GeneratorError("room %s: no wall face facing into it within %g m of its %s "
                                 "side (%s = %g in generator.rooms)"
                                 % (name, cfg.face_snap, side, "xy"[axis], approx[index]))
        interior[index] = max(coords) if inward[axis] > 0 else min(coords)
    faces_in = [f for side in found.values() for f in side]
    return Room(name, tuple(approx), tuple(float(v) for v in interior),
                tuple(arrival), faces_in)


def analyse(world, cfg):
    """The :class:`Scene` of a loaded base world; GeneratorError for what it cannot use."""
    walls, faces, cylinders = [], [], []
    collisions = {}
    for placed in world.placed_shapes():
        if placed.shape.collision and placed.shape.kind != "plane":
            collisions.setdefault(placed.model.name, []).append(placed)
    for fp in sdf.footprints_2d(world):
        shapes = collisions[fp.model]
        if fp.kind == "circle":
            if len(shapes) != 1 or shapes[0].shape.kind != "cylinder":
                raise GeneratorError("model %r: only single upright cylinders can be moved "
                                     "(it has %s)" % (fp.model, ", ".join(
                                         s.shape.kind for s in shapes)))
            cylinders.append(Cylinder(fp.model, np.array(fp.centre, dtype=float), fp.radius))
            continue
        poly = ccw(np.array(fp.points, dtype=float))
        walls.append((fp.model, poly))
        if len(poly) == 4:
            faces.extend(_faces_of(fp.model, poly, fp.zmin, fp.zmax))
    rooms = {name: _room(name, approx, cfg.arrivals[name], faces, cfg)
             for name, approx in cfg.rooms.items()}
    markers = sdf.aruco_markers(world)
    marker_room = {}
    for m in markers:
        homes = [r.name for r in rooms.values() if r.contains(m.position, cfg.face_tolerance)]
        if len(homes) != 1:
            raise GeneratorError("marker %d at (%.2f, %.2f) is in %s of the rooms (%s)"
                                 % (m.id, m.position[0], m.position[1],
                                    "none" if not homes else "several", ", ".join(rooms)))
        if m.id in marker_room:
            raise GeneratorError("marker id %d appears twice in the base world" % m.id)
        marker_room[m.id] = homes[0]
    return Scene(world, walls, faces, cylinders, markers, rooms, marker_room)


def _plate(model):
    """The plate (link, visual shape) of a marker model."""
    link = model.links[0]
    return link, [s for s in link.shapes if s.visual][0]


# ------------------------------------------------------------------------- placement


def _points(cfg):
    """(name, xy) of the spawn point and every arrival point."""
    return [("spawn", np.array(cfg.spawn))] + [
        ("%s arrival" % name, np.array(xy)) for name, xy in cfg.arrivals.items()]


def _cylinder_ok(c, radius, others, scene, cfg):
    for _, poly in scene.walls:
        if point_polygon_distance(poly, c) - radius < cfg.passage:
            return False
    for o in others:
        if float(np.linalg.norm(c - o.centre)) - radius - o.radius < cfg.passage:
            return False
    return all(float(np.linalg.norm(c - p)) - radius >= cfg.point_clearance
               for _, p in _points(cfg))


def move_cylinders(scene, cfg, rng):
    """New centres of the cylinders, each within ``cylinder_shift`` of where it was."""
    current = [Cylinder(c.model, c.centre.copy(), c.radius) for c in scene.cylinders]
    for i, cyl in enumerate(current):
        others = current[:i] + current[i + 1:]
        for _ in range(cfg.max_tries):
            r = cfg.cylinder_shift * math.sqrt(rng.random())
            a = rng.uniform(-math.pi, math.pi)
            c = scene.cylinders[i].centre + r * np.array([math.cos(a), math.sin(a)])
            if _cylinder_ok(c, cyl.radius, others, scene, cfg):
                cyl.centre = c
                break
        else:
            raise GeneratorError("%s: no place within %g m of (%.2f, %.2f) keeps %.2f m from "
                                 "the walls and cylinders and %.2f m from the spawn and "
                                 "arrival points (%d tries)"
                                 % (cyl.model, cfg.cylinder_shift, scene.cylinders[i].centre[0],
                                    scene.cylinders[i].centre[1], cfg.passage,
                                    cfg.point_clearance, cfg.max_tries))
    return current


@dataclass
class MarkerPlacement:
    """Where a marker goes: its ``face``, ``u`` along it [m], centre height ``z``."""
    id: int
    model: str
    room: str
    face: Face
    u: float
    z: float
    width: float
    height: float
    depth: float

    @property
    def face_point(self):
        return self.face.p0 + self.u * self.face.t

    @property
    def centre(self):
        """Centre of the printed face (3-D), ``depth`` in front of the wall face."""
        xy = self.face_point + self.face.n * self.depth
        return np.array([xy[0], xy[1], self.z])


def _usable(face, room, width, cfg):
    """The interval of u where a plate of ``width`` lies on ``face`` and in the room."""
    lo = width / 2.0 + cfg.marker_end_margin
    hi = face.length - width / 2.0 - cfg.marker_end_margin
    lateral = 1 if abs(face.t[1]) > abs(face.t[0]) else 0
    a, b = (room.interior[0], room.interior[1]) if lateral == 0 else \
        (room.interior[2], room.interior[3])
    a, b = a + width / 2.0, b - width / 2.0
    # p0[lat] + u t[lat] in [a, b]
    u_a = (a - face.p0[lateral]) / face.t[lateral]
    u_b = (b - face.p0[lateral]) / face.t[lateral]
    lo, hi = max(lo, min(u_a, u_b)), min(hi, max(u_a, u_b))
    return (lo, hi) if hi > lo else None


def marker_problems(p, room, scene, cylinders, others, cfg, walls=None):
    """Why a marker placement is not acceptable (empty list: it is)."""
    f, half = p.face, p.width / 2.0
    problems = []
    if not cfg.marker_z[0] - 1e-9 <= p.z <= cfg.marker_z[1] + 1e-9:
        problems.append("height %.3f outside %g..%g" % (p.z, *cfg.marker_z))
    if p.z - p.height / 2.0 < f.zmin - 1e-9 or p.z + p.height / 2.0 > f.zmax + 1e-9:
        problems.append("plate beyond the wall's height")
    m = cfg.marker_end_margin
    if p.u - half - m < -1e-9 or p.u + half + m > f.length + 1e-9:
        problems.append("plate over the end of the wall face")
    front = frame_rect(f.p0, f.t, f.n, p.u - half - m, p.u + half + m, FRONT_GAP,
                       cfg.marker_front_depth)
    for model, poly in (scene.walls if walls is None else walls):
        if polygons_overlap(front, poly):
            problems.append("wall %s in front of the plate" % model)
    plate = frame_rect(f.p0, f.t, f.n, p.u - half, p.u + half, 0.0, cfg.marker_front_depth)
    if not all(room.contains(c, cfg.face_tolerance) for c in plate):
        problems.append("not inside %s" % room.name)
    vm = cfg.marker_view_margin
    view = frame_rect(f.p0, f.t, f.n, p.u - half - vm, p.u + half + vm, 0.0,
                      cfg.marker_view_depth)
    for cyl in cylinders:
        if point_polygon_distance(view, cyl.centre) < cyl.radius:
            problems.append("cylinder %s in front of the plate" % cyl.model)
    for o in others:
        if float(np.linalg.norm(p.centre - o.centre)) < cfg.marker_spacing:
            problems.append("too close to marker %d" % o.id)
    return problems


def place_markers(scene, cylinders, cfg, rng):
    """A :class:`MarkerPlacement` for every marker of the base world, in file order."""
    placed = {}
    originals = []
    for m in scene.markers:
        _, plate = _plate(scene.world.model(m.model))
        depth, width, height = plate.size
        room = scene.rooms[scene.marker_room[m.id]]
        originals.append((m, room, width, height, depth))
    for m, room, width, height, depth in originals:
        segments = [(f, iv) for f in room.faces for iv in [_usable(f, room, width, cfg)]
                    if iv is not None and f.zmax >= cfg.marker_z[0] + height / 2.0]
        if not segments:
            raise GeneratorError("room %s: no wall face wide enough for marker %d"
                                 % (room.name, m.id))
        lengths = np.array([iv[1] - iv[0] for _, iv in segments])
        others = [p for k, p in placed.items() if k != m.id]
        for _ in range(cfg.max_tries):
            f, (lo, hi) = segments[int(rng.choice(len(segments), p=lengths / lengths.sum()))]
            z_hi = min(cfg.marker_z[1], f.zmax - height / 2.0)
            p = MarkerPlacement(m.id, m.model, room.name, f, rng.uniform(lo, hi),
                                rng.uniform(cfg.marker_z[0], z_hi), width, height, depth)
            if not marker_problems(p, room, scene, cylinders, others, cfg):
                placed[m.id] = p
                break
        else:
            raise GeneratorError("marker %d: no free place on the walls of %s in %d tries"
                                 % (m.id, room.name, cfg.max_tries))
    return [placed[m.id] for m in scene.markers]


@dataclass
class TrapPlacement:
    """The U: ``back`` is the middle of the back's inner face, ``d`` the unit vector from
    the mouth to the back (the leg's direction, jittered), ``l`` its left normal."""
    back: np.ndarray
    d: np.ndarray
    l: np.ndarray
    inner_width: float
    depth: float
    thickness: float
    height: float
    leg_start: Tuple[float, float]
    leg_end: Tuple[float, float]
    shape: str = "U"          # U: both arms; L: the back and the arm on ``side``
    side: int = 1             # L only: +1 the left arm, -1 the right one

    def boxes(self):
        """(model name, centre xy, size (along d, along l, z), yaw) of the boxes."""
        w, dp, t = self.inner_width, self.depth, self.thickness
        yaw = math.atan2(self.d[1], self.d[0])
        arm = self.back - self.d * dp / 2.0
        out = [("trap_back", self.back + self.d * t / 2.0, (t, w + 2 * t, self.height), yaw)]
        if self.shape == "U" or self.side > 0:
            out.append(("trap_left", arm + self.l * (w + t) / 2.0, (dp, t, self.height), yaw))
        if self.shape == "U" or self.side < 0:
            out.append(("trap_right", arm - self.l * (w + t) / 2.0, (dp, t, self.height), yaw))
        return out

    def polygons(self):
        out = []
        for name, c, size, yaw in self.boxes():
            d = np.array([math.cos(yaw), math.sin(yaw)])
            l = np.array([-d[1], d[0]])
            out.append((name, frame_rect(c, d, l, -size[0] / 2, size[0] / 2,
                                         -size[1] / 2, size[1] / 2)))
        return out

    def approach(self, length=TRAP_APPROACH):
        """The area in front of the mouth the robot comes through."""
        half = self.inner_width / 2.0 + self.thickness
        return frame_rect(self.back, self.d, self.l, -self.depth - length, -self.depth,
                          -half, half)

    def metadata(self):
        return {"leg_start": list(self.leg_start), "leg_end": list(self.leg_end),
                "shape": self.shape, "side": self.side if self.shape == "L" else 0,
                "back": _r(self.back), "direction": _r(self.d), "left": _r(self.l),
                "inner_width": round(self.inner_width, 4), "depth": round(self.depth, 4),
                "thickness": self.thickness, "height": self.height,
                "boxes": [{"model": n, "centre": _r(c), "size": list(s), "yaw": round(y, 6)}
                          for n, c, s, y in self.boxes()]}


def _r(v, digits=4):
    return [round(float(x), digits) for x in v]


def trap_problems(trap, scene, cylinders, cfg):
    """Why a trap placement is not acceptable (empty list: it is)."""
    problems = []
    polys = trap.polygons()
    for name, poly in polys:
        for model, wall in scene.walls:
            if polygon_distance(poly, wall) < cfg.passage:
                problems.append("%s too close to %s" % (name, model))
        for cyl in cylinders:
            if point_polygon_distance(poly, cyl.centre) - cyl.radius < cfg.passage:
                problems.append("%s too close to %s" % (name, cyl.model))
        for label, p in _points(cfg) + [("leg start", np.array(trap.leg_start))]:
            if point_polygon_distance(poly, p) < cfg.point_clearance:
                problems.append("%s too close to the %s" % (name, label))
    approach = trap.approach()
    for model, wall in scene.walls:
        if polygons_overlap(approach, wall):
            problems.append("%s in front of the trap's mouth" % model)
    for cyl in cylinders:
        if point_polygon_distance(approach, cyl.centre) < cyl.radius:
            problems.append("%s in front of the trap's mouth" % cyl.model)
    return problems


def _leg_point(cfg, where):
    if isinstance(where, str):
        return np.array(cfg.base if where == "base" else cfg.arrivals[where], dtype=float)
    return np.array(where, dtype=float)


def place_trap(scene, cylinders, cfg, rng, variant=None):
    """A :class:`TrapPlacement` across the configured leg (``variant`` None: the
    ``leg_start`` .. ``leg_end`` leg, a U ``along`` from its start), or of a
    :class:`TrapVariant`: mid-leg (``mid_along``, fractions of the leg) or with its back's
    outer face ``door_distance`` before the leg's door, mouth toward the leg's start."""
    tc = cfg.trap
    if variant is not None:
        return _place_variant(scene, cylinders, cfg, rng, variant)
    start = np.array(tc.leg_start, dtype=float)
    end = np.array(cfg.arrivals[tc.leg_end] if isinstance(tc.leg_end, str) else tc.leg_end,
                   dtype=float)
    leg = end - start
    if np.linalg.norm(leg) < 1e-6:
        raise GeneratorError("generator.trap: leg_start and leg_end are the same point")
    d0 = leg / np.linalg.norm(leg)
    l0 = np.array([-d0[1], d0[0]])
    for _ in range(cfg.max_tries):
        along = rng.uniform(*tc.along)
        lateral = rng.uniform(*tc.lateral)
        jitter = math.radians(rng.uniform(-tc.yaw_jitter_deg, tc.yaw_jitter_deg))
        yaw = math.atan2(d0[1], d0[0]) + jitter
        d = np.array([math.cos(yaw), math.sin(yaw)])
        trap = TrapPlacement(start + along * d0 + lateral * l0, d, np.array([-d[1], d[0]]),
                             rng.uniform(*tc.inner_width), rng.uniform(*tc.depth),
                             tc.thickness, tc.height, tuple(start), tuple(end))
        if not trap_problems(trap, scene, cylinders, cfg):
            return trap
    raise GeneratorError("generator.trap: no U along the leg from (%.2f, %.2f) to (%.2f, %.2f) "
                         "keeps clear of walls, cylinders and goals in %d tries"
                         % (start[0], start[1], end[0], end[1], cfg.max_tries))


def _place_variant(scene, cylinders, cfg, rng, variant):
    leg = variant.leg
    tc = replace(cfg.trap, **dict(leg.overrides))
    start = np.array(leg.start, dtype=float)
    end = _leg_point(cfg, leg.end)
    aim = end if variant.placement == "mid" else np.array(leg.door, dtype=float)
    span = float(np.linalg.norm(aim - start))
    if span < 1e-6:
        raise GeneratorError("generator.trap.legs %s: start and %s are the same point"
                             % (leg.name, "end" if variant.placement == "mid" else "door"))
    d0 = (aim - start) / span
    l0 = np.array([-d0[1], d0[0]])
    for _ in range(cfg.max_tries):
        if variant.placement == "mid":
            along = rng.uniform(*tc.mid_along) * span
        else:
            along = span - rng.uniform(*tc.door_distance) - tc.thickness
        lateral = rng.uniform(*tc.lateral)
        jitter = math.radians(rng.uniform(-tc.yaw_jitter_deg, tc.yaw_jitter_deg))
        yaw = math.atan2(d0[1], d0[0]) + jitter
        d = np.array([math.cos(yaw), math.sin(yaw)])
        side = 1 if rng.random() < 0.5 else -1
        trap = TrapPlacement(start + along * d0 + lateral * l0, d, np.array([-d[1], d[0]]),
                             rng.uniform(*tc.inner_width), rng.uniform(*tc.depth),
                             tc.thickness, tc.height, tuple(start), tuple(end),
                             variant.shape, side)
        if not trap_problems(trap, scene, cylinders, cfg):
            return trap
    raise GeneratorError("generator.trap: no %s %s on leg %s keeps clear of walls, cylinders "
                         "and goals in %d tries" % (variant.placement, variant.shape, leg.name,
                                                    cfg.max_tries))


# ------------------------------------------------------------------------ new worlds


@dataclass
class GeneratedWorld:
    """A generated :class:`~apf_explorer.sim.sdf.World` and its JSON ``metadata``."""
    world: sdf.World
    metadata: dict


def _moved_model(model, pose):
    return replace(model, pose=tuple(float(v) for v in pose))


def _marker_pose(model, p):
    """Model pose putting the plate's back on the face: plate frame x = n, z = up."""
    link, plate = _plate(model)
    n = p.face.n
    plate_m = np.eye(4)
    plate_m[:3, :3] = sdf.rotation_rpy(0.0, 0.0, math.atan2(n[1], n[0]))
    xy = p.face_point + n * p.depth / 2.0
    plate_m[:3, 3] = (xy[0], xy[1], p.z)
    inner = sdf.pose_matrix(link.pose) @ sdf.pose_matrix(plate.pose)
    return pose_from_matrix(plate_m @ np.linalg.inv(inner))


def _box_model(name, centre, size, yaw, rgba):
    pose = (float(centre[0]), float(centre[1]), size[2] / 2.0, 0.0, 0.0, float(yaw))
    shapes = [sdf.Shape("collision", "box", sdf.ZERO_POSE, True, False, size=tuple(size)),
              sdf.Shape("visual", "box", sdf.ZERO_POSE, False, True, size=tuple(size),
                        rgba=tuple(rgba))]
    return sdf.Model(name, pose, True, [sdf.Link("link", sdf.ZERO_POSE, shapes)])


def _base(cfg, base):
    path = base or cfg.path(cfg.base_world)
    return sdf.load_world(path), path


def _common_metadata(kind, seed, scene, cfg, base_path):
    rel = os.path.relpath(base_path, PKG_DIR) if base_path.startswith(PKG_DIR) else base_path
    return {"generator": "apf_explorer.worlds.generator", "kind": kind, "seed": int(seed),
            "base_world": rel,
            "base": list(cfg.base), "spawn": list(cfg.spawn),
            "rooms": {r.name: {"interior": [round(v, 5) for v in r.interior],
                               "arrival": list(r.arrival)} for r in scene.rooms.values()},
            "robot_radius": cfg.robot_radius, "passage": round(cfg.passage, 4),
            "point_clearance": round(cfg.point_clearance, 4)}


def _marker_metadata(marker_id, room, position, normal, wall, original):
    return {"id": int(marker_id), "room": room, "position": _r(position, 5),
            "normal": _r(normal, 6), "wall": wall, "original": _r(original, 5)}


def generate_world(seed, cfg=None, base=None):
    """Markers moved on their rooms' walls, cylinders moved a little: a GeneratedWorld."""
    cfg = cfg or load_config()
    world, base_path = _base(cfg, base)
    scene = analyse(world, cfg)
    rng = np.random.default_rng(int(seed))
    cylinders = move_cylinders(scene, cfg, rng)
    markers = place_markers(scene, cylinders, cfg, rng)
    by_model = {c.model: c for c in cylinders}
    by_marker = {p.model: p for p in markers}
    originals = {m.model: m for m in scene.markers}
    models = []
    for model in world.models:
        if model.name in by_model:
            old = {c.model: c for c in scene.cylinders}[model.name]
            delta = by_model[model.name].centre - old.centre
            pose = list(model.pose)
            pose[0] += float(delta[0])
            pose[1] += float(delta[1])
            model = _moved_model(model, pose)
        elif model.name in by_marker:
            model = _moved_model(model, _marker_pose(model, by_marker[model.name]))
        models.append(model)
    new = replace(world, name="%s_seed%d" % (world.name, int(seed)), models=models)
    meta = _common_metadata("random", seed, scene, cfg, base_path)
    placed = {m.model: m for m in sdf.aruco_markers(new)}
    meta["markers"] = [_marker_metadata(p.id, p.room, placed[p.model].position,
                                        placed[p.model].normal, p.face.model,
                                        originals[p.model].position) for p in markers]
    meta["cylinders"] = [{"model": c.model, "radius": c.radius,
                          "from": _r(old.centre), "to": _r(c.centre),
                          "shift": round(float(np.linalg.norm(c.centre - old.centre)), 4)}
                         for c, old in zip(cylinders, scene.cylinders)]
    meta["trap"] = None
    return GeneratedWorld(new, meta)


def trap_world(seed, cfg=None, base=None, variant=None):
    """The base world plus a trap: a GeneratedWorld. ``variant``: None (a U of three
    boxes across the configured leg), a :class:`TrapVariant`, or an index into
    :func:`trap_variants`."""
    cfg = cfg or load_config()
    if isinstance(variant, int):
        variants = trap_variants(cfg)
        if not variants:
            raise GeneratorError("generator.trap.legs: none configured")
        variant = variants[variant % len(variants)]
    world, base_path = _base(cfg, base)
    scene = analyse(world, cfg)
    clash = [m.name for m in world.models if m.name in TRAP_MODELS]
    if clash:
        raise GeneratorError("the base world already has a model named %s" % clash[0])
    rng = np.random.default_rng(int(seed))
    trap = place_trap(scene, scene.cylinders, cfg, rng, variant)
    boxes = [_box_model(n, c, s, y, cfg.trap.rgba) for n, c, s, y in trap.boxes()]
    new = replace(world, name="%s_trap_seed%d" % (world.name, int(seed)),
                  models=list(world.models) + boxes)
    meta = _common_metadata("trap", seed, scene, cfg, base_path)
    meta["markers"] = [_marker_metadata(m.id, scene.marker_room[m.id], m.position, m.normal,
                                        None, m.position) for m in scene.markers]
    meta["cylinders"] = [{"model": c.model, "radius": c.radius, "from": _r(c.centre),
                          "to": _r(c.centre), "shift": 0.0} for c in scene.cylinders]
    room = cfg.trap.marker_room if variant is None else variant.leg.marker_room
    target = [m.id for m in scene.markers if scene.marker_room[m.id] == room]
    meta["trap"] = dict(trap.metadata(), marker_room=room,
                        marker_id=target[0] if target else None)
    if variant is not None:
        meta["trap"].update(variant=variant.name, leg=variant.leg.name,
                            placement=variant.placement)
    return GeneratedWorld(new, meta)


# ---------------------------------------------------------------------------- writing


def _num(v):
    text = "%.10g" % float(v)
    return "0" if text in ("-0", "0") else text


def _nums(values):
    return " ".join(_num(v) for v in values)


def _geometry(shape):
    if shape.kind == "box":
        body = "<box><size>%s</size></box>" % _nums(shape.size)
    elif shape.kind == "cylinder":
        body = "<cylinder><radius>%s</radius><length>%s</length></cylinder>" % (
            _num(shape.radius), _num(shape.length))
    elif shape.kind == "sphere":
        body = "<sphere><radius>%s</radius></sphere>" % _num(shape.radius)
    else:
        body = "<plane><normal>%s</normal><size>%s</size></plane>" % (
            _nums(shape.normal), _nums(shape.size))
    return "<geometry>%s</geometry>" % body


def _material(shape, indent):
    lines = [indent + "<material>"]
    tex = shape.texture
    if tex is not None and tex.kind == "wall":
        lines.append(indent + "  <script><name>%s</name></script>" % sdf.WALL_TEXTURE_SCRIPT)
    elif tex is not None and tex.kind == "file":
        lines.append(indent + "  <pbr><metal><albedo_map>%s</albedo_map></metal></pbr>"
                     % escape(os.path.abspath(tex.path)))
    colour = _nums(shape.rgba)
    lines.append(indent + "  <ambient>%s</ambient>" % colour)
    lines.append(indent + "  <diffuse>%s</diffuse>" % colour)
    lines.append(indent + "</material>")
    return lines


def _pose_line(pose, indent):
    if all(abs(v) == 0.0 for v in pose):
        return []
    return [indent + "<pose>%s</pose>" % _nums(pose)]


def world_to_sdf(world, comment=None):
    """SDF 1.6 text of a world of the loader's subset (lights, physics etc. are not kept:
    the loader ignores them)."""
    out = ['<?xml version="1.0"?>']
    if comment:
        out.append("<!--\n  %s\n-->" % escape(comment).replace("--", "- -").replace(
            "\n", "\n  "))
    out.append('<sdf version="1.6" xmlns:apf=%s>' % quoteattr(APF_NAMESPACE))
    out.append("  <world name=%s>" % quoteattr(world.name))
    out.append("    <gravity>%s</gravity>" % _nums(world.gravity))
    for model in world.models:
        out.append("    <model name=%s>" % quoteattr(model.name))
        out.append("      <static>true</static>")
        if model.aruco is not None:
            out.append('      <apf:aruco size="%s" dictionary=%s/>'
                       % (_num(model.aruco.size), quoteattr(model.aruco.dictionary)))
        out += _pose_line(model.pose, "      ")
        for link in model.links:
            out.append("      <link name=%s>" % quoteattr(link.name))
            out += _pose_line(link.pose, "        ")
            for shape in link.shapes:
                tag = "collision" if shape.collision else "visual"
                out.append("        <%s name=%s>" % (tag, quoteattr(shape.name)))
                out += _pose_line(shape.pose, "          ")
                out.append("          " + _geometry(shape))
                if shape.visual:
                    out += _material(shape, "          ")
                out.append("        </%s>" % tag)
            out.append("      </link>")
        out.append("    </model>")
    out.append("  </world>")
    out.append("</sdf>")
    return "\n".join(out) + "\n"


def metadata_path(world_path):
    """The JSON file next to a world file: NAME.world -> NAME.json."""
    root, _ = os.path.splitext(world_path)
    return root + ".json"


def save(generated, path):
    """Write the world to ``path`` and its metadata next to it; returns the world as
    :func:`apf_explorer.sim.sdf.load_world` reads it back (a check that it loads)."""
    meta = dict(generated.metadata, world=os.path.basename(path))
    how = "%s(%d)" % ("trap_world" if meta["kind"] == "trap" else "generate_world",
                      meta["seed"])            # (no double hyphen inside an XML comment)
    comment = ("%s world made by apf_explorer.worlds.generator.%s from %s with the\n"
               "configuration of config/montecarlo.yaml. Metadata (marker ids and rooms, what "
               "moved): %s" % (meta["kind"], how, meta["base_world"],
                               os.path.basename(metadata_path(path))))
    directory = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(directory, exist_ok=True)
        with open(path, "w") as fh:
            fh.write(world_to_sdf(generated.world, comment))
        write_json(metadata_path(path), meta)
    except OSError as err:
        raise GeneratorError("%s: cannot write (%s)" % (path, err.strerror or err)) from None
    return sdf.load_world(path)


def marker_rooms(world_path, cfg=None):
    """{marker id: room name} of the world at ``world_path``: from the metadata
    :func:`save` wrote next to it when there is one, else the rooms of the configuration
    (``cfg``, default config/montecarlo.yaml) found in the world by :func:`analyse`; None
    when neither tells (no metadata, and the world does not have those rooms)."""
    meta = read_json(metadata_path(world_path))
    if isinstance(meta, dict) and isinstance(meta.get("markers"), list):
        try:
            return {int(m["id"]): str(m["room"]) for m in meta["markers"]}
        except (KeyError, TypeError, ValueError):
            pass
    try:
        return dict(analyse(sdf.load_world(world_path), cfg or load_config()).marker_room)
    except UserError:
        return None


def load_metadata(world_path):
    """The metadata JSON written next to ``world_path`` by :func:`save`."""
    path = metadata_path(world_path)
    try:
        with open(path) as fh:
            return json.load(fh)
    except (OSError, ValueError) as err:
        raise GeneratorError("%s: cannot read the world's metadata (%s)"
                             % (path, getattr(err, "strerror", None) or err)) from None


# ------------------------------------------------------------------------ command line


def _facing(normal):
    """'+x', '-y', ... for an axis-aligned normal, else its heading in degrees."""
    for axis, name in ((0, "x"), (1, "y")):
        if abs(normal[axis]) > PARALLEL:
            return ("+" if normal[axis] > 0 else "-") + name
    return "%.0f deg" % math.degrees(math.atan2(normal[1], normal[0]))


def describe(meta):
    """Lines summarising a generated world's metadata."""
    lines = []
    for m in meta["markers"]:
        lines.append("marker %d (%s): (%.2f, %.2f, %.2f) facing %s%s" % (
            m["id"], m["room"], *m["position"], _facing(m["normal"]),
            "" if m["wall"] is None else " on %s" % m["wall"]))
    for c in meta["cylinders"]:
        if c["shift"]:
            lines.append("%s: moved %.2f m to (%.2f, %.2f)" % (c["model"], c["shift"],
                                                               *c["to"]))
    trap = meta.get("trap")
    if trap:
        lines.append("trap: %s %.2f m wide, %.2f m deep, back at (%.2f, %.2f), mouth toward "
                     "(%.2f, %.2f); search marker %s in %s"
                     % (trap.get("shape", "U"), trap["inner_width"], trap["depth"],
                        *trap["back"],
                        *trap["leg_start"], trap["marker_id"], trap["marker_room"]))
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m apf_explorer.worlds.generator",
        description="Write an unseen variant of the rooms world (markers moved on their "
                    "rooms' walls, cylinders moved) or a trap world, with its metadata "
                    "JSON next to it.")
    parser.add_argument("out", nargs="?",
                        help="world file to write (NAME.world; NAME.json beside it)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--trap", action="store_true", help="a trap world instead")
    parser.add_argument("--variant", type=int, help="with --trap: the trap variant's index "
                        "(leg, placement, shape; --list-variants) instead of the default U")
    parser.add_argument("--list-variants", action="store_true",
                        help="print the trap variants and exit")
    parser.add_argument("--base", help="base world (default: generator.base_world)")
    parser.add_argument("--config", help="configuration (default config/montecarlo.yaml)")
    args = parser.parse_args(argv)
    cfg = load_config(args.config)
    if args.list_variants:
        for i, v in enumerate(trap_variants(cfg)):
            print("%2d  %s (search marker of %s)" % (i, v.name, v.leg.marker_room))
        return 0
    if args.out is None:
        parser.error("the world file to write is required")
    if args.trap:
        gen = trap_world(args.seed, cfg, args.base, args.variant)
    else:
        gen = generate_world(args.seed, cfg, args.base)
    loaded = save(gen, args.out)
    print(sdf.summary(loaded))
    for line in describe(gen.metadata):
        print("  " + line)
    print("wrote %s and %s" % (args.out, metadata_path(args.out)))
    return 0


if __name__ == "__main__":
    run_main(main, "apf_explorer.worlds.generator")
