"""Maps of rooms.world made for the unit tests: the mission's map geometry (mapping.yaml),
the perfect lidar map of a world's footprints (:func:`lidar_map`) and footprints moved
rigidly (:func:`moved`)."""
import dataclasses
import math

import numpy as np

from apf_explorer.mapping.grid import rasterize_footprints

RES, ORIGIN, SIZE = 0.05, (-12.0, -12.0, 0.0), 480     # the mission's map (mapping.yaml)


def moved(footprints, dx=0.0, dy=0.0, turn_deg=0.0):
    """The footprints turned about the world origin by ``turn_deg``, then shifted."""
    c, s = math.cos(math.radians(turn_deg)), math.sin(math.radians(turn_deg))

    def tf(x, y):
        return (c * x - s * y + dx, s * x + c * y + dy)
    return [dataclasses.replace(fp, points=tuple(tf(*p) for p in fp.points),
                                centre=tf(*fp.centre)) for fp in footprints]


def lidar_map(footprints):
    """The map a perfect lidar mapper makes of ``footprints``: the obstacle cells on the
    surface (a 4-neighbour outside) occupied, the obstacles' inside unknown, the rest
    free."""
    inside = rasterize_footprints(footprints, ORIGIN[0], ORIGIN[1], RES, SIZE, SIZE)
    outside = ~inside
    edge = np.zeros_like(inside)
    edge[1:] |= outside[:-1]
    edge[:-1] |= outside[1:]
    edge[:, 1:] |= outside[:, :-1]
    edge[:, :-1] |= outside[:, 1:]
    return np.where(inside & edge, 100, np.where(inside, -1, 0)).astype(np.int8)
