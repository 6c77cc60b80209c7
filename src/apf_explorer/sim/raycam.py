"""The camera's default renderer: PyBullet's TinyRenderer picture of a world of upright
boxes and cylinders, drawn by casting one horizontal ray per image column (numpy only).

What it models
    The world as sim/world.py builds it into PyBullet (a plane is a box GROUND_THICKNESS
    thick below it; FACES fixes each face's texture orientation; a marker plate's other
    faces sample MARGIN_UV), seen by a ``sensors.CameraModel`` through the published
    camera_info, as ER_TINY_RENDERER draws it when this package calls getCameraImage (no
    light arguments, no shadows): ambient, diffuse and specular terms from
    LIGHT_DIRECTION computed in float32 as its C++ does (:func:`shade`), nearest-texel
    texture lookup repeating outside 0..1 (``texture_filter='nearest'``;
    'trilinear' and 'anisotropic' filter instead, see below), a white background and NaN depth where
    nothing is drawn, depth in metres along the optical axis. ``pybullet_principal_point``
    reproduces the raw getCameraImage's half-pixel offset instead (see sim/renderer.py).

Method
    Every visible shape is a vertical prism: a box's four sides, or a circle, between
    its bottom and top heights. Per image column one ray in the horizontal plane gives
    each shape's entry and exit depth (Cyrus-Beck against the box's sides, the quadratic
    for circles; shapes outside the view wedge are culled first). In that column the
    shape then covers one run of rows for its front face (at the entry depth) and one
    for its top face when it is below the eye (bottom face when above), because a row's
    height on a face is linear in 1 / depth. Runs are painted nearest first (the ground
    behind everything). A flat face has one normal, so each texture is shaded once per
    face orientation into an atlas at build time, and a pixel is one index computation
    and one gather; cylinder sides and caps are shaded per pixel, with the normal
    pointing from the cylinder's centre as PyBullet's cylinder mesh's vertex normals do.

Texture filtering (``texture_filter='trilinear'``)
    A filtering renderer (Gazebo's OGRE, any OpenGL one) samples a minified texture from
    mip levels; TinyRenderer does not (bullet3 examples/TinyRenderer/model.cpp,
    Model::diffuse: one texel). Each textured vertical face gets a mip chain at build
    time (each level half the previous, area-averaged, shaded as level 0). Per piece (a
    face in one column) the level is OpenGL's lambda = log2(rho), rho the larger of the
    column's and the row's footprint in level-0 texels (the column's from the hit point's
    derivative on the face's plane; the row's v1 / fy); then per pixel bilinear on the two
    levels around lambda, blended (GL_LINEAR_MIPMAP_LINEAR), repeating across the face.
    Wall tiles (most of the image, low contrast) use bilinear on the nearest level only
    (GL_LINEAR_MIPMAP_NEAREST: half the taps). Not filtered: textured top faces (drawn
    pixel by pixel, see below) and shape edges (one sample per pixel: no antialiasing).
    Against TinyRenderer supersampled 8 x 8 and area-averaged, trilinear is nearer than
    nearest head-on beyond 1 m, about as near off axis, where the isotropic level blurs
    along the rows (test/unit/test_texture_filter.py). Extra CPU per frame:
    bench/camera_cost.

Anisotropic filtering (``texture_filter='anisotropic'``)
    Seen obliquely, a pixel's footprint on a vertical face is long across the face and
    short along it; a filtering GPU takes several samples along the long side
    (GL_EXT_texture_filter_anisotropic) instead of one level of the long side's size.
    Here the footprint is an axis-aligned rectangle in texture space (the faces are
    vertical, the camera level), so rip maps give that average exactly: each textured
    vertical face gets levels reduced 2^ju times across and 2^jv times along
    (:meth:`_Atlas.ripmaps`), the level pair from the two sides of the footprint
    (ratio at most MAX_ANISOTROPY), blended between the long side's two neighbouring
    levels (:meth:`RayCamera._rip_levels`). The same two bilinear taps per pixel as
    trilinear, so the same cost per frame; a larger atlas (about four times each
    texture). Against the area-averaged reference it is the nearest of the three,
    head-on as trilinear and off axis well below both (test_texture_filter).

Limits
    - Cylinders are exact circles; PyBullet's are prisms of flat facets (vertices about
      33 degrees apart, measured): on a cylinder of radius 0.5 m seen from 1.5 m, depth
      differs by up to 5 cm in the middle of a facet (8 cm seen off-centre), and in the
      few image columns of its silhouette one renderer sees the cylinder where the other
      sees what is behind (4 columns in test_raycam's view); the foot's outline differs
      by a row.
    - Pitch is approximated and roll ignored: ``render_view`` takes heading and pitch
      from eye -> target and draws the level image with the horizon row moved by
      fy tan(pitch). That is exact on the optical axis; elsewhere vertical edges stay
      parallel where a pitched camera sees them converge, and depth is off by about
      tan(pitch) tan(vfov / 2) relative: 0.42 % measured at 0.01 rad, 2 % at 0.05 rad,
      marker corners within 1 px at 0.01 rad. The simulated robot pitched by at most
      0.0073 rad on flat ground under step wheel commands of 8 rad/s (measured).
    - Worlds it cannot draw (:func:`unsupported` names the model and the reason, and
      the simulator then uses PyBullet's renderer, saying so in its log): shapes whose
      horizontal cross-section is not the same at every height, i.e. spheres and boxes
      or cylinders that are not upright; a plane that does not face straight up, or a
      second visual plane (the one ground is painted behind everything else); textured
      cylinders (PyBullet's cylinder mesh texture coordinates are not modelled).

Cost, measured here (Intel Xeon, 2 cores, while other simulations ran: load average 2.4
to 9, which inflates CPU times): CPU time of a 640 x 480 frame over 40 random poses in
worlds/rooms.world at the camera's height (80 frames), median 6 to 7.5 ms, 90th
percentile 10 to 12 ms, worst 13 to 16 ms; PyBullet's TinyRenderer on the same poses at
the same time, median 124 to 133 ms, 90th percentile 160 to 175 ms: about 18 times
more. Building the renderer for rooms.world: 0.17 s of CPU, the procedural textures
made once per process (4.4 s when every wall face made its own wall texture).
The per-pixel stage (depth, texel index and gather per pixel of each run) runs in a
small C kernel (raycam_kernel.c, built on first use by apf_explorer.ckernel; the same
bits as the numpy version, which runs without a compiler): idle machine, 40 random
poses in rooms.world, 5.3-6.2 ms per frame against 6.8-7.9 ms in numpy.
"""
import ctypes
import functools
import math
import os

import cv2
import numpy as np

from apf_explorer import ckernel
from apf_explorer.sim.world import FACES, GROUND_THICKNESS, MARGIN_UV
from apf_explorer.worlds import textures

# ---- PyBullet's TinyRenderer (bullet3 examples/TinyRenderer, PyBullet 3.2.7) as this
# package calls it: getCameraImage without light arguments, no shadows
LIGHT_DIRECTION = np.array([-50.0, 30.0, 100.0]) / np.linalg.norm([-50.0, 30.0, 100.0])
AMBIENT = 0.6            # ambient coefficient
DIFFUSE = 0.35           # diffuse coefficient
SPECULAR = 0.05          # specular coefficient
SHININESS = 2.0          # specular exponent (fitted: the floor and the cylinders match)
BACKGROUND = 255         # clear colour (white) where nothing is drawn
UPRIGHT_TOLERANCE = 1e-6
GROUND_KEY = 1e6         # [m] sort key offset: the ground is drawn behind everything else

