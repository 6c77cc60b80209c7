"""The world model: a static SDF world as plain dataclasses, rospy- and pybullet-free.

:class:`World` -> :class:`Model` -> :class:`Link` -> :class:`Shape`, read from a .world
file by :func:`apf_explorer.worlds.sdf_reader.load_world` and written back by
:func:`apf_explorer.worlds.sdf_writer.world_to_sdf`. :meth:`World.placed_shapes` gives
every shape with its world-frame pose, composed as model pose * link pose *
collision/visual pose (SDF 1.6 semantics, roll-pitch-yaw as extrinsic x-y-z rotations,
i.e. R = Rz(yaw) Ry(pitch) Rx(roll)).

The supported subset, the ignored elements and the marker convention are documented in
worlds/README.md; every problem in an input is a :class:`WorldError`, a one-line
``<file>:<line>: <element>: <reason>`` message.
"""
import math
import re
from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np

from apf_explorer.errors import UserError
from apf_explorer.geometry import quaternion_from_matrix

SUPPORTED_VERSIONS = ("1.4", "1.5", "1.6", "1.7")
APF_PREFIX = "apf"                  # namespace prefix of this package's custom elements
ARUCO_ELEMENT = APF_PREFIX + ":aruco"
MARKER_MODEL_PREFIX = "aruco_"      # a model named aruco_<id> is an ArUco marker
MARKER_MODEL = re.compile(r"aruco_([0-9]+)\Z")
DEFAULT_MARKER_SIZE = 0.09          # [m] printed marker side, black border included
DEFAULT_DICTIONARY = "DICT_ARUCO_ORIGINAL"
WALL_TEXTURE_SCRIPT = "apf/WallTexture"  # <material><script><name> of the generated texture
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tga", ".bmp")
DEFAULT_GRAVITY = (0.0, 0.0, -9.8)  # [m/s^2]
DEFAULT_RGBA = (0.7, 0.7, 0.7, 1.0)  # colour of a visual without <ambient>/<diffuse>
ZERO_POSE = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class WorldError(UserError):
    """A world file the loader refuses: ``<file>:<line>: <element>: <reason>``.

    Attributes file, line, element and reason hold the parts; line and element are None
    when the file itself is the problem (``<file>: no such world file``).
    """

    def __init__(self, file, line, element, reason):
        self.file, self.line, self.element, self.reason = file, line, element, reason
        if line is None:
            message = "%s: %s" % (file, reason)
        else:
            message = "%s:%d: %s: %s" % (file, line, element, reason)
        super().__init__(message)


@dataclass(frozen=True)
class ArucoSpec:
    """An ArUco marker: ``id`` of OpenCV dictionary ``dictionary``, printed ``size`` [m]."""
    id: int
    dictionary: str = DEFAULT_DICTIONARY
    size: float = DEFAULT_MARKER_SIZE
    line: int = 0


@dataclass(frozen=True)
class TextureSpec:
    """What to paint on a shape, and how the image is laid on each face of a box.

    kind 'wall': the generated wall texture, mapping 'tile' (repeats every ``tile_size``
    metres, anchored in the world frame so collinear walls continue seamlessly); kind
    'file': the image at ``path``, mapping 'stretch' (the whole image on every face, upright);
    kind 'aruco': the plate of ``aruco``, mapping 'front' (the whole image on the local +x
    face seen from the front, the other faces white).
    """
    kind: str
    mapping: str
    path: Optional[str] = None
    tile_size: Optional[float] = None
    aruco: Optional[ArucoSpec] = None


Pose = Tuple[float, float, float, float, float, float]  # x y z [m], roll pitch yaw [rad]


@dataclass(frozen=True)
class Shape:
    """One <collision> (collision=True) or <visual> (visual=True) of a link.

    kind 'box' (size = x y z), 'cylinder' (radius, length along local z), 'sphere'
    (radius) or 'plane' (normal, size = x y); pose in the link frame; rgba in 0..1.
    """
    name: str
    kind: str
    pose: Pose
    collision: bool
    visual: bool
    size: Optional[Tuple[float, ...]] = None
    radius: Optional[float] = None
    length: Optional[float] = None
    normal: Optional[Tuple[float, float, float]] = None
    rgba: Tuple[float, float, float, float] = DEFAULT_RGBA
    texture: Optional[TextureSpec] = None
    line: int = 0


@dataclass(frozen=True)
class Link:
    """A <link>: its pose in the model frame and its shapes."""
    name: str
    pose: Pose
    shapes: List[Shape]
    line: int = 0


@dataclass(frozen=True)
class PlacedShape:
    """A shape with its world-frame pose: ``matrix`` is the 4x4 world_T_shape."""
    model: "Model"
    link: Link
    shape: Shape
    matrix: np.ndarray

    @property
    def position(self):
        """(x, y, z) [m] of the shape origin in the world frame."""
        return tuple(float(v) for v in self.matrix[:3, 3])

    @property
    def rotation(self):
        """3x3 rotation world_R_shape."""
        return self.matrix[:3, :3]

    @property
    def quaternion(self):
        """(x, y, z, w) orientation of the shape in the world frame."""
        return quaternion_from_matrix(self.matrix[:3, :3])


@dataclass(frozen=True)
class Model:
    """A static <model>; ``aruco`` is set for marker models (see worlds/README.md)."""
    name: str
    pose: Pose
    static: bool
    links: List[Link]
    aruco: Optional[ArucoSpec] = None
    line: int = 0

    def placed_shapes(self):
        """Yield a PlacedShape for every shape of every link."""
        model_t = pose_matrix(self.pose)
        for link in self.links:
            link_t = model_t @ pose_matrix(link.pose)
            for shape in link.shapes:
                yield PlacedShape(self, link, shape, link_t @ pose_matrix(shape.pose))


@dataclass(frozen=True)
class World:
    """A loaded world file: ``path`` as given, SDF ``version``, world ``name``."""
    path: str
    name: str
    gravity: Tuple[float, float, float]
    models: List[Model]
    version: str = "1.6"

    def placed_shapes(self):
        """Yield a PlacedShape for every shape of every model."""
        for model in self.models:
            yield from model.placed_shapes()

    def model(self, name):
        """The model called ``name``; KeyError if there is none."""
        for model in self.models:
            if model.name == name:
                return model
        raise KeyError(name)


def rotation_rpy(roll, pitch, yaw):
    """3x3 rotation of SDF roll-pitch-yaw: Rz(yaw) @ Ry(pitch) @ Rx(roll)."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr]])


def pose_matrix(pose):
    """4x4 homogeneous transform of a 6-number pose (x y z roll pitch yaw)."""
    matrix = np.eye(4)
    matrix[:3, :3] = rotation_rpy(*pose[3:])
    matrix[:3, 3] = pose[:3]
    return matrix


def rotation_between(a, b):
    """3x3 rotation turning unit vector a onto unit vector b (the shortest such rotation)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    axis, cos = np.cross(a, b), float(np.dot(a, b))
    if np.linalg.norm(axis) < 1e-12:
        if cos > 0.0:
            return np.eye(3)
        other = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        axis = np.cross(a, other)
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)   # half turn about axis
    skew = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + skew + skew @ skew / (1.0 + cos)
