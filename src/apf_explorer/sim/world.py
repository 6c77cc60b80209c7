"""Build a loaded SDF :class:`~apf_explorer.worlds.model.World` into a PyBullet client.

rospy-free. Every model becomes static (mass 0) PyBullet bodies: a link's <visual> and
<collision> with the same geometry and pose share one body, any other shape gets its own.
Boxes, cylinders and spheres map to PyBullet's primitives; a plane becomes a thin box
(``GROUND_THICKNESS``) whose top face is the plane, because an EGL renderer crashes on
GEOM_PLANE. A collision without a visual gets a fully transparent visual: PyBullet would
otherwise draw the collision shape.

Texture orientation
    PyBullet's GEOM_BOX visual has degenerate texture coordinates (each face shows a single
    texel colour), so a textured box is drawn instead as an OBJ mesh with explicit UVs,
    written once into ``cache_dir`` (named by a hash of its contents). OBJ's convention is
    followed: v = 0 at the bottom row of the image, v = 1 at the top. On every face the
    image is upright (its top towards +z on the side faces, +y on the top and bottom faces)
    and not mirrored when the face is seen from outside; both ER_TINY_RENDERER and the EGL
    (OpenGL) renderer honour these UVs identically and repeat the image outside 0..1.
    The marker plate ('front' mapping) shows the plate image on its local +x face, with
    the image's right edge towards local +y; its other faces sample the white margin. The
    wall texture ('tile' mapping) is anchored in the world frame, so collinear and
    overlapping walls show the same texture where they meet.

Generated images (wall tile, marker plates) are PNG files in ``cache_dir`` too, so a
rebuild only loads files.
"""
import hashlib
import os
import tempfile
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import cv2
import numpy as np
import pybullet

from apf_explorer.errors import UserError
from apf_explorer.geometry import quaternion_from_matrix
from apf_explorer.worlds import textures
from apf_explorer.worlds.model import World, rotation_between

GROUND_THICKNESS = 0.1   # [m] of the box that stands in for a plane, below the plane
CACHE_VERSION = 1        # bump when a generated mesh or image changes meaning
WHITE = (1.0, 1.0, 1.0)
INVISIBLE = (1.0, 1.0, 1.0, 0.0)   # colour of the stand-in visual of a collision-only shape

# Faces of a box as (normal, right, up) unit axes in the box frame, seen from outside:
# 0..3 the sides +x, -x, +y, -y, 4 the top, 5 the bottom (sim/raycam.py uses this order).
FACES = (
    ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
    ((-1, 0, 0), (0, -1, 0), (0, 0, 1)),
    ((0, 1, 0), (-1, 0, 0), (0, 0, 1)),
    ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
    ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    ((0, 0, -1), (-1, 0, 0), (0, 1, 0)),
)
_FRONT = 0                             # index in FACES of the local +x face
MARGIN_UV = (0.01, 0.99)               # a point in the white top-left margin of a plate image


@dataclass
class BuiltWorld:
    """The PyBullet bodies of a world.

    body_ids: every body, in file order; ground_id: the body of the first plane (None if
    the world has none); marker_bodies: ArUco id -> body of its plate; model_bodies:
    model name -> its bodies; body_models: body -> model name.
    """
    world: World
    client_id: int
    body_ids: List[int] = field(default_factory=list)
    ground_id: Optional[int] = None
    marker_bodies: Dict[int, int] = field(default_factory=dict)
    model_bodies: Dict[str, List[int]] = field(default_factory=dict)
    body_models: Dict[int, str] = field(default_factory=dict)


@dataclass
class _Solid:
    """PyBullet-ready geometry: kind 'box' | 'cylinder' | 'sphere' and a world pose."""
    kind: str
    half_extents: Optional[np.ndarray]
    radius: Optional[float]
    length: Optional[float]
    matrix: np.ndarray


def _solid(placed):
    """The primitive that stands for a placed shape; a plane becomes a thin box below it."""
    shape = placed.shape
    if shape.kind == "plane":
        offset = np.eye(4)
        offset[:3, :3] = rotation_between((0.0, 0.0, 1.0), shape.normal)
        offset[:3, 3] = -np.asarray(shape.normal) * GROUND_THICKNESS / 2.0
        half = np.array([shape.size[0], shape.size[1], GROUND_THICKNESS]) / 2.0
        return _Solid("box", half, None, None, placed.matrix @ offset)
    half = np.asarray(shape.size) / 2.0 if shape.kind == "box" else None
    return _Solid(shape.kind, half, shape.radius, shape.length, placed.matrix)


def _same_geometry(a, b):
    return (a.shape.kind == b.shape.kind and a.shape.size == b.shape.size
            and a.shape.radius == b.shape.radius and a.shape.length == b.shape.length
            and a.shape.normal == b.shape.normal and np.allclose(a.matrix, b.matrix))


