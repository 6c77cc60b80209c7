"""The ray-cast camera (apf_explorer.sim.raycam, the simulator's default renderer) against
PyBullet's TinyRenderer (sim.renderer.PyBulletCamera) on the same world, built by
sim.world into a PyBullet DIRECT client: the same picture, the same depth, the same
marker read by the ArUco detector of apf_explorer.vision.

Views are the robot's: the camera 0.1 m above the ground (the URDF's camera link),
level unless said otherwise. Bounds, from what was measured when the test was written
(the largest values seen, with a margin):

- box worlds (walls, marker plates, the trap's U): pixels differ by at most a few grey
  levels at edges (0.02 % of them by more than 2 levels), depths agree to float32;
- cylinders: PyBullet draws a prism of flat facets, raycam the exact circle, so depth on
  a 0.5 m cylinder seen from 1.5 m differs by up to 5 cm in the middle of a facet, and a
  silhouette pixel may see the cylinder in one and what is behind in the other;
- pitch: raycam shifts the level image by fy tan(pitch); depth then differs by about
  tan(pitch) tan(vfov / 2) relative (0.43 % at 0.01 rad), marker corners by < 1 px.
"""
import math
import os

import cv2
import numpy as np
import pybullet
import pytest

from apf_explorer.sim import raycam
from apf_explorer.sim.renderer import PyBulletCamera
from apf_explorer.sim.sensors import CameraModel
from apf_explorer.sim.world import build_world
from apf_explorer.vision.detector import MarkerDetector
from apf_explorer.worlds import textures
from apf_explorer.worlds.sdf_reader import load_world

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ROOMS = os.path.join(ROOT, "worlds", "rooms.world")
TRAP = os.path.join(ROOT, "worlds", "trap.world")
EYE_Z = 0.1                 # [m] the camera link above the ground (URDF)
MARKER_SIZE = 0.09          # [m] printed side in rooms.world (config/aruco.yaml)

# box worlds
BOX_LEVELS = 8              # [grey levels] a pixel differing by more than this is "off"
BOX_OFF_SHARE = 0.001       # at most this share of the pixels off (0.0002 measured)
MEAN_LEVELS = 0.5           # [grey levels] mean difference over the image (0.0 to 0.1)
BOX_DEPTH_REL = 1e-4        # relative depth difference (0 measured)
CORNER_PX = 0.5             # marker corners found by the detector in both images
EDGE_COLUMNS = 2            # image columns where only one sees a wall's end (1 measured)
# cylinders
CYL_LEVELS = 20
CYL_OFF_SHARE = 0.005       # (0.0024 measured: the silhouette and the foot's outline)
CYL_DEPTH_ABS = 0.1         # [m] where both see the cylinder (0.084 measured)
CYL_DEPTH_MEDIAN = 0.025    # [m] median over those pixels (0.011 measured)
SILHOUETTE_COLUMNS = 8      # columns where one sees the cylinder, the other behind (4)
# pitch
PITCH = 0.01                # [rad] nose down: more than the robot pitches on flat ground
PITCH_DEPTH_REL = 0.006     # tan(PITCH) * tan(vfov / 2) = 0.0043, plus a margin
PITCH_CORNER_PX = 1.0

# (name, eye, yaw [rad]) of the views of rooms.world's markers: 1.0 to 1.4 m in front,
# straight and oblique
MARKER_VIEWS = {
    582: ((7.5, -8.9, EYE_Z), -math.pi / 2),
    26: ((-7.3, -8.8, EYE_Z), -math.pi / 2 - 0.15),
    8: ((6.4, 2.7, EYE_Z), math.pi + 0.2),
}


def view(eye, yaw, pitch=0.0):
    """(eye, target, up) of a camera at ``eye`` heading ``yaw``, nose down by ``pitch``."""
    eye = np.asarray(eye, dtype=float)
    fwd = np.array([math.cos(yaw) * math.cos(pitch), math.sin(yaw) * math.cos(pitch),
                    -math.sin(pitch)])
    up = np.array([math.cos(yaw) * math.sin(pitch), math.sin(yaw) * math.sin(pitch),
                   math.cos(pitch)])
    return eye, eye + fwd, up