# sim/world.py's geometry, which this camera must draw as PyBullet does: a plane is a box
# of GROUND_THICKNESS below it; FACES (normal, right, up per face: 0..3 the sides +x, -x,
# +y, -y, 4 the top, 5 the bottom) fixes each face's texture orientation; a marker plate's
# faces other than +x sample its image at MARGIN_UV.
TOP, BOTTOM = 4, 5
N_FACES = len(FACES)
FRONT, UPPER, LOWER = 0, 1, 2    # piece kinds: a vertical face, a top or a bottom face
# texture sampling: TinyRenderer's nearest texel, trilinear (mip-mapped bilinear, as
# OpenGL's GL_LINEAR_MIPMAP_LINEAR and OGRE's TFO_TRILINEAR) or anisotropic (rip-mapped
# bilinear, the footprint's own shape)
TEXTURE_FILTERS = ("nearest", "trilinear", "anisotropic")
#: the anisotropic filter's largest ratio of the footprint's two sides, as the usual
#: hardware limit (GL_MAX_TEXTURE_MAX_ANISOTROPY 16): beyond it the shorter side grows
MAX_ANISOTROPY = 16.0
MAX_MIP_LEVELS = 16              # 2^15 texels: more than any texture here
FILTER_INTS, FILTER_FLOATS = 10, 8   # per-piece record of the filtered kernel (see _filters)


def unsupported(world):
    """Why the ray-cast camera cannot render ``world`` (a short reason), or None."""
    planes = 0
    for placed in world.placed_shapes():
        shape = placed.shape
        if not shape.visual or shape.rgba[3] == 0.0:
            continue
        name = placed.model.name
        if shape.kind == "plane":
            normal = placed.rotation @ np.asarray(shape.normal, dtype=float)
            if abs(normal[2] - 1.0) > UPRIGHT_TOLERANCE:
                return "model %s: a plane that does not face straight up" % name
            planes += 1
            if planes > 1:
                return "more than one visual plane"
        elif shape.kind in ("box", "cylinder"):
            if abs(placed.rotation[2, 2] - 1.0) > UPRIGHT_TOLERANCE:
                return "model %s: a %s that is not upright" % (name, shape.kind)
            if shape.kind == "cylinder" and shape.texture is not None:
                return "model %s: a textured cylinder" % name
        else:
            return "model %s: a %s" % (name, shape.kind)
    return None


def shade(normals, colour):
    """TinyRenderer's fragment value for unit ``normals`` (..., 3) and base colour values
    ``colour`` (broadcasting against normals[..., 0]), computed in float32 as its C++."""
    n = np.asarray(normals, dtype=np.float32)
    light = LIGHT_DIRECTION.astype(np.float32)
    ndotl = n @ light
    diffuse = np.maximum(ndotl, np.float32(0.0))
    refl_z = np.maximum(np.float32(2.0) * ndotl * n[..., 2] - light[2], np.float32(0.0))
    specular = refl_z * refl_z if SHININESS == 2.0 else np.power(refl_z, np.float32(SHININESS))
    c = np.asarray(colour, dtype=np.float32)
    value = np.float32(AMBIENT) * c + (np.float32(DIFFUSE) * diffuse
                                       + np.float32(SPECULAR) * specular) * c
    return np.minimum(value.astype(np.int32), 255)


def colour_byte(value):
    """A 0..1 colour component as TinyRenderer multiplies it into white (truncated)."""
    return int(np.float32(255.0) * np.float32(value))


@functools.lru_cache(maxsize=None)
def _wall_image():
    """textures.wall_texture() (a 512 x 512 FFT, ~40 ms): made once per process, read-only.
    It is grey, so it serves grey and colour atlases alike."""
    image = textures.wall_texture()
    image.flags.writeable = False
    return image


@functools.lru_cache(maxsize=None)
def _plate_image(dictionary, marker_id, marker_size, plate):
    """A marker plate's image (textures.marker_plate_texture), made once per process."""
    image = textures.marker_plate_texture(dictionary, marker_id, marker_size, plate)
    image.flags.writeable = False
    return image


def _image(path):
    """An image file as sim/world.py hands it to PyBullet (width made a multiple of 4),
    read once per process and file version (read-only)."""
    try:
        stat = os.stat(path)
    except OSError:
        raise ValueError("%s: cannot read this image" % path) from None
    return _image_file(path, stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=32)
