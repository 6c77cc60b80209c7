"""Planar ray casting against the static world, in numpy (the lidar's fast path).

The worlds of our SDF subset are static; when every obstacle is an upright prism (a box
or cylinder whose axis is vertical), a horizontal lidar ray at height z meets exactly
the 2D footprints of the obstacles whose height range contains z. This casts all rays
against those segments and circles at once: 720 rays in well under a millisecond, where
PyBullet's rayTestBatch takes about 3 ms in the rooms world. `supports(world)` tells
whether a world qualifies; the engine falls back to PyBullet's ray casts otherwise (and
a parameter selects PyBullet's always).

The rays-by-shapes stage runs in a small C kernel (raycast2d_kernel.c, built on first
use by apf_explorer.ckernel) when it builds: the same bits as the numpy version, which
runs without a compiler.
"""
import ctypes
import os

import numpy as np

from apf_explorer import ckernel
from apf_explorer.worlds.derived import footprints_2d

KERNEL_SOURCE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "raycast2d_kernel.c")

UPRIGHT_TOLERANCE = 1e-6


def supports(world):
    """True when every non-ground collision shape is an upright box or cylinder."""
    for placed in world.placed_shapes():
        shape = placed.shape
        if not shape.collision or shape.kind == "plane":
            continue
        if shape.kind not in ("box", "cylinder"):
            return False
        if abs(placed.rotation[2, 2] - 1.0) > UPRIGHT_TOLERANCE:
            return False
    return True


def _convex_ccw(pts):
    """True when the closed polygon ``pts`` (k x 2) is convex and counter-clockwise."""
    e = np.roll(pts, -1, axis=0) - pts
    cross = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    return len(pts) >= 3 and bool(np.all(cross >= -1e-12)) and float(cross.sum()) > 0