class Pair:
    """Both renderers on one world."""

    def __init__(self, path, cache_dir):
        self.world = load_world(path)
        self.camera = CameraModel()         # the original's: 640 x 480, hfov 1.047 rad
        self.client = pybullet.connect(pybullet.DIRECT)
        build_world(self.client, self.world, cache_dir)
        self.pybullet = PyBulletCamera(self.client, self.camera)
        # TinyRenderer samples nearest-texel: so does raycam's nearest filter (the trilinear
        # default is checked against supersampled TinyRenderer in test_texture_filter)
        self.raycast = raycam.RayCamera(self.world, self.camera, texture_filter="nearest")

    def render(self, eye, yaw, pitch=0.0):
        """((rgb, depth) of raycam, (rgb, depth) of PyBullet)."""
        pose = view(eye, yaw, pitch)
        return self.raycast.render_view(*pose), self.pybullet.render_view(*pose)

    def close(self):
        pybullet.disconnect(self.client)


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return str(tmp_path_factory.mktemp("raycam_world_cache"))


@pytest.fixture(scope="module")
def rooms(cache_dir):
    pair = Pair(ROOMS, cache_dir)
    yield pair
    pair.close()


@pytest.fixture(scope="module")
def detector():
    return MarkerDetector("DICT_ARUCO_ORIGINAL", MARKER_SIZE)


def grey_difference(a, b):
    """Per pixel, the largest channel difference [grey levels]."""
    return np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=2)


def columns(mask):
    """How many image columns hold a True pixel of ``mask``."""
    return int(np.count_nonzero(mask.any(axis=0)))


def check_depth_masks(da, db):
    """Both renderers leave the same pixels empty (NaN: nothing drawn)."""
    assert np.array_equal(np.isnan(da), np.isnan(db))
    return np.isfinite(da) & np.isfinite(db)


def read(detector, rgb):
    return detector.detect(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))


@pytest.mark.parametrize("marker_id", sorted(MARKER_VIEWS))
def test_marker_views_match_pybullet(rooms, detector, marker_id):
    (a, da), (b, db) = rooms.render(*MARKER_VIEWS[marker_id])
    assert a.shape == b.shape == (480, 640, 3) and a.dtype == np.uint8
    assert da.shape == (480, 640) and da.dtype == np.float32
    diff = grey_difference(a, b)
    assert (diff > BOX_LEVELS).mean() <= BOX_OFF_SHARE and diff.mean() <= MEAN_LEVELS
    both = check_depth_masks(da, db)
    assert both.mean() > 0.5                       # walls and floor fill the view
    assert np.max(np.abs(da - db)[both] / db[both]) <= BOX_DEPTH_REL
    ra, rb = read(detector, a), read(detector, b)
    assert [d.id for d in ra] == [d.id for d in rb] == [marker_id]
    assert np.abs(ra[0].corners - rb[0].corners).max() <= CORNER_PX


def test_cylinder_view_matches_pybullet_up_to_its_facets(rooms):
    # cylinder_1 (radius 0.5 m, centre 3.489, -0.020) 1.5 m ahead, a little to the right,
    # walls behind it
    (a, da), (b, db) = rooms.render((1.99, 0.2, EYE_Z), -0.1)
    grey = grey_difference(a, b)
    assert (grey > CYL_LEVELS).mean() <= CYL_OFF_SHARE and grey.mean() <= MEAN_LEVELS
    empty_a, empty_b = np.isnan(da), np.isnan(db)
    assert columns(empty_a != empty_b) <= EDGE_COLUMNS          # a wall's end
    both = ~empty_a & ~empty_b
    diff = np.where(both, np.abs(da - db), 0.0)
    # another surface seen (the cylinder in one, the wall behind in the other): only
    # in the few columns of the cylinder's silhouette, where facets and circle part
    other = diff > 0.3
    assert 0 < columns(other) <= SILHOUETTE_COLUMNS
    # on the cylinder (above the horizon, nearer than the walls): the facets' depth
    upper = np.zeros_like(both)
    upper[:int(rooms.camera.cy)] = True
    cylinder = upper & both & (da < 1.6) & (db < 1.6) & ~other.any(axis=0)
    assert cylinder.mean() > 0.2
    assert diff[cylinder].max() <= CYL_DEPTH_ABS
    assert np.median(diff[cylinder]) <= CYL_DEPTH_MEDIAN
    # the floor in front of it (the cylinder's foot is at row ~295): as exact as boxes
    floor = both.copy()
    floor[:int(rooms.camera.cy) + 70] = False
    assert np.max(diff[floor] / db[floor]) <= BOX_DEPTH_REL


def test_small_pitch_is_close_to_pybullet(rooms, detector):
    eye, yaw = MARKER_VIEWS[582]
    (a, da), (b, db) = rooms.render(eye, yaw, PITCH)
    both = check_depth_masks(da, db)
    assert np.max(np.abs(da - db)[both] / db[both]) <= PITCH_DEPTH_REL
    ra, rb = read(detector, a), read(detector, b)
    assert [d.id for d in ra] == [d.id for d in rb] == [582]
    assert np.abs(ra[0].corners - rb[0].corners).max() <= PITCH_CORNER_PX
    # the horizon moved: the level image is not the pitched one
    (level, _), _ = rooms.render(eye, yaw)
    assert (grey_difference(a, level) > BOX_LEVELS).mean() > 0.01