def _image_file(path, _mtime_ns, _size):
    image = cv2.imread(path, cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError("%s: cannot read this image" % path)
    height, width = image.shape[:2]
    if width % 4:
        image = cv2.resize(image, (width + (-width) % 4, height), interpolation=cv2.INTER_LINEAR)
    image = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    image.flags.writeable = False
    return image


class _Atlas:
    """Every texture, shaded once per face orientation, in one flat array.

    An entry is stored upside down (row index = TinyRenderer's texel v) and repeated
    ``reps`` times vertically, so that a vertical face never wraps per pixel.
    """

    def __init__(self, channels):
        self.channels = channels
        self.parts, self.size = [], 0
        self.entries = {}
        self.chains = {}
        self.rips = {}

    def add(self, key, image, shade_normal, reps):
        """(offset, width, height) of ``image`` (H x W x 3 uint8) shaded for the normal."""
        full = (key, tuple(np.round(shade_normal, 9)))
        if full in self.entries and self.entries[full][3] >= reps:
            return self.entries[full][:3]
        shaded = shade(np.broadcast_to(shade_normal, (256, 3)), np.arange(256)).astype(np.uint8)
        img = shaded[image]
        if self.channels == 1:
            img = img[:, :, :1]
        data = np.ascontiguousarray(np.tile(img[::-1], (reps, 1, 1)))
        entry = (self.size, img.shape[1], img.shape[0], reps)
        self.parts.append(data.reshape(-1, self.channels))
        self.size += data.shape[0] * data.shape[1]
        self.entries[full] = entry
        return entry[:3]

    def mips(self, key, image, shade_normal, reps):
        """The mip chain of ``image`` shaded for the normal: [(offset, width, height), ...],
        level 0 the entry :meth:`add` makes, each next level half the previous one's size
        (rounded down, at least 1) by area averaging (a 2 x 2 box, as glGenerateMipmap),
        down to 1 x 1; every level repeated ``reps`` times vertically as level 0."""
        full = (key, tuple(np.round(shade_normal, 9)))
        if full in self.chains and self.chains[full][0] >= reps:
            return self.chains[full][1]
        chain = [self.add(key, image, shade_normal, reps)]
        img = self._shaded(image, shade_normal)
        while img.shape[0] > 1 or img.shape[1] > 1:
            size = (max(1, img.shape[1] // 2), max(1, img.shape[0] // 2))
            img = cv2.resize(img, size, interpolation=cv2.INTER_AREA).reshape(
                size[1], size[0], self.channels)
            chain.append(self._store(img, reps))
        self.chains[full] = (reps, chain)
        return chain

    def ripmaps(self, key, image, shade_normal, reps):
        """The rip-map table of ``image`` shaded for the normal: ``table[ju][jv]`` =
        (offset, width, height) of the image area-averaged (cv2.INTER_AREA) to width
        W / 2^ju and height H / 2^jv (rounded down, at least 1), ju, jv from 0 (the
        entry :meth:`add` makes) down to one texel; every level repeated ``reps`` times
        vertically as level 0. The diagonal is a mip chain; off it, a level is reduced
        along one axis more than along the other, as a footprint seen obliquely is."""
        full = (key, tuple(np.round(shade_normal, 9)))
        if full in self.rips and self.rips[full][0] >= reps:
            return self.rips[full][1]
        img = self._shaded(image, shade_normal)
        height, width = img.shape[:2]
        widths = [max(1, width >> j) for j in range(width.bit_length())]
        heights = [max(1, height >> j) for j in range(height.bit_length())]
        table = []
        for ju, w in enumerate(widths):
            row = []
            for jv, h in enumerate(heights):
                if ju == 0 and jv == 0:
                    row.append(self.add(key, image, shade_normal, reps))
                    continue
                level = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
                row.append(self._store(level.reshape(h, w, self.channels), reps))
            table.append(row)
        self.rips[full] = (reps, table)
        return table

    def _shaded(self, image, shade_normal):
        shaded = shade(np.broadcast_to(shade_normal, (256, 3)), np.arange(256)).astype(np.uint8)
        img = shaded[image]
        return np.ascontiguousarray(img[:, :, :1] if self.channels == 1 else img)

    def _store(self, img, reps):
        data = np.ascontiguousarray(np.tile(img[::-1], (reps, 1, 1)))
        entry = (self.size, img.shape[1], img.shape[0])
        self.parts.append(data.reshape(-1, self.channels))
        self.size += data.shape[0] * data.shape[1]
        return entry

    def array(self):
        """The texels: uint8 grey, or RGB packed in uint32 (one gather per pixel)."""
        flat = np.concatenate(self.parts) if self.parts else np.zeros((1, self.channels), np.uint8)
        return flat[:, 0].copy() if self.channels == 1 else pack_rgb(flat)


def pack_rgb(rgb):
    """(..., 3) uint8 -> uint32 with the bytes R, G, B, 255 in memory order."""
    rgb = np.asarray(rgb, dtype=np.uint32)
    return rgb[..., 0] | (rgb[..., 1] << 8) | (rgb[..., 2] << 16) | np.uint32(0xFF000000)


class RayCamera:
    """Renders a level camera's image of a world of upright boxes and cylinders, by
    casting one planar ray per image column.

    world: model.World (``unsupported(world)`` must be None); camera: sensors.CameraModel;
    principal_point: (cx, cy) [px] to render for, default the camera's (the published
    camera_info). PyBullet's TinyRenderer samples pixel (c, r) at (c - w/2, r - (h/2 - 1))
    from the image centre: pass ``pybullet_principal_point(camera)`` to reproduce it.
    """

    def __init__(self, world, camera, principal_point=None, use_kernel=True,
                 texture_filter="nearest"):
        reason = unsupported(world)
        if reason is not None:
            raise ValueError("the ray-cast camera cannot render this world: %s" % reason)
        if texture_filter not in TEXTURE_FILTERS:
            raise ValueError("texture_filter %r: expected one of %s"
                             % (texture_filter, ", ".join(TEXTURE_FILTERS)))
        self.texture_filter = texture_filter
        self.camera = camera
        # the per-pixel stage and the boxes' slabs in C (raycam_kernel.c) when it builds;
        # numpy otherwise
        self.use_kernel = bool(use_kernel) and _paint_kernel() is not None
        self._buffers = None
        w, h = camera.width, camera.height
        cx, cy = principal_point if principal_point is not None else (camera.cx, camera.cy)
        self.cx, self.cy = float(cx), float(cy)
        self.fy = camera.fy
        self.near, self.far = camera.near, camera.far
        self._lateral = -(np.arange(w) - self.cx) / camera.fx    # left per unit of depth
        self._rows = np.arange(h, dtype=np.float64)
        self._set_horizon(self.cy)
        half_angle = max(abs(self._lateral[0]), abs(self._lateral[-1])) * 1.01
        self._tan_half = half_angle
        self._build(world)

    def _set_horizon(self, cy):
        """Per-row slopes for the horizon (the optical axis' row) at ``cy``."""
        self._cy_now = cy
        slope = (self._rows - cy) / self.fy                     # down per unit of depth
        with np.errstate(divide="ignore"):
            inv = 1.0 / slope
        inv[~np.isfinite(inv)] = 0.0       # the horizon row: never on a horizontal face
        self._slope = slope[:, None]
        self._slope_row = slope.astype(np.float32)[None, :]      # (1, H): column-major
        self._inv_slope_row = inv.astype(np.float32)[None, :]

    # ---- the scene, prepared once ------------------------------------------------------
    def _build(self, world):
        visuals = [p for p in world.placed_shapes()
                   if p.shape.visual and p.shape.rgba[3] > 0.0]
        grey = all(abs(p.shape.rgba[0] - p.shape.rgba[1]) < 1e-9
                   and abs(p.shape.rgba[0] - p.shape.rgba[2]) < 1e-9
                   and (p.shape.texture is None or p.shape.texture.kind != "file")
                   for p in visuals)
        atlas = _Atlas(1 if grey else 3)
        self.channels = atlas.channels
        ground_z = [float(p.matrix[2, 3]) for p in visuals if p.shape.kind == "plane"]
        ground_z = ground_z[0] if ground_z else None
        boxes = [p for p in visuals if p.shape.kind in ("box", "plane")]
        cyls = [p for p in visuals if p.shape.kind == "cylinder"]
        nb, nc = len(boxes), len(cyls)
        k = nb + nc
        self.n_boxes = nb
        self._zmin, self._zmax = np.zeros(k), np.zeros(k)
        self._zmid = np.zeros(k)
        self._ground = np.zeros(k, bool)
        self._centre, self._radius = np.zeros((k, 2)), np.zeros(k)
        self._edge_n = np.zeros((nb, 4, 2))
        self._edge_o = np.zeros((nb, 4))
        # per primitive and face: u = ku . (1, x, y, z), v = kv . (1, x, y, z); texture
        # entry (offset, width, height); whether it is drawn per pixel (smooth normals)
        self._ku = np.zeros((k, N_FACES, 4))
        self._kv = np.zeros((k, N_FACES, 4))
        self._toff = np.zeros((k, N_FACES), np.int64)
        self._tw = np.ones((k, N_FACES), np.int64)
        self._th = np.ones((k, N_FACES), np.int64)
        self._vshift = np.zeros((k, N_FACES))
        self._smooth = np.zeros(k, bool)
        self._colour = np.zeros((k, 3))          # base colour of untextured primitives
        self._textured_top = np.zeros((k, N_FACES), bool)
        # trilinear: per primitive and face its mip chain (offset, width, height per level),
        # the number of levels (0: sampled nearest) and the vertical copies of every level
        self._mip_off = np.zeros((k, N_FACES, MAX_MIP_LEVELS), np.int64)
        self._mip_w = np.ones((k, N_FACES, MAX_MIP_LEVELS), np.int64)
        self._mip_h = np.ones((k, N_FACES, MAX_MIP_LEVELS), np.int64)
        self._mip_n = np.zeros((k, N_FACES), np.int64)
        self._mip_reps = np.ones((k, N_FACES), np.int64)
        self._mip_one_level = np.zeros((k, N_FACES), bool)   # the nearest level only
        # anisotropic: per primitive and face its rip-map table (offset, width, height per
        # pair of levels ju across, jv along the face) and the number of levels of each axis
        if self.texture_filter == "anisotropic":
            rip_shape = (k, N_FACES, MAX_MIP_LEVELS, MAX_MIP_LEVELS)
            self._rip_off = np.zeros(rip_shape, np.int64)
            self._rip_w = np.ones(rip_shape, np.int64)
            self._rip_h = np.ones(rip_shape, np.int64)
            self._rip_nu = np.ones((k, N_FACES), np.int64)
            self._rip_nv = np.ones((k, N_FACES), np.int64)
        for i, placed in enumerate(boxes):
            self._add_box(i, placed, ground_z, atlas)
        for j, placed in enumerate(cyls):
            self._add_cylinder(nb + j, placed, ground_z, atlas)
        bg = np.full((1, 1, 3), BACKGROUND, np.uint8)
        self._bg_offset = atlas.add(("background",), bg, np.zeros(3), 1)[0]
        # the background entry must not be shaded: overwrite it with the clear colour
        self._atlas = atlas.array()
        self._atlas[self._bg_offset] = BACKGROUND if self.channels == 1 else \
            pack_rgb(np.full(3, BACKGROUND, np.uint8))

    def _add_box(self, i, placed, ground_z, atlas):
        shape = placed.shape
        rot, origin = placed.rotation, placed.matrix[:3, 3].copy()
        if shape.kind == "plane":
            half = np.array([shape.size[0], shape.size[1], GROUND_THICKNESS]) / 2.0
            origin[2] -= GROUND_THICKNESS / 2.0
            self._ground[i] = True
        else:
            half = np.asarray(shape.size, dtype=float) / 2.0
        zmin, zmax = origin[2] - half[2], origin[2] + half[2]
        if ground_z is not None and not self._ground[i] and zmin < ground_z:
            zmin = ground_z                  # what is below the ground is never seen
        self._zmin[i], self._zmax[i], self._zmid[i] = zmin, zmax, origin[2]
        self._centre[i], self._radius[i] = origin[:2], math.hypot(half[0], half[1])
        spec = shape.texture
        rgb = np.array([colour_byte(c) for c in shape.rgba[:3]])
        self._colour[i] = rgb
        for f, (normal, right, up) in enumerate(FACES):
            n_w, r_w, u_w = (rot @ np.asarray(a, dtype=float) for a in (normal, right, up))
            half_n = float(np.abs(normal) @ half)
            half_r = float(np.abs(right) @ half)
            half_u = float(np.abs(up) @ half)
            if f < 4:
                self._edge_n[i, f] = n_w[:2]
                self._edge_o[i, f] = n_w[:2] @ origin[:2] + half_n
            centre = origin + n_w * half_n
            face_height = zmax - zmin if f < 4 else 0.0
            stretch_u = np.r_[(half_r - r_w @ centre) / (2 * half_r), r_w / (2 * half_r)]
            stretch_v = np.r_[(half_u - u_w @ centre) / (2 * half_u), u_w / (2 * half_u)]
            if spec is None:
                image = np.broadcast_to(rgb.astype(np.uint8), (1, 1, 3))
                ku, kv, reps, key = np.zeros(4), np.zeros(4), 1, ("colour", tuple(rgb))
            elif spec.mapping == "tile":
                ku = np.r_[0.0, r_w / spec.tile_size]
                kv = np.r_[0.0, u_w / spec.tile_size]
                image = _wall_image()
                reps = int(math.ceil(face_height / spec.tile_size)) + 2
                key = ("wall",)
            elif spec.mapping == "stretch":
                ku, kv, reps = stretch_u, stretch_v, 2
                image, key = _image(spec.path), ("file", spec.path)
            else:   # 'front': the marker plate image on the +x face, its margin elsewhere
                aruco = spec.aruco
                plate = (2.0 * half[1], 2.0 * half[2])
                key = ("aruco", aruco.dictionary, aruco.id, aruco.size, plate)
                image = _plate_image(*key[1:])
                if f == 0:
                    ku, kv, reps = stretch_u, stretch_v, 2
                else:
                    ku = np.array([MARGIN_UV[0], 0.0, 0.0, 0.0])
                    kv = np.array([MARGIN_UV[1], 0.0, 0.0, 0.0])
                    reps = 1
            offset, width, height = atlas.add(key, np.asarray(image), n_w, reps)
            if self.texture_filter == "trilinear" and f < 4 and (ku[1:].any() or kv[1:].any()):
                # a textured vertical face (not a single texel: a plate's margin)
                chain = atlas.mips(key, np.asarray(image), n_w, reps)[:MAX_MIP_LEVELS]
                n = len(chain)
                self._mip_off[i, f, :n], self._mip_w[i, f, :n], self._mip_h[i, f, :n] = \
                    np.array(chain).T
                self._mip_n[i, f], self._mip_reps[i, f] = n, reps
                # the wall tiles (most of the image, low contrast): bilinear on the nearest
                # level (GL_LINEAR_MIPMAP_NEAREST), half the taps; plates and image files
                # trilinear
                self._mip_one_level[i, f] = spec.mapping == "tile"
            if self.texture_filter == "anisotropic" and f < 4 and (ku[1:].any()
                                                                   or kv[1:].any()):
                table = np.array(atlas.ripmaps(key, np.asarray(image), n_w, reps),
                                 np.int64)[:MAX_MIP_LEVELS, :MAX_MIP_LEVELS]
                nu, nv = table.shape[:2]
                self._rip_off[i, f, :nu, :nv], self._rip_w[i, f, :nu, :nv], \
                    self._rip_h[i, f, :nu, :nv] = np.moveaxis(table, 2, 0)
                self._rip_nu[i, f], self._rip_nv[i, f] = nu, nv
                # _mip_n > 0 marks a filtered face for _filters (the level counts are
                # the rip maps' own, above); the vertical copies as trilinear's
                self._mip_n[i, f], self._mip_reps[i, f] = max(nu, nv), reps
                self._mip_one_level[i, f] = spec.mapping == "tile"    # as trilinear's
            self._ku[i, f], self._kv[i, f] = ku, kv
            self._toff[i, f], self._tw[i, f], self._th[i, f] = offset, width, height
            if f < 4 and kv[3] != 0.0:
                # v at the face's lowest point, so that texel rows start in the first copy
                v_low = kv[0] + kv[3] * (zmin if kv[3] > 0 else zmax)
                self._vshift[i, f] = math.floor(v_low)
            self._textured_top[i, f] = f >= 4 and spec is not None

    def _add_cylinder(self, i, placed, ground_z, atlas):
        shape = placed.shape
        origin = placed.matrix[:3, 3]
        zmin, zmax = origin[2] - shape.length / 2.0, origin[2] + shape.length / 2.0
        if ground_z is not None and zmin < ground_z:
            zmin = ground_z
        self._zmin[i], self._zmax[i], self._zmid[i] = zmin, zmax, origin[2]
        self._centre[i], self._radius[i] = origin[:2], shape.radius
        self._colour[i] = [colour_byte(c) for c in shape.rgba[:3]]
        self._smooth[i] = True

    # ---- rendering --------------------------------------------------------------------
    def render_view(self, eye, target, up=None):
        """(rgb, depth) for a camera at ``eye`` looking towards ``target``: its heading and
        pitch (``up``, the roll, is ignored)."""
        fwd = np.asarray(target, dtype=float) - np.asarray(eye, dtype=float)
        pitch = math.atan2(-fwd[2], math.hypot(fwd[0], fwd[1]))
        return self.render(eye, math.atan2(fwd[1], fwd[0]), pitch)

    def render(self, eye, yaw, pitch=0.0):
        """(rgb H x W x 3 uint8, depth H x W float32 [m] along the optical axis, NaN where
        nothing is drawn) of a camera at ``eye`` (x, y, z) [m] heading ``yaw`` [rad].

        pitch [rad, positive nose down], small: drawn as the level image with the horizon
        moved by fy tan(pitch) (exact on the centre, see the module docstring)."""
        cy = self.cy - self.fy * math.tan(pitch)
        if cy != self._cy_now:
            self._set_horizon(cy)
        ex, ey, ez = (float(v) for v in eye)
        cos_y, sin_y = math.cos(yaw), math.sin(yaw)
        # unnormalised column directions forward + lateral * left: the ray parameter is
        # the depth along the optical axis
        dx = cos_y - self._lateral * sin_y
        dy = sin_y + self._lateral * cos_y
        prims, s_in, s_out, face, hit = self._cast(ex, ey, dx, dy, cos_y, sin_y)
        return self._draw(prims, s_in, s_out, face, hit, ex, ey, ez, dx, dy)

    def _visible(self, ex, ey, cos_y, sin_y):
        """Primitives whose bounding circle reaches into the view wedge, near..far."""
        rel = self._centre - (ex, ey)
        fwd = rel[:, 0] * cos_y + rel[:, 1] * sin_y
        lat = -rel[:, 0] * sin_y + rel[:, 1] * cos_y
        norm = math.sqrt(1.0 + self._tan_half ** 2)
        to_edge = (np.abs(lat) - fwd * self._tan_half) / norm    # < 0 inside the wedge
        r = self._radius
        ok = (fwd + r > self.near) & (fwd - r < self.far) & (to_edge < r)
        return np.flatnonzero(ok)

    def _cast(self, ex, ey, dx, dy, cos_y, sin_y):
        """Entry and exit depth, entry face, hit flag per column and visible primitive."""
        prims = self._visible(ex, ey, cos_y, sin_y)
        boxes = prims[prims < self.n_boxes]
        cyls = prims[prims >= self.n_boxes]
        parts = []
        if boxes.size:
            slab = _slab_c if self.use_kernel else self._slab
            parts.append(slab(self._edge_n[boxes], self._edge_o[boxes], ex, ey, dx, dy))
        if cyls.size:
            rel = self._centre[cyls] - (ex, ey)
            a = (dx * dx + dy * dy)[:, None]
            b = dx[:, None] * rel[:, 0] + dy[:, None] * rel[:, 1]     # (W, C)
            c = (rel ** 2).sum(axis=1) - self._radius[cyls] ** 2
            disc = b * b - a * c
            root = np.sqrt(np.maximum(disc, 0.0))
            parts.append(((b - root) / a, (b + root) / a, np.zeros(b.shape, np.int64),
                          disc >= 0))
        order = np.concatenate([boxes, cyls])
        if not parts:
            w = self._lateral.size
            empty = np.zeros((w, 0))
            return order, empty, empty, empty.astype(np.int64), empty.astype(bool)
        s_in, s_out, face, hit = (np.concatenate(x, axis=1) for x in zip(*parts))
        return order, s_in, s_out, face, hit & (s_out > self.near)

    @staticmethod
    def _slab(normals, offsets, ex, ey, dx, dy):
        """Rays against convex polygons n . p <= o (Cyrus-Beck): entry and exit depth,
        entry edge and hit flag, each (W, N)."""
        w, n = dx.size, normals.shape[0]
        s_in = np.full((w, n), -np.inf)
        s_out = np.full((w, n), np.inf)
        face = np.zeros((w, n), np.int64)
        outside = np.zeros((w, n), bool)
        with np.errstate(divide="ignore", invalid="ignore"):
            for e in range(normals.shape[1]):
                nx, ny = normals[:, e, 0], normals[:, e, 1]
                num = offsets[:, e] - (nx * ex + ny * ey)                 # (N,)
                den = dx[:, None] * nx + dy[:, None] * ny                # (W, N)
                t = num / den
                better = (den < 0) & (t > s_in)
                s_in = np.where(better, t, s_in)
                face[better] = e
                s_out = np.where(den > 0, np.minimum(s_out, t), s_out)
                outside |= (den == 0) & (num < 0)
        return s_in, s_out, face, (s_in <= s_out) & ~outside

    def _draw(self, prims, s_in, s_out, face, hit, ex, ey, ez, dx, dy):
        w, h = self.camera.width, self.camera.height
        fy, cy, near, far = self.fy, self._cy_now, self.near, self.far
        zmin, zmax = self._zmin[prims], self._zmax[prims]
        # ---- pieces: per column and primitive its front face, and its top (bottom) face
        # where that is below (above) the eye: rows [p0, p1), nearest first
        pieces_of = _pieces_c if self.use_kernel else _pieces_numpy
        n_vis, order, p0, p1 = pieces_of(s_in, s_out, hit, zmin, zmax, self._ground[prims],
                                         w, h, cy, fy, ez, near, far)
        if n_vis == 0:
            return self._background()
        # ---- runs along each column: the nearest piece covering each stretch of rows
        runs_of = _runs_c if self.use_kernel else _runs_numpy
        run_index, run_lengths = runs_of(p0, p1, w, n_vis, h)
        # ---- what each piece needs per pixel
        slot_prim = order // 3                                        # (W, P) into prims
        kind = order % 3
        gprim = prims[slot_prim]
        sv = np.take_along_axis(s_in, slot_prim, axis=1)
        fc = np.where(kind == FRONT, np.take_along_axis(face, slot_prim, axis=1),
                      np.where(kind == UPPER, TOP, BOTTOM))
        zplane = np.where(kind == UPPER, self._zmax[gprim], self._zmin[gprim])
        is_front = kind == FRONT
        depth_a = np.where(is_front, sv, 0.0)                          # depth = a + b / slope
        depth_b = np.where(is_front, 0.0, ez - zplane)
        ku, kv = self._ku[gprim, fc], self._kv[gprim, fc]             # (W, P, 4)
        tw, th = self._tw[gprim, fc], self._th[gprim, fc]
        px = ex + sv * dx[:, None]
        py = ey + sv * dy[:, None]
        u = ku[..., 0] + ku[..., 1] * px + ku[..., 2] * py
        tx = np.floor(u * tw).astype(np.int64) % tw
        # texel row = v0 + v1 * slope: v = kv . (1, x, y, ez - slope * s) on a front face
        vbase = kv[..., 0] + kv[..., 1] * px + kv[..., 2] * py + kv[..., 3] * ez
        v0 = (vbase - self._vshift[gprim, fc]) * th
        v1 = -kv[..., 3] * sv * th
        base = self._toff[gprim, fc] + tx
        smooth = self._smooth[gprim]
        side = smooth & is_front
        special = np.where(smooth & ~is_front, 1, np.where(
            ~is_front & self._textured_top[gprim, fc], 2, 0))
        fid = gprim * N_FACES + fc

        run_start = np.cumsum(run_lengths) - run_lengths     # first pixel of each run

        def runs(values, fill, cols=None):
            """A per-piece attribute (W, P) per pixel, column-major (W, H); only the
            columns [c0, c1) of ``cols`` (a column's runs end at its last row)."""
            per_piece = np.append(values.ravel(), fill).astype(values.dtype)
            if cols is None:
                return np.repeat(np.take(per_piece, run_index), run_lengths).reshape(w, h)
            k0, k1 = np.searchsorted(run_start, (cols[0] * h, cols[1] * h))
            return np.repeat(np.take(per_piece, run_index[k0:k1]),
                             run_lengths[k0:k1]).reshape(cols[1] - cols[0], h)

        pieces = (_with_fill(depth_a, np.float32, np.nan), _with_fill(depth_b, np.float32, 0.0),
                  _with_fill(v0, np.float32, 0.0), _with_fill(v1, np.float32, 0.0),
                  _with_fill(base, np.int32, self._bg_offset), _with_fill(tw, np.int32, 0))
        filters = None
        if self.texture_filter != "nearest":
            filters = self._filters(is_front & (self._mip_n[gprim, fc] > 0), gprim, fc,
                                    sv, u, v1, dx, dy)
        painted = self._paint(run_index, run_lengths, pieces, filters, w, h) \
            if self.use_kernel else None
        if painted is None:
            image, depth = self._paint_numpy(pieces, filters, run_index, run_lengths, w, h)
        else:
            image, depth = painted
        if side.any():
            self._cylinder_sides(image, runs, side, gprim, sv, px, py, ez,
                                 (run_index, run_lengths, run_start))
        if special.any():                # cylinder caps, textured tops: pixel by pixel
            kinds = runs(special.astype(np.int8), np.int8(0)).ravel()
            sel = np.flatnonzero(kinds)
        else:
            kinds, sel = None, ()
        if len(sel):
            self._special(image, depth, sel, kinds[sel],
                          runs(fid.astype(np.int32), np.int32(0)).ravel()[sel], ex, ey, ez,
                          dx, dy)
        return self._finish(image, depth)

    def _filters(self, filtered, gprim, fc, sv, u, v1, dx, dy):
        """Per piece (W, P) the record the trilinear stage reads, flattened with the
        background's appended, or None when no piece is filtered.

        The mip level is OpenGL's (its spec, eq. 8.5 ff.): lambda = log2(rho), rho the
        larger of the texel footprint of one image column (du / dcolumn, the hit point's
        derivative on the face's plane) and of one row (d ty / drow = v1 / fy), in level-0
        texels; rho <= 1 samples level 0 (magnification). The column footprint leaves out
        v's change across columns (zero on the horizon row, small near it, where the
        robot's camera sees markers). Per level j of the two around lambda, with GL_REPEAT
        across the face and the face's vertical copies clamped at their ends:
        ints  [filtered, w_j, left column_j, right column_j, last row_j] for j = 0, 1
              (columns as atlas offsets of row 0), and a spare 0;
        floats [weight of the right column_j, rows per level-0 row_j] for j = 0, 1, the
              weight t of level 1, and three spare 0.
        """
        sel = np.flatnonzero(filtered.ravel())
        if not sel.size:
            return None
        # the filtered pieces only, flat
        gp, f = gprim.ravel()[sel], fc.ravel()[sel]
        col = sel // filtered.shape[1]
        s_in, u, v1 = sv.ravel()[sel], u.ravel()[sel], v1.ravel()[sel]
        # the columns' directions change by (ddx, ddy) per column (linear in the column)
        ddx = (dx[-1] - dx[0]) / max(dx.size - 1, 1)
        ddy = (dy[-1] - dy[0]) / max(dy.size - 1, 1)
        cdx, cdy = dx[col], dy[col]
        normal = self._edge_n[gp, f]                                   # (n, 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = (normal[:, 0] * ddx + normal[:, 1] * ddy) \
                / (normal[:, 0] * cdx + normal[:, 1] * cdy)
            ku = self._ku[gp, f]
            du = np.abs((ku[:, 1] * (ddx - cdx * ratio) + ku[:, 2] * (ddy - cdy * ratio))
                        * s_in * self._tw[gp, f])
            dv = np.abs(v1) / self.fy
            du = np.where(np.isfinite(du), du, 1.0)
            dv = np.where(np.isfinite(dv), dv, 1.0)
        one_level = self._mip_one_level[gp, f]
        if self.texture_filter == "anisotropic":
            t, levels = self._rip_levels(gp, f, du, dv, one_level)
        else:
            n_levels = self._mip_n[gp, f]
            lod = np.minimum(np.log2(np.maximum(np.maximum(du, dv), 1.0)), n_levels - 1.0)
            lod = np.where(one_level, np.round(lod), lod)
            j0 = np.floor(lod).astype(np.int64)
            t = lod - j0
            j1 = np.minimum(j0 + 1, n_levels - 1)
            levels = [tuple(a[gp, f, j] for a in (self._mip_off, self._mip_w, self._mip_h))
                      for j in (j0, j1)]
        ints = np.zeros((filtered.size + 1, FILTER_INTS), np.int32)
        floats = np.zeros((filtered.size + 1, FILTER_FLOATS), np.float32)
        ints[sel, 0] = 1
        frac_u = u - np.floor(u)
        reps, th = self._mip_reps[gp, f], self._th[gp, f]
        for slot, (off, width, height) in enumerate(levels):
            x = frac_u * width - 0.5
            x0 = np.floor(x)
            left = x0.astype(np.int64) % width
            ints[sel, 1 + 4 * slot] = width
            ints[sel, 2 + 4 * slot] = off + left
            ints[sel, 3 + 4 * slot] = off + (left + 1) % width
            ints[sel, 4 + 4 * slot] = height * reps - 1
            floats[sel, 2 * slot] = x - x0
            floats[sel, 2 * slot + 1] = height / th
        floats[sel, 4] = t
        return ints, floats

    def _rip_levels(self, gp, f, du, dv, one_level):
        """The anisotropic filter's two samples per piece: (t, [(offset, width, height)
        of sample 0, of sample 1]) from the rip maps, blended (1 - t, t) by the kernel.

        The footprint of a pixel on a vertical face is nearly a rectangle in texture
        space, du texels across the face (one column) by dv along it (one row); seen
        obliquely du grows and dv does not. A rip-map level (ju, jv) averages 2^ju x
        2^jv texels, the footprint's own shape, where a mip level (trilinear) averages
        the larger side squared and blurs the other axis as much. Per axis the level is
        log2 of that side (0 when magnified), the shorter side raised to at least
        1 / MAX_ANISOTROPY of the longer; the longer side's level is blended between
        its two neighbours (t its fraction), the shorter one's taken nearest. On the
        wall tiles (one_level) both are taken nearest, as the trilinear filter's
        GL_LINEAR_MIPMAP_NEAREST there."""
        cap = math.log2(MAX_ANISOTROPY)
        lu = np.log2(np.maximum(du, 1.0))
        lv = np.log2(np.maximum(dv, 1.0))
        lu, lv = np.maximum(lu, lv - cap), np.maximum(lv, lu - cap)
        nu, nv = self._rip_nu[gp, f], self._rip_nv[gp, f]
        lu, lv = np.minimum(lu, nu - 1.0), np.minimum(lv, nv - 1.0)
        major_u = lu >= lv
        major = np.where(major_u, lu, lv)
        major = np.where(one_level, np.round(major), major)
        minor = np.round(np.where(major_u, lv, lu)).astype(np.int64)
        m0 = np.floor(major).astype(np.int64)
        t = major - m0
        m1 = np.minimum(m0 + 1, np.where(major_u, nu, nv) - 1)
        levels = []
        for m in (m0, m1):
            ju, jv = np.where(major_u, m, minor), np.where(major_u, minor, m)
            levels.append(tuple(a[gp, f, ju, jv] for a in (self._rip_off, self._rip_w,
                                                         self._rip_h)))
        return t, levels

    def _paint_numpy(self, pieces, filters, run_index, run_lengths, w, h):
        """image (atlas texels) and depth (W, H) of the runs, in numpy."""
        depth_a, depth_b, v0, v1, base, tw = (np.take(x, run_index) for x in pieces)

        def per_pixel(values):
            return np.repeat(values, run_lengths).reshape(w, h)

        depth = per_pixel(depth_a)
        depth += per_pixel(depth_b) * self._inv_slope_row
        ty = per_pixel(v0)
        ty += per_pixel(v1) * self._slope_row
        index = per_pixel(base)
        index += ty.astype(np.int32) * per_pixel(tw)
        image = np.take(self._atlas, index, axis=0)
        if filters is not None:
            self._filter_numpy(image, ty, filters, run_index, run_lengths)
        return image, depth

    def _filter_numpy(self, image, ty, filters, run_index, run_lengths):
        """Overwrite the filtered pieces' pixels of ``image`` (W, H) with their trilinear
        samples: raycam_kernel.c's arithmetic in float32, operation for operation."""
        ints, floats = filters
        chosen = ints[run_index, 0] != 0
        if not chosen.any():
            return
        starts = (np.cumsum(run_lengths) - run_lengths)[chosen]
        lengths = run_lengths[chosen]
        # the pixels of the chosen runs (flat, column-major) and their pieces
        pix = np.repeat(starts - (np.cumsum(lengths) - lengths), lengths) \
            + np.arange(int(lengths.sum()))
        piece = np.repeat(run_index[chosen], lengths)
        fi, ff = ints[piece].astype(np.int64), floats[piece]
        y_level0 = ty.ravel()[pix]
        f32 = np.float32
        if self.channels == 1:
            texels = self._atlas.astype(np.float32)[:, None]
        else:
            texels = self._atlas.view(np.uint8).reshape(-1, 4)[:, :3].astype(np.float32)

        def level(slot):
            width, left, right, last = (fi[:, 1 + 4 * slot + m] for m in range(4))
            weight_x, scale = ff[:, 2 * slot], ff[:, 2 * slot + 1]
            y = y_level0 * scale
            y = y - f32(0.5)
            floor_y = np.floor(y)
            weight_y = (y - floor_y)[:, None]
            row = floor_y.astype(np.int64)
            r0, r1 = np.clip(row, 0, last) * width, np.clip(row + 1, 0, last) * width
            a, b = texels[left + r0], texels[right + r0]
            c, d = texels[left + r1], texels[right + r1]
            wx = weight_x[:, None]
            top = a + wx * (b - a)
            bottom = c + wx * (d - c)
            return top + weight_y * (bottom - top)

        value = level(0)
        t = ff[:, 4]
        two = t != 0
        if two.any():
            fi, ff, y_level0 = fi[two], ff[two], y_level0[two]
            upper = level(1)
            tt = t[two][:, None]
            value[two] = value[two] + tt * (upper - value[two])
        out = np.minimum(value + f32(0.5), f32(255.0)).astype(np.uint8)
        flat = image.reshape(-1)
        flat[pix] = out[:, 0] if self.channels == 1 else pack_rgb(out)

    def _paint(self, run_index, run_lengths, pieces, filters, w, h):
        """The same with the C kernel (raycam_kernel.c); None when it refuses (an index
        outside the atlas: numpy then raises as it always did)."""
        fn = _paint_kernel()
        if fn is None:
            return None
        run_index = np.ascontiguousarray(run_index, np.int64)
        run_lengths = np.ascontiguousarray(run_lengths, np.int64)
        # the same two buffers every frame (no page faults on fresh memory): _finish
        # copies them into the frame it returns
        if self._buffers is None:
            self._buffers = (np.empty((w, h), self._atlas.dtype), np.empty((w, h), np.float32))
        image, depth = self._buffers
        inv, slope = self._inv_slope_row, self._slope_row
        ptr = [a.ctypes.data for a in pieces]
        filt = (None, None) if filters is None else (filters[0].ctypes.data,
                                                     filters[1].ctypes.data)
        status = fn(run_index.ctypes.data, run_lengths.ctypes.data, run_index.size, *ptr,
                    inv.ctypes.data, slope.ctypes.data, w, h, self._atlas.ctypes.data,
                    self._atlas.size, self._atlas.dtype.itemsize, image.ctypes.data,
                    depth.ctypes.data, *filt)
        return (image, depth) if status == 0 else None

    def _cylinder_sides(self, image, runs, side, gprim, sv, px, py, ez, run_table):
        """Smooth shading of cylinder sides: at the point p the normal is p - (centre, zmid),
        so in a column its horizontal part is fixed and its elevation q = dz / radius is
        linear in the row's slope; shade() written out per pixel for that (per pixel in
        raycam_kernel.c's cylinder_sides when the kernel is in use: the same bits)."""
        light = LIGHT_DIRECTION.astype(np.float32)
        radius = self._radius[gprim]
        hx = (px - self._centre[gprim, 0]) / radius
        hy = (py - self._centre[gprim, 1]) / radius
        cols = np.flatnonzero(side.any(axis=1))
        c0, c1 = cols[0], cols[-1] + 1
        span = (c0, c1)                    # expand only these columns
        f32 = np.float32
        fn = _cylinder_kernel() if self.use_kernel and image.flags.c_contiguous else None
        if fn is not None:
            run_index, run_lengths, run_start = run_table
            k0, k1 = np.searchsorted(run_start, (c0 * self.camera.height,
                                                 c1 * self.camera.height))
            a = _with_fill(np.where(side, light[0] * hx + light[1] * hy, 0.0), f32, 0.0)
            q0 = _with_fill(np.where(side, (ez - self._zmid[gprim]) / radius, 0.0), f32, 0.0)
            q1 = _with_fill(np.where(side, -sv / radius, 0.0), f32, 0.0)
            red = _with_fill(np.where(side, self._colour[gprim, 0], -1.0), f32, -1.0)
            green = _with_fill(np.where(side, self._colour[gprim, 1], 0.0), f32, 0.0)
            blue = _with_fill(np.where(side, self._colour[gprim, 2], 0.0), f32, 0.0)
            run_index = np.ascontiguousarray(run_index, np.int64)
            run_lengths = np.ascontiguousarray(run_lengths, np.int64)
            slope = np.ascontiguousarray(self._slope_row.ravel(), f32)
            fn(run_index.ctypes.data, run_lengths.ctypes.data, int(k0), int(k1),
               int(c0) * self.camera.height, self.camera.height, a.ctypes.data,
               q0.ctypes.data, q1.ctypes.data, red.ctypes.data, green.ctypes.data,
               blue.ctypes.data, slope.ctypes.data, float(light[2]), float(f32(DIFFUSE)),
               float(f32(SPECULAR)), float(f32(AMBIENT)), image.dtype.itemsize,
               image.ctypes.data)
            return
        a = runs(np.where(side, light[0] * hx + light[1] * hy, 0.0).astype(f32), f32(0), span)
        q = runs(np.where(side, (ez - self._zmid[gprim]) / radius, 0.0).astype(f32), f32(0),
                 span)
        q1 = runs(np.where(side, -sv / radius, 0.0).astype(f32), f32(0), span)
        q += q1 * self._slope_row
        colour = runs(np.where(side, self._colour[gprim, 0], -1.0).astype(f32), f32(-1), span)
        inv = f32(1.0) / np.sqrt(f32(1.0) + q * q)
        ndotl = (a + light[2] * q) * inv
        spec = np.maximum(f32(2.0) * ndotl * q * inv - light[2], f32(0.0))
        value = (f32(DIFFUSE) * np.maximum(ndotl, f32(0.0)) + f32(SPECULAR) * spec * spec
                 ) * colour + f32(AMBIENT) * colour
        block = image[c0:c1]
        mask = colour >= 0
        if self.channels == 1:
            np.copyto(block, np.minimum(value, f32(255.0)).astype(np.uint8), where=mask)
            return
        # colour: the shading factor value / colour (red) applied to each channel
        factor = value / np.maximum(colour, f32(1.0))
        channels = []
        for ch in range(3):
            col = runs(np.where(side, self._colour[gprim, ch], 0.0).astype(f32), f32(0), span)
            channels.append(np.minimum(col * factor, f32(255.0)).astype(np.uint8))
        np.copyto(block, pack_rgb(np.stack(channels, axis=-1)), where=mask)

    def _special(self, image, depth, sel, kinds, fid, ex, ey, ez, dx, dy):
        """Pixels shaded one by one: cylinder caps (smooth normals) and textured top
        faces."""
        h = self.camera.height
        cols, rows = sel // h, sel % h
        d = depth.ravel()[sel].astype(np.float64)
        x = ex + d * dx[cols]
        y = ey + d * dy[cols]
        z = ez - d * self._slope[rows, 0]
        prim = fid // N_FACES
        flat_image = image.reshape(depth.size, -1)
        smooth = kinds == 1
        if smooth.any():
            p = prim[smooth]
            normal = np.stack([x[smooth] - self._centre[p, 0], y[smooth] - self._centre[p, 1],
                               z[smooth] - self._zmid[p]], axis=1)
            normal /= np.sqrt((normal * normal).sum(axis=1, keepdims=True))
            value = shade(normal[:, None, :], self._colour[p])       # (n, 3)
            flat_image[sel[smooth], 0] = value[:, 0] if self.channels == 1 else pack_rgb(value)
        textured = kinds == 2
        if textured.any():
            p, f = prim[textured], fid[textured] % N_FACES
            point = np.stack([np.ones(p.size), x[textured], y[textured], z[textured]], axis=1)
            u = (self._ku[p, f] * point).sum(axis=1)
            v = (self._kv[p, f] * point).sum(axis=1)
            tw, th = self._tw[p, f], self._th[p, f]
            tx = np.floor(u * tw).astype(np.int64) % tw
            ty = np.floor(v * th).astype(np.int64) % th
            flat_image[sel[textured]] = self._atlas[self._toff[p, f] + ty * tw + tx] \
                .reshape(p.size, -1)

    def _background(self):
        w, h = self.camera.width, self.camera.height
        image = np.full((w, h), self._atlas[self._bg_offset], self._atlas.dtype)
        return self._finish(image, np.full((w, h), np.nan, np.float32))

    def _finish(self, image, depth):
        """(rgb, depth) in image layout from the column-major (W, H) buffers."""
        depth = cv2.transpose(depth)
        if self.channels == 1:
            return cv2.cvtColor(cv2.transpose(image), cv2.COLOR_GRAY2RGB), depth
        rgba = cv2.transpose(image.view(np.int32)).view(np.uint8).reshape(depth.shape + (4,))
        return cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB), depth


def _with_fill(values, dtype, fill):
    """A per-piece attribute (W, P) flattened, with the background's value appended (the
    runs index W * P for it), contiguous in ``dtype``."""
    return np.ascontiguousarray(np.append(values.ravel().astype(dtype), dtype(fill)))


KERNEL_SOURCE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "raycam_kernel.c")


def _paint_kernel():
    """raycam_kernel.c's paint_runs (apf_explorer.ckernel), or None without a compiler."""
    p = ctypes.c_void_p
    i64 = ctypes.c_int64
    return ckernel.load(KERNEL_SOURCE, "paint_runs", ctypes.c_int,
                        [p, p, i64, p, p, p, p, p, p, p, p, i64, i64, p, i64, ctypes.c_int,
                         p, p, p, p])


def _pieces_numpy(s_in, s_out, hit, zmin, zmax, ground, w, h, cy, fy, ez, near, far):
    """Per column (W) and visible primitive (K): its front face, and its top (bottom)
    face where that is below (above) the eye, as pieces 3 k + kind covering rows
    [r0, r1); the drawn ones nearest first (the ground behind everything), then the
    others. (n_vis, order, p0, p1): n_vis the most pieces drawn in one column, order
    and rows (W, n_vis), p0 = p1 = h for a piece not drawn."""
    s_lo, s_hi = np.maximum(s_in, near), np.minimum(s_out, far)
    key = s_lo + np.where(ground, GROUND_KEY, 0.0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        front = hit & (s_in >= near) & (s_in <= far)
        f0 = np.ceil(np.maximum(cy + fy * (ez - zmax) / s_in, 0.0))
        f1 = np.floor(np.minimum(cy + fy * (ez - zmin) / s_in, h - 1.0)) + 1.0
        span = hit & (s_hi > s_lo)
        upper = span & (zmax < ez)
        u0 = np.ceil(np.clip(cy + fy * (ez - zmax) / s_hi, 0.0, h))
        u1 = np.floor(np.clip(cy + fy * (ez - zmax) / s_lo, -1.0, h - 1.0)) + 1.0
        lower = span & (zmin > ez)
        l0 = np.ceil(np.clip(cy + fy * (ez - zmin) / s_lo, 0.0, h))
        l1 = np.floor(np.clip(cy + fy * (ez - zmin) / s_hi, -1.0, h - 1.0)) + 1.0
    r0 = np.stack([f0, u0, l0], axis=2).reshape(w, -1)        # (W, 3K): 3 k + kind
    r1 = np.stack([f1, u1, l1], axis=2).reshape(w, -1)
    ok = np.stack([front, upper, lower], axis=2).reshape(w, -1) & (r1 > r0)
    n_vis = int(ok.sum(axis=1).max()) if ok.size else 0
    if n_vis == 0:
        return 0, None, None, None
    keys = np.where(ok, np.repeat(key, 3, axis=1), np.inf)
    order = np.argsort(keys, axis=1, kind="stable")[:, :n_vis]    # (W, P) nearest first
    pok = np.take_along_axis(ok, order, axis=1)
    p0 = np.where(pok, np.take_along_axis(r0, order, axis=1), h).astype(np.int64)
    p1 = np.where(pok, np.take_along_axis(r1, order, axis=1), h).astype(np.int64)
    return n_vis, order, p0, p1


def _pieces_kernel():
    """raycam_kernel.c's pieces_of_columns (apf_explorer.ckernel), or None."""
    p, i64, d = ctypes.c_void_p, ctypes.c_int64, ctypes.c_double
    return ckernel.load(KERNEL_SOURCE, "pieces_of_columns", i64,
                        [p, p, p, p, p, p, i64, i64, d, d, d, d, d, d, d,
                         p, p, p, p, p, p, p, p])


def _pieces_c(s_in, s_out, hit, zmin, zmax, ground, w, h, cy, fy, ez, near, far):
    """:func:`_pieces_numpy` by the C kernel (the same arrays), or numpy without one."""
    fn = _pieces_kernel()
    k = s_in.shape[1]
    if fn is None or k == 0:
        return _pieces_numpy(s_in, s_out, hit, zmin, zmax, ground, w, h, cy, fy, ez,
                             near, far)
    s_in = np.ascontiguousarray(s_in, np.float64)
    s_out = np.ascontiguousarray(s_out, np.float64)
    hit = np.ascontiguousarray(hit, np.uint8)
    zmin = np.ascontiguousarray(zmin, np.float64)
    zmax = np.ascontiguousarray(zmax, np.float64)
    ground = np.ascontiguousarray(ground, np.uint8)
    m = 3 * k
    order, p0, p1 = (np.empty(w * m, np.int64) for _ in range(3))
    keys, slots = np.empty(m), np.empty(m, np.int64)
    r0s, r1s, oks = np.empty(w * m), np.empty(w * m), np.empty(w * m, np.uint8)
    n_vis = fn(s_in.ctypes.data, s_out.ctypes.data, hit.ctypes.data, zmin.ctypes.data,
               zmax.ctypes.data, ground.ctypes.data, w, k, float(cy), float(fy), float(ez),
               float(near), float(far), float(h), GROUND_KEY, order.ctypes.data,
               p0.ctypes.data, p1.ctypes.data, keys.ctypes.data, slots.ctypes.data,
               r0s.ctypes.data, r1s.ctypes.data, oks.ctypes.data)
    if n_vis == 0:
        return 0, None, None, None
    size = w * n_vis
    return (int(n_vis), order[:size].reshape(w, n_vis), p0[:size].reshape(w, n_vis),
            p1[:size].reshape(w, n_vis))


def _runs_numpy(p0, p1, w, n_vis, h):
    """(run_index, run_lengths) of the pieces' rows [p0, p1) (W, P), nearest first: each
    column cut at 0, h and every bound; each stretch of rows one run of the nearest piece
    covering it (flat index c * P + j) or of the background (W * P); empty runs dropped."""
    bounds = np.sort(np.concatenate([np.zeros((w, 1), np.int64), p0, p1,
                                     np.full((w, 1), h, np.int64)], axis=1), axis=1)
    starts, lengths = bounds[:, :-1], np.diff(bounds, axis=1)     # (W, S)
    owner = np.full(starts.shape, -1, np.int64)
    for j in range(n_vis - 1, -1, -1):                           # nearest last: it wins
        owner = np.where((p0[:, j:j + 1] <= starts) & (starts < p1[:, j:j + 1]), j, owner)
    keep = lengths.ravel() > 0
    run_index = np.where(owner >= 0, np.arange(w)[:, None] * n_vis + owner,
                         w * n_vis).ravel()[keep]
    return run_index, lengths.ravel()[keep]


def _runs_kernel():
    """raycam_kernel.c's runs_of_pieces (apf_explorer.ckernel), or None."""
    p, i64 = ctypes.c_void_p, ctypes.c_int64
    return ckernel.load(KERNEL_SOURCE, "runs_of_pieces", i64, [p, p, i64, i64, i64, p, p, p])


def _runs_c(p0, p1, w, n_vis, h):
    """:func:`_runs_numpy` by the C kernel (the same arrays), or numpy without one."""
    fn = _runs_kernel()
    if fn is None:
        return _runs_numpy(p0, p1, w, n_vis, h)
    p0 = np.ascontiguousarray(p0, np.int64)
    p1 = np.ascontiguousarray(p1, np.int64)
    bounds = np.empty(2 * n_vis + 2, np.int64)
    run_index = np.empty(w * (2 * n_vis + 1), np.int64)
    run_lengths = np.empty(w * (2 * n_vis + 1), np.int64)
    n = fn(p0.ctypes.data, p1.ctypes.data, w, n_vis, h, bounds.ctypes.data,
           run_index.ctypes.data, run_lengths.ctypes.data)
    return run_index[:n], run_lengths[:n]


def _cylinder_kernel():
    """raycam_kernel.c's cylinder_sides (apf_explorer.ckernel), or None."""
    p, i64, f = ctypes.c_void_p, ctypes.c_int64, ctypes.c_float
    return ckernel.load(KERNEL_SOURCE, "cylinder_sides", None,
                        [p, p, i64, i64, i64, i64, p, p, p, p, p, p, p, f, f, f, f,
                         ctypes.c_int, p])


def _slab_kernel():
    """raycam_kernel.c's slab_rays (apf_explorer.ckernel), or None without a compiler."""
    p = ctypes.c_void_p
    i64 = ctypes.c_int64
    d = ctypes.c_double
    return ckernel.load(KERNEL_SOURCE, "slab_rays", None,
                        [p, p, i64, i64, d, d, p, p, i64, p, p, p, p])


def _slab_c(normals, offsets, ex, ey, dx, dy):
    """:meth:`RayCamera._slab` by the C kernel (the same bits), or numpy without one."""
    fn = _slab_kernel()
    if fn is None:
        return RayCamera._slab(normals, offsets, ex, ey, dx, dy)
    normals = np.ascontiguousarray(normals, np.float64)
    offsets = np.ascontiguousarray(offsets, np.float64)
    dx = np.ascontiguousarray(dx, np.float64)
    dy = np.ascontiguousarray(dy, np.float64)
    w, n = dx.size, normals.shape[0]
    s_in, s_out = np.empty((w, n)), np.empty((w, n))
    face, hit = np.empty((w, n), np.int64), np.empty((w, n), bool)
    fn(normals.ctypes.data, offsets.ctypes.data, n, normals.shape[1], float(ex), float(ey),
       dx.ctypes.data, dy.ctypes.data, w, s_in.ctypes.data, s_out.ctypes.data,
       face.ctypes.data, hit.ctypes.data)
    return s_in, s_out, face, hit


def pybullet_principal_point(camera):
    """Where PyBullet's TinyRenderer puts the optical axis: its pixel (c, r) is sampled at
    (c - w/2, r - (h/2 - 1)) from it (a half pixel off the camera_info's centre)."""
    return camera.width / 2.0, camera.height / 2.0 - 1.0
