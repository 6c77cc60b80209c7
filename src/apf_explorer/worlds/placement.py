"""Where the generator puts things (issue 9), seeded and checked against the
:class:`~apf_explorer.worlds.scene.Scene`: cylinders moved by up to ``cylinder_shift``
keeping a passable gap (:func:`move_cylinders`), markers on an inner wall face of their
room (:func:`place_markers`, :func:`marker_problems`), and the trap across a leg of the
mission (:func:`place_trap`, :func:`trap_problems`).
"""
import math
from dataclasses import dataclass, replace
from typing import Tuple

import numpy as np

from apf_explorer.worlds.config import GeneratorError
from apf_explorer.worlds.geometry2d import (frame_rect, point_polygon_distance,
                                            polygon_distance, polygons_overlap)
from apf_explorer.worlds.scene import Cylinder, FRONT_GAP, Face, marker_plate

TRAP_MODELS = ("trap_back", "trap_left", "trap_right")
TRAP_APPROACH = 1.5                      # [m] kept clear in front of the trap's mouth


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
        _, plate = marker_plate(scene.world.model(m.model))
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
                "back": rounded(self.back), "direction": rounded(self.d), "left": rounded(self.l),
                "inner_width": round(self.inner_width, 4), "depth": round(self.depth, 4),
                "thickness": self.thickness, "height": self.height,
                "boxes": [{"model": n, "centre": rounded(c), "size": list(s), "yaw": round(y, 6)}
                          for n, c, s, y in self.boxes()]}


def rounded(v, digits=4):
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