def test_trap_world_matches_pybullet(cache_dir):
    pair = Pair(TRAP, cache_dir)
    try:
        # from 2 m in front of the U's mouth (worlds/trap.json: back at -3.37, -1.54,
        # opening towards +x), looking into it
        (a, da), (b, db) = pair.render((-0.6, -1.5, EYE_Z), math.pi)
        grey = grey_difference(a, b)
        assert (grey > BOX_LEVELS).mean() <= BOX_OFF_SHARE and grey.mean() <= MEAN_LEVELS
        both = check_depth_masks(da, db)
        assert np.max(np.abs(da - db)[both] / db[both]) <= BOX_DEPTH_REL
        # the U's back (0.2 m thick, inner face 2.77 m ahead along the axis) fills the
        # centre of the image
        assert float(da[240, 320]) == pytest.approx(2.77, abs=0.05)
        assert float(da[240, 320]) == pytest.approx(float(db[240, 320]), rel=BOX_DEPTH_REL)
    finally:
        pair.close()


def world_with(tmp_path, geometry, pose="0 0 0.5 0 0 0", extra=""):
    path = tmp_path / "w.world"
    path.write_text("""<?xml version="1.0"?>
<sdf version="1.6"><world name="w">
<model name="ground"><static>true</static><link name="l"><visual name="v">
  <geometry><plane><normal>0 0 1</normal><size>20 20</size></plane></geometry>
</visual></link></model>
<model name="thing"><static>true</static><pose>%s</pose><link name="l"><visual name="v">
  <geometry>%s</geometry></visual></link></model>%s
</world></sdf>""" % (pose, geometry, extra))
    return load_world(str(path))


def test_unsupported_worlds_are_named(tmp_path):
    box = "<box><size>1 1 1</size></box>"
    assert raycam.unsupported(world_with(tmp_path, box)) is None
    assert raycam.unsupported(world_with(tmp_path, box, "0 0 0.5 0 0 0.7")) is None  # yaw
    cases = [
        (world_with(tmp_path, box, "0 0 0.5 0.1 0 0"), "model thing: a box that is not upright"),
        (world_with(tmp_path, "<cylinder><radius>0.5</radius><length>1</length></cylinder>",
                    "0 0 0.5 0 0.2 0"), "model thing: a cylinder that is not upright"),
        (world_with(tmp_path, "<sphere><radius>0.5</radius></sphere>"), "model thing: a sphere"),
        (world_with(tmp_path, "<plane><normal>0 0 1</normal><size>2 2</size></plane>",
                    "0 0 1 0 0 0"), "more than one visual plane"),
        (world_with(tmp_path, "<plane><normal>1 0 0</normal><size>2 2</size></plane>"),
         "model thing: a plane that does not face straight up"),
    ]
    for world, reason in cases:
        assert raycam.unsupported(world) == reason
        with pytest.raises(ValueError, match="cannot render this world: " + reason):
            raycam.RayCamera(world, CameraModel(64, 48))


def test_the_wall_texture_is_made_once(monkeypatch):
    calls = []
    real = textures.wall_texture

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(textures, "wall_texture", counting)
    raycam._wall_image.cache_clear()
    try:
        world = load_world(ROOMS)
        raycam.RayCamera(world, CameraModel(64, 48))
        raycam.RayCamera(world, CameraModel(64, 48))
        assert len(calls) == 1              # 17 textured walls, 6 faces each, two builds
    finally:
        raycam._wall_image.cache_clear()
    assert not raycam._wall_image().flags.writeable


def test_simulation_builds_its_camera_on_the_first_frame(monkeypatch, tmp_path):
    from apf_explorer.sim import engine
    from apf_explorer.sim.config import SimConfig
    from apf_explorer.sim.robot import render_xacro
    built = []
    real = raycam.RayCamera

    def counting(*args, **kwargs):
        built.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(engine.raycam, "RayCamera", counting)
    sim = engine.Simulation(SimConfig(), load_world(ROOMS),
                            render_xacro(os.path.join(ROOT, "urdf", "robot.urdf.xacro")),
                            cache_dir=str(tmp_path))
    try:
        assert sim.camera_renderer == "raycast" and built == []   # camera_process: unused
        rgb, depth = sim.render()
        sim.render()
        assert built == [1] and rgb.shape == (480, 640, 3)
        # at the spawn pose, cylinder_1 (3.49 m ahead, radius 0.5) is straight ahead of
        # the camera (0.2 m ahead of the footprint)
        assert float(depth[240, 320]) == pytest.approx(3.489 - 0.5 - 0.2, abs=0.03)
    finally:
        sim.close()


