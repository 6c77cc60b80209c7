"""rviz primitives of a world's visuals, rospy-free: :func:`marker_primitives` describes
each visual of an :class:`~apf_explorer.worlds.model.World` as a plain dict that the
simulator node turns into a visualization_msgs/Marker.
"""
import numpy as np

from apf_explorer.worlds.derived import aruco_markers

MARKER_INK_RGBA = (0.0, 0.0, 0.0, 1.0)   # the printed marker drawn on its plate in rviz
MARKER_INK_THICKNESS = 0.001             # [m]
LABEL_OFFSET = 0.6                       # [m] a marker's label in front of its plate


def _vector(values):
    return tuple(float(v) for v in values)


def _primitive(ns, kind, position, quaternion, scale, rgba, text=None):
    return {"ns": ns, "kind": kind, "position": _vector(position),
            "quaternion": tuple(quaternion), "scale": _vector(scale),
            "rgba": tuple(rgba), "text": text}


def _extent(shape):
    """Bounding size (x, y, z) [m] of a box, cylinder or sphere in its own frame."""
    if shape.kind == "box":
        return shape.size
    diameter = 2.0 * shape.radius
    return (diameter, diameter, shape.length if shape.kind == "cylinder" else diameter)


def marker_primitives(world):
    """rviz-ready descriptions of the visuals (planes left out: the map is drawn there).

    Each is a dict: ns (model name), id (unique int), kind ('cube', 'cylinder' or
    'sphere'), position (x, y, z) [m], quaternion (x, y, z, w), scale (x, y, z) [m]: full
    sizes as visualization_msgs/Marker wants them, rgba (0..1), text (None; for the plate
    of an ArUco marker 'ArUco <id>', e.g. 'ArUco 582', to show as a label, with
    label_position (x, y, z) [m]: in front of the plate, off the wall). A marker's plate
    is followed by a black square of its printed size on the plate's front face.
    """
    items = []
    markers = {m.model: m for m in aruco_markers(world)}
    for placed in world.placed_shapes():
        shape, ns = placed.shape, placed.model.name
        if not shape.visual or shape.kind == "plane":
            continue
        marker = markers.get(ns)
        items.append(_primitive(ns, "cube" if shape.kind == "box" else shape.kind,
                                placed.position, placed.quaternion, _extent(shape),
                                shape.rgba,
                                text=None if marker is None else "ArUco %d" % marker.id))
        if marker is not None:
            items[-1]["label_position"] = tuple(
                float(v) for v in np.array(marker.position)
                + np.array(marker.normal) * LABEL_OFFSET + np.array([0.0, 0.0, 0.3]))
            ink = np.array(marker.position) + np.array(marker.normal) * MARKER_INK_THICKNESS / 2
            items.append(_primitive(ns, "cube", ink, marker.quaternion,
                                    (MARKER_INK_THICKNESS, marker.size, marker.size),
                                    MARKER_INK_RGBA))
    for index, item in enumerate(items):
        item["id"] = index
    return items