class PlanarRaycaster:
    """Cast rays in the horizontal plane at a given height against the world's footprints.

    Back faces are skipped: a ray that meets a convex polygon the origin is outside of
    enters it through an edge that faces the origin, nearer than any edge facing away,
    so the edges facing away from the origin (about half of them) are left out of the
    ray-segment tests; exactly, because a polygon that may be entered nearer than the
    minimum range (closer than t_min), or contains the origin, keeps all its edges.
    """

    def __init__(self, world, use_kernel=True):
        self.footprints = footprints_2d(world)
        self._cache = {}
        self._kernel = _cast_kernel() if use_kernel else None

    def _geometry(self, z):
        key = round(z, 3)
        if key not in self._cache:
            starts, ends, centres, radii, poly, convex = [], [], [], [], [], []
            for fp in self.footprints:
                if not fp.zmin <= z <= fp.zmax:
                    continue
                if fp.kind == "circle":
                    centres.append(fp.centre)
                    radii.append(fp.radius)
                else:
                    pts = np.asarray(fp.points, dtype=float)
                    starts.append(pts)
                    ends.append(np.roll(pts, -1, axis=0))
                    poly.append(np.full(len(pts), len(convex)))
                    convex.append(_convex_ccw(pts))
            seg_p = np.concatenate(starts) if starts else np.zeros((0, 2))
            seg_e = (np.concatenate(ends) - seg_p) if ends else np.zeros((0, 2))
            seg_poly = np.concatenate(poly) if poly else np.zeros(0, np.intp)
            # reduceat offsets: the first segment of each polygon
            first = np.flatnonzero(np.r_[True, seg_poly[1:] != seg_poly[:-1]]) \
                if len(seg_poly) else np.zeros(0, np.intp)
            len2 = (seg_e * seg_e).sum(axis=1) if len(seg_e) else np.zeros(0)
            self._cache[key] = (seg_p, seg_e, np.asarray(centres, dtype=float).reshape(-1, 2),
                                np.asarray(radii, dtype=float), seg_poly, first,
                                np.asarray(convex, bool), np.where(len2 > 0, len2, 1.0))
        return self._cache[key]

    @staticmethod
    def _front_segments(wx, wy, ex, ey, seg_poly, first, convex, len2, t_min):
        """Mask of the segments to test: all but the back faces of the convex polygons
        the origin is outside of and farther than t_min from (w = segment start -
        origin, e = segment vector)."""
        front = ey * wx - ex * wy < 0.0          # the origin right of the edge: outside (CCW)
        u = np.clip(-(wx * ex + wy * ey) / len2, 0.0, 1.0)
        dx, dy = wx + u * ex, wy + u * ey
        dist2 = dx * dx + dy * dy                # origin to the segment, squared
        cull = (np.logical_or.reduceat(front, first) & convex
                & (np.minimum.reduceat(dist2, first) > t_min * t_min))
        return front | ~cull[seg_poly]

    def cast(self, origin, directions, t_min, t_max):
        """Distances [m] along unit ``directions`` (N x 2) from ``origin`` (x, y, z) to the
        first obstacle with t_min <= t <= t_max; inf where there is none."""
        ox, oy, oz = origin
        seg_p, seg_e, centres, radii, seg_poly, first, convex, len2 = self._geometry(oz)
        d = np.ascontiguousarray(directions, dtype=float)
        if len(seg_p):
            wx, wy = seg_p[:, 0] - ox, seg_p[:, 1] - oy            # (M,)
            ex, ey = seg_e[:, 0], seg_e[:, 1]
            keep = self._front_segments(wx, wy, ex, ey, seg_poly, first, convex, len2, t_min)
            wx, wy, ex, ey = wx[keep], wy[keep], ex[keep], ey[keep]
        else:
            wx = wy = ex = ey = np.zeros(0)
        cx, cy = centres[:, 0] - ox, centres[:, 1] - oy            # origin -> centre (C,)
        if self._kernel is not None:
            best = np.empty(len(d))
            segs = [np.ascontiguousarray(a) for a in (wx, wy, ex, ey)]
            circ = [np.ascontiguousarray(a) for a in (cx, cy, radii)]
            self._kernel(len(d), d.ctypes.data, len(segs[0]), *[a.ctypes.data for a in segs],
                         len(radii), *[a.ctypes.data for a in circ], float(t_min),
                         best.ctypes.data)
        else:
            best = _cast_numpy(d, wx, wy, ex, ey, cx, cy, radii, t_min)
        best[best > t_max] = np.inf
        return best


def _cast_numpy(d, wx, wy, ex, ey, cx, cy, radii, t_min):
    """The rays-by-shapes stage in numpy: least t >= t_min per ray, inf where none."""
    best = np.full(len(d), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        if len(wx):
            dx, dy = d[:, 0:1], d[:, 1:2]                              # (N, 1)
            denom = dx * ey - dy * ex                                  # (N, M)
            t = (wx * ey - wy * ex) / denom
            s = (wx * dy - wy * dx) / denom
            ok = (np.abs(denom) > 1e-12) & (s >= 0.0) & (s <= 1.0) & (t >= t_min)
            best = np.minimum(best, np.where(ok, t, np.inf).min(axis=1))
        if len(radii):
            b = d[:, 0:1] * cx + d[:, 1:2] * cy                        # (N, C)
            disc = b * b - (cx * cx + cy * cy - radii * radii)
            root = np.sqrt(disc)
            near, far = b - root, b + root
            t = np.where(near >= t_min, near, far)                     # from inside: the far side
            ok = (disc >= 0.0) & (t >= t_min)
            best = np.minimum(best, np.where(ok, t, np.inf).min(axis=1))
    return best


def _cast_kernel():
    """raycast2d_kernel.c's cast_rays (apf_explorer.ckernel), or None without a compiler."""
    p, i64 = ctypes.c_void_p, ctypes.c_int64
    return ckernel.load(KERNEL_SOURCE, "cast_rays", None,
                        [i64, p, i64, p, p, p, p, i64, p, p, p, ctypes.c_double, p])