@pytest.mark.parametrize("texture_filter", raycam.TEXTURE_FILTERS)
@pytest.mark.parametrize("world_file", ["rooms.world", "trap.world", "empty.world"])
def test_the_c_kernel_paints_the_numpy_version_bit_for_bit(world_file, texture_filter):
    """raycam_kernel.c is the per-pixel stage of the numpy renderer: the same image and
    depth to the bit (also NaN where nothing is drawn), with cylinders, pitch and the
    ground only."""
    world = load_world(os.path.join(ROOT, "worlds", world_file))
    camera = CameraModel(640, 480, 1.047, 0.1, 20.0)
    fast = raycam.RayCamera(world, camera, texture_filter=texture_filter)
    if not fast.use_kernel:
        pytest.skip("no C compiler: the numpy version is the only one")
    slow = raycam.RayCamera(world, camera, use_kernel=False, texture_filter=texture_filter)
    rng = np.random.default_rng(11)
    drawn = 0
    for k in range(16):                # eye above the cylinders' and walls' tops too:
        height = 0.3 if k % 2 else rng.uniform(1.2, 3.0)   # caps, tops pixel by pixel
        eye = (rng.uniform(-9, 9), rng.uniform(-9, 9), height)
        yaw, pitch = rng.uniform(-math.pi, math.pi), rng.uniform(-0.02, 0.02)
        rgb_a, depth_a = fast.render(eye, yaw, pitch)
        rgb_b, depth_b = slow.render(eye, yaw, pitch)
        assert np.array_equal(rgb_a, rgb_b)
        assert np.array_equal(depth_a, depth_b, equal_nan=True)
        drawn += int(np.isfinite(depth_a).sum())
    assert drawn > 0


def test_the_c_slab_is_the_numpy_slab_bit_for_bit_also_for_rays_along_edges():
    """raycam_kernel.c's slab_rays gives RayCamera._slab's entry and exit depths, entry
    edges and hits to the bit: boxes turned any way and axis-aligned ones, rays exactly
    parallel to their edges (den == 0), eyes on an edge's line (num == 0)."""
    if raycam._slab_kernel() is None:
        pytest.skip("no C compiler: the numpy version is the only one")
    rng = np.random.default_rng(5)
    for trial in range(60):
        n = int(rng.integers(1, 20))
        turns = rng.choice([0.0, math.pi / 2, rng.uniform(-3, 3)], size=n)
        normals, offsets = np.zeros((n, 4, 2)), np.zeros((n, 4))
        for k in range(n):
            cx, cy = rng.uniform(-10, 10, 2)
            hx, hy = rng.uniform(0.05, 3, 2)
            c, s = math.cos(turns[k]), math.sin(turns[k])
            for e, (ux, uy, half) in enumerate([(c, s, hx), (-c, -s, hx), (-s, c, hy),
                                                (s, -c, hy)]):
                normals[k, e] = (ux, uy)
                offsets[k, e] = ux * cx + uy * cy + half
        lateral = np.linspace(-0.57, 0.57, 640)
        lateral[320] = 0.0                                  # one ray straight ahead
        yaw = [0.0, math.pi / 2, rng.uniform(-3, 3)][trial % 3]   # along the axes too
        dx = math.cos(yaw) - lateral * math.sin(yaw)
        dy = math.sin(yaw) + lateral * math.cos(yaw)
        ex, ey = rng.uniform(-10, 10, 2)
        if trial % 4 == 0:
            ex = float(offsets[0, 0])                      # on the line of an edge
        want = raycam.RayCamera._slab(normals, offsets, ex, ey, dx, dy)
        got = raycam._slab_c(normals, offsets, ex, ey, dx, dy)
        for a, b in zip(want, got):
            assert a.dtype == b.dtype and a.shape == b.shape
            assert np.array_equal(a, b, equal_nan=True)