def _bodies_of(shapes):
    """Pair each visual with an unpaired collision of identical geometry and pose.

    Returns a list of (visual PlacedShape or None, collision PlacedShape or None).
    """
    collisions = [p for p in shapes if p.shape.collision]
    pairs = []
    for visual in (p for p in shapes if p.shape.visual):
        match = next((c for c in collisions if _same_geometry(visual, c)), None)
        if match is not None:
            collisions.remove(match)
        pairs.append((visual, match))
    return pairs + [(None, c) for c in collisions]


def box_mesh_obj(half_extents, mapping, matrix=None, tile_size=None):
    """OBJ text of a box with per-face texture coordinates.

    mapping 'stretch': the whole image on every face; 'front': the whole image on the
    +x face, the white margin elsewhere; 'tile': the image repeats every tile_size metres,
    anchored in the world frame given by ``matrix`` (4x4 world_T_box).
    """
    half = np.asarray(half_extents, dtype=float)
    lines = ["# apf_explorer box mesh: per-face UVs, v = 0 at the image's bottom row"]
    uvs = []
    for index, (normal, right, up) in enumerate(FACES):
        normal, right, up = (np.array(a, dtype=float) for a in (normal, right, up))
        centre = normal * half
        r, u = right * half, up * half
        corners = (centre - r - u, centre + r - u, centre + r + u, centre - r + u)
        lines += ["v %.6f %.6f %.6f" % tuple(c) for c in corners]
        if mapping == "tile":
            rotation, origin = matrix[:3, :3], matrix[:3, 3]
            world_right, world_up = rotation @ right, rotation @ up
            uvs += [(np.dot(rotation @ c + origin, world_right) / tile_size,
                     np.dot(rotation @ c + origin, world_up) / tile_size) for c in corners]
        elif mapping == "stretch" or (mapping == "front" and index == _FRONT):
            uvs += [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
        elif mapping == "front":
            uvs += [MARGIN_UV] * 4
        else:
            raise ValueError("unknown texture mapping %r" % mapping)
    lines += ["vt %.6f %.6f" % uv for uv in uvs]
    lines += ["vn %d %d %d" % normal for normal, _, _ in FACES]
    for face in range(len(FACES)):
        a, b, c, d = (4 * face + k + 1 for k in range(4))
        n = face + 1
        lines.append("f %d/%d/%d %d/%d/%d %d/%d/%d" % (a, a, n, b, b, n, c, c, n))
        lines.append("f %d/%d/%d %d/%d/%d %d/%d/%d" % (a, a, n, c, c, n, d, d, n))
    return "\n".join(lines) + "\n"


def _write_once(path, text):
    """Write ``text`` to ``path`` unless it is there already (atomically)."""
    if not os.path.exists(path):
        tmp = "%s.%d.tmp" % (path, os.getpid())
        with open(tmp, "w") as out:
            out.write(text)
        os.replace(tmp, path)
    return path


def _digest(text, length=16):
    return hashlib.sha1(text.encode()).hexdigest()[:length]


def _cached_mesh(cache_dir, text, image):
    """Path of a mesh file for OBJ ``text`` that will carry the texture ``image``.

    The OpenGL renderer instances meshes loaded from the same file, and the instances
    then share one texture: so the file name depends on the image as well.
    """
    text = "# texture: %s\n%s" % (os.path.basename(image), text)
    return _write_once(os.path.join(cache_dir, "box_%s.obj" % _digest(text)), text)


def _aligned_copy(cache_dir, path):
    """``path``, or a copy resized to a width that is a multiple of 4 pixels.

    OpenGL uploads RGB rows with 4-byte alignment; other widths shear the image in the
    EGL renderer.
    """
    image = cv2.imread(path, cv2.IMREAD_COLOR)
    if image is None:
        raise UserError("%s: cannot read this image" % path)
    height, width = image.shape[:2]
    if width % 4 == 0:
        return path
    stat = os.stat(path)
    name = "image_%s.png" % _digest(repr((path, stat.st_size, stat.st_mtime_ns)))
    copy = os.path.join(cache_dir, name)
    if not os.path.exists(copy):
        resized = cv2.resize(image, (width + (-width) % 4, height),
                             interpolation=cv2.INTER_LINEAR)
        textures.write_png(copy, cv2.cvtColor(resized, cv2.COLOR_BGR2RGB))
    return copy


def _texture_image(cache_dir, spec, solid):
    """Path of the image for texture ``spec`` on ``solid``, generating it if needed."""
    if spec.kind == "file":
        return _aligned_copy(cache_dir, spec.path)
    if spec.kind == "wall":
        name = "wall_v%d_%d_%d.png" % (CACHE_VERSION, textures.WALL_TEXTURE_PX,
                                       textures.WALL_SEED)
        make = textures.wall_texture
    else:
        aruco = spec.aruco
        plate = (2.0 * solid.half_extents[1], 2.0 * solid.half_extents[2])  # seen from +x
        key = repr((CACHE_VERSION, aruco.dictionary, aruco.id, aruco.size, plate,
                    textures.PLATE_TEXTURE_PX))
        name = "aruco_%d_%s.png" % (aruco.id, _digest(key, 12))

        def make():
            return textures.marker_plate_texture(aruco.dictionary, aruco.id, aruco.size, plate)
    path = os.path.join(cache_dir, name)
    if not os.path.exists(path):
        textures.write_png(path, make())
    return path


class _Builder:
    """Creates the bodies of one world in one client, loading each texture once."""

    def __init__(self, client_id, cache_dir):
        self.client, self.cache_dir = client_id, cache_dir
        self.texture_ids = {}

    def collision(self, solid):
        kwargs = self.geometry(solid)
        if solid.kind == "cylinder":
            kwargs["height"] = kwargs.pop("length")
        return pybullet.createCollisionShape(physicsClientId=self.client, **kwargs)

    def visual(self, solid, shape):
        """(visual shape index, texture id or None) for a visual shape."""
        if shape.texture is None:
            return pybullet.createVisualShape(rgbaColor=shape.rgba, physicsClientId=self.client,
                                              **self.geometry(solid)), None
        spec = shape.texture
        image = _texture_image(self.cache_dir, spec, solid)
        obj = box_mesh_obj(solid.half_extents, spec.mapping, solid.matrix, spec.tile_size)
        index = pybullet.createVisualShape(pybullet.GEOM_MESH,
                                           fileName=_cached_mesh(self.cache_dir, obj, image),
                                           rgbaColor=WHITE + (shape.rgba[3],),
                                           physicsClientId=self.client)
        return index, self.texture(image)

    def texture(self, path):
        if path not in self.texture_ids:
            texture_id = pybullet.loadTexture(path, physicsClientId=self.client)
            if texture_id < 0:
                raise RuntimeError("pybullet could not load texture %s" % path)
            self.texture_ids[path] = texture_id
        return self.texture_ids[path]

    @staticmethod
    def geometry(solid):
        if solid.kind == "box":
            return dict(shapeType=pybullet.GEOM_BOX, halfExtents=solid.half_extents.tolist())
        if solid.kind == "cylinder":
            return dict(shapeType=pybullet.GEOM_CYLINDER, radius=solid.radius,
                        length=solid.length)
        return dict(shapeType=pybullet.GEOM_SPHERE, radius=solid.radius)

    def body(self, visual, collision):
        """One static body for a (visual, collision) pair of PlacedShapes."""
        solid = _solid(visual if visual is not None else collision)
        if visual is not None:
            visual_index, texture_id = self.visual(solid, visual.shape)
        else:   # without a visual shape PyBullet would draw the collision shape
            visual_index, texture_id = pybullet.createVisualShape(
                rgbaColor=INVISIBLE, physicsClientId=self.client, **self.geometry(solid)), None
        collision_index = self.collision(solid) if collision is not None else -1
        body = pybullet.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=collision_index,
            baseVisualShapeIndex=visual_index, basePosition=solid.matrix[:3, 3].tolist(),
            baseOrientation=quaternion_from_matrix(solid.matrix[:3, :3]),
            physicsClientId=self.client)
        if texture_id is not None:
            pybullet.changeVisualShape(body, -1, textureUniqueId=texture_id,
                                       physicsClientId=self.client)
        return body


