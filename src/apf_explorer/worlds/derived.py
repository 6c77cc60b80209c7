"""What other parts derive from a loaded :class:`~apf_explorer.worlds.model.World`,
rospy- and pybullet-free:

- :func:`aruco_markers`: where each ArUco marker is, which way it faces, which way is up;
- :func:`footprints_2d`: 2-D obstacle outlines with their height range (the lidar's fast
  path, map accuracy, plots, the world generator).
"""
import math
from dataclasses import dataclass
from typing import Tuple

import numpy as np


@dataclass(frozen=True)
class ArucoMarker:
    """Where a marker is: ``position`` is the centre of the printed face [m], ``normal``
    the unit vector it faces, ``up`` the unit vector from its bottom to its top edge."""
    id: int
    dictionary: str
    size: float
    model: str
    position: Tuple[float, float, float]
    normal: Tuple[float, float, float]
    up: Tuple[float, float, float]
    quaternion: Tuple[float, float, float, float]


def _vector(values):
    return tuple(float(v) for v in values)


def aruco_markers(world):
    """The ArUco markers of ``world`` (models named aruco_<id>), in file order."""
    markers = []
    for placed in world.placed_shapes():
        spec = placed.model.aruco
        if spec is None or not placed.shape.visual:
            continue
        normal, up = placed.rotation[:, 0], placed.rotation[:, 2]
        centre = placed.matrix[:3, 3] + normal * placed.shape.size[0] / 2.0
        markers.append(ArucoMarker(spec.id, spec.dictionary, spec.size, placed.model.name,
                                   _vector(centre), _vector(normal), _vector(up),
                                   placed.quaternion))
    return markers


@dataclass(frozen=True)
class Footprint:
    """The outline of an obstacle on the ground plane and the heights it spans.

    kind 'polygon': ``points`` are the convex outline, counter-clockwise (an upright box
    gives its 4 corners); kind 'circle': ``centre`` and ``radius``. zmin, zmax in metres.
    """
    model: str
    kind: str
    points: Tuple[Tuple[float, float], ...]
    centre: Tuple[float, float]
    radius: float
    zmin: float
    zmax: float


CIRCLE_SAMPLES = 32     # points per cap when a tilted cylinder is outlined as a polygon
UPRIGHT_TOLERANCE = 1e-6


def convex_hull(points):
    """Counter-clockwise convex hull of 2-D points (Andrew's monotone chain)."""
    pts = sorted(set((round(float(x), 9), round(float(y), 9)) for x, y in points))
    if len(pts) <= 2:
        return pts

    def half(sequence):
        chain = []
        for p in sequence:
            while len(chain) >= 2 and ((chain[-1][0] - chain[-2][0]) * (p[1] - chain[-2][1])
                                       - (chain[-1][1] - chain[-2][1]) * (p[0] - chain[-2][0])
                                       ) <= 1e-12:
                chain.pop()
            chain.append(p)
        return chain[:-1]

    return half(pts) + half(reversed(pts))


def _polygon(model, corners):
    hull = convex_hull(corners[:, :2])
    centre = tuple(float(v) for v in np.mean(hull, axis=0))
    return Footprint(model, "polygon", tuple(hull), centre, 0.0,
                     float(corners[:, 2].min()), float(corners[:, 2].max()))


def _footprint(placed):
    shape, matrix, name = placed.shape, placed.matrix, placed.model.name
    centre, rotation = matrix[:3, 3], matrix[:3, :3]
    if shape.kind == "sphere":
        return Footprint(name, "circle", (), _vector(centre[:2]), shape.radius,
                         float(centre[2] - shape.radius), float(centre[2] + shape.radius))
    if shape.kind == "box":
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        corners = centre + (signs * np.array(shape.size) / 2.0) @ rotation.T
        return _polygon(name, corners)
    axis = rotation[:, 2]                                  # cylinder
    half = axis * shape.length / 2.0
    if abs(abs(axis[2]) - 1.0) < UPRIGHT_TOLERANCE:
        return Footprint(name, "circle", (), _vector(centre[:2]), shape.radius,
                         float(centre[2] - abs(half[2])), float(centre[2] + abs(half[2])))
    angles = np.linspace(0.0, 2.0 * math.pi, CIRCLE_SAMPLES, endpoint=False)
    ring = (np.outer(np.cos(angles), rotation[:, 0]) + np.outer(np.sin(angles), rotation[:, 1])
            ) * shape.radius
    return _polygon(name, np.vstack([centre + half + ring, centre - half + ring]))


def footprints_2d(world):
    """Footprints of every collision shape that is not a plane (the ground), file order."""
    return [_footprint(placed) for placed in world.placed_shapes()
            if placed.shape.collision and placed.shape.kind != "plane"]