def test_the_c_runs_are_the_numpy_runs():
    """raycam_kernel.c's runs_of_pieces cuts the columns into the same runs as numpy:
    overlapping pieces (the nearest, first, wins), pieces of no rows (p0 == p1 == h),
    pieces covering the whole column, and gaps left to the background."""
    if raycam._runs_kernel() is None:
        pytest.skip("no C compiler: the numpy version is the only one")
    rng = np.random.default_rng(9)
    h = 480
    for trial in range(80):
        w, n_vis = int(rng.integers(1, 50)), int(rng.integers(1, 12))
        p0 = rng.integers(0, h + 1, size=(w, n_vis))
        p1 = np.minimum(p0 + rng.integers(0, h, size=(w, n_vis)), h)
        none = rng.random((w, n_vis)) < 0.3
        p0[none] = p1[none] = h
        p0[:, 0][rng.random(w) < 0.1] = 0                  # some columns fully covered
        p1[:, 0][p0[:, 0] == 0] = h
        want = raycam._runs_numpy(p0, p1, w, n_vis, h)
        got = raycam._runs_c(p0, p1, w, n_vis, h)
        for a, b in zip(want, got):
            assert a.dtype == b.dtype and np.array_equal(a, b)
        assert int(got[1].sum()) == w * h                  # every pixel in one run


def test_the_c_pieces_are_the_numpy_pieces():
    """raycam_kernel.c's pieces_of_columns gives numpy's pieces: the same count, order
    (ties in index order, the undrawn pieces after the drawn ones) and rows, with
    entries at -inf and +inf (no box side entered or left), primitives above and below
    the eye, the ground, and depths shared by several primitives."""
    if raycam._pieces_kernel() is None:
        pytest.skip("no C compiler: the numpy version is the only one")
    rng = np.random.default_rng(13)
    h, cy, fy, near, far = 480, 239.5, 415.7, 0.1, 20.0
    for trial in range(60):
        w, k = int(rng.integers(1, 40)), int(rng.integers(1, 12))
        s_in = rng.uniform(-1.0, 25.0, size=(w, k))
        s_out = s_in + rng.uniform(-0.5, 5.0, size=(w, k))
        s_in[rng.random((w, k)) < 0.1] = -np.inf
        s_out[rng.random((w, k)) < 0.1] = np.inf
        s_in[:, -1] = s_in[:, 0]                         # equal keys: ties
        hit = rng.random((w, k)) < 0.8
        zmin = rng.uniform(-0.2, 1.0, size=k)
        zmax = zmin + rng.uniform(0.0, 2.5, size=k)
        ground = np.zeros(k, bool)
        ground[0] = trial % 2 == 0
        ez = float(rng.uniform(0.05, 2.0))
        want = raycam._pieces_numpy(s_in, s_out, hit, zmin, zmax, ground, w, h, cy, fy, ez,
                                    near, far)
        got = raycam._pieces_c(s_in, s_out, hit, zmin, zmax, ground, w, h, cy, fy, ez,
                               near, far)
        assert want[0] == got[0]
        for a, b in zip(want[1:], got[1:]):
            if a is None:
                assert b is None
            else:
                assert a.dtype == b.dtype and np.array_equal(a, b)


def test_the_c_cylinder_sides_colour_each_channel_as_numpy(tmp_path):
    """cylinder_sides on a colour atlas: trap.world with its cylinders in three distinct
    channels (0.8, 0.3, 0.1), drawn by the kernel and by numpy, bit for bit."""
    if raycam._cylinder_kernel() is None:
        pytest.skip("no C compiler: the numpy version is the only one")
    text = open(os.path.join(ROOT, "worlds", "trap.world")).read()
    text = text.replace("<ambient>0.5 0.5 0.5 1</ambient>", "<ambient>0.8 0.3 0.1 1</ambient>")
    text = text.replace("<diffuse>0.5 0.5 0.5 1</diffuse>", "<diffuse>0.8 0.3 0.1 1</diffuse>")
    path = tmp_path / "coloured.world"
    path.write_text(text)
    world = load_world(str(path))
    camera = CameraModel(640, 480, 1.047, 0.1, 20.0)
    fast = raycam.RayCamera(world, camera)
    slow = raycam.RayCamera(world, camera, use_kernel=False)
    assert fast.channels == 3
    # facing cylinder_1 (3.49, -0.02, radius 0.5) from the base, and around it
    seen = 0
    for eye, yaw in [((0.0, 0.0, 0.3), 0.0), ((1.5, 1.0, 0.3), -0.5), ((2.0, -1.5, 0.6), 0.8)]:
        rgb_a, depth_a = fast.render(eye, yaw)
        rgb_b, depth_b = slow.render(eye, yaw)
        assert np.array_equal(rgb_a, rgb_b)
        assert np.array_equal(depth_a, depth_b, equal_nan=True)
        px = rgb_a.reshape(-1, 3).astype(int)
        seen += int(((px[:, 0] > px[:, 1] + 40) & (px[:, 1] > px[:, 2] + 20)).sum())
    assert seen > 1000                     # the coloured sides are in the pictures