def default_cache_dir():
    """Per-user cache of generated meshes and textures, under the system temp directory."""
    return os.path.join(tempfile.gettempdir(), "apf_explorer-%d" % os.getuid(), "world")


def build_world(client_id, world, cache_dir=None):
    """Create the static bodies of ``world`` in PyBullet client ``client_id``.

    cache_dir holds generated meshes and textures (created if missing; safe to share
    between processes; None: :func:`default_cache_dir`). Returns a :class:`BuiltWorld`.
    """
    cache_dir = cache_dir or default_cache_dir()
    os.makedirs(cache_dir, exist_ok=True)
    builder = _Builder(client_id, cache_dir)
    built = BuiltWorld(world, client_id)
    for model in world.models:
        bodies = built.model_bodies.setdefault(model.name, [])
        placed = list(model.placed_shapes())
        for link in model.links:
            for visual, collision in _bodies_of([p for p in placed if p.link is link]):
                body = builder.body(visual, collision)
                bodies.append(body)
                built.body_ids.append(body)
                built.body_models[body] = model.name
                shape = (visual or collision).shape
                if shape.kind == "plane" and built.ground_id is None:
                    built.ground_id = body
                if model.aruco is not None and visual is not None:
                    built.marker_bodies[model.aruco.id] = body
    return built

