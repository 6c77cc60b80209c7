"""What the generator knows of a base world (:func:`analyse`): its rooms, each side snapped
to the wall faces of the SDF that face into the room, the walls' faces, the cylinders
and the markers' plates; rospy-free.
"""
import math
from dataclasses import dataclass
from typing import Dict, List, Tuple

import numpy as np

from apf_explorer.worlds.config import GeneratorError
from apf_explorer.worlds.derived import ArucoMarker, aruco_markers, footprints_2d
from apf_explorer.worlds.geometry2d import ccw
from apf_explorer.worlds.model import World

PARALLEL = math.cos(math.radians(1.0))   # faces within 1 degree of a room side count
FRONT_GAP = 0.003                        # [m] the front-free check starts this far out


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
    world: World
    walls: List[Tuple[str, np.ndarray]]          # (model, ccw polygon) of every box obstacle
    faces: List[Face]
    cylinders: List[Cylinder]
    markers: List[ArucoMarker]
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
                                 "side (%s = %g in the base world's mission file)"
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
    for fp in footprints_2d(world):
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
    markers = aruco_markers(world)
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


def marker_plate(model):
    """The plate (link, visual shape) of a marker model."""
    link = model.links[0]
    return link, [s for s in link.shapes if s.visual][0]
