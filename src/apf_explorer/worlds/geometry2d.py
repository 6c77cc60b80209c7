"""Plane geometry of the world generator: counter-clockwise polygons as (N, 2) arrays,
point and segment distances, overlap tests (separating axes), rectangles in a face's
frame; and the roll-pitch-yaw of a rotation matrix for writing poses back.
"""
import math

import numpy as np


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
