"""Tests of apf_explorer.sim.world: the shipped world built into PyBullet, seen by a camera.

The camera is the original's (640 x 480, horizontal FOV 1.047 rad, clip 0.1..20 m). Each
marker must be read with its own id from 1.5 m in front, upright and not mirrored (the
corners OpenCV returns start at the marker's top-left and go clockwise), and the wall
texture must not produce detections. The same check runs with the EGL (OpenGL) renderer
in a child process when that plugin loads on this machine (run this file as a script
with --egl to see it).
"""
import json
import math
import os
import subprocess
import sys

import cv2
import numpy as np
import pybullet
import pytest

import apf_explorer
from apf_explorer.sim.world import build_world
from apf_explorer.worlds import textures
from apf_explorer.worlds.sdf_reader import load_world

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ROOMS = os.path.join(ROOT, "worlds", "rooms.world")

WIDTH, HEIGHT, HFOV, NEAR, FAR = 640, 480, 1.047, 0.1, 20.0   # the original camera
VFOV_DEG = math.degrees(2.0 * math.atan(math.tan(HFOV / 2.0) * HEIGHT / WIDTH))
FOCAL_PX = (WIDTH / 2.0) / math.tan(HFOV / 2.0)
MARKER_SIZE = 0.09          # [m] printed side in rooms.world
EGL_TAG = "egl survey: "     # marks the child's result among the renderer's own output
WALL_STD_RANGE = (3.0, 25.0)  # [grey levels] of a rendered wall: uneven, low contrast
WALL_MAX_SPREAD = 80.0       # [grey levels] 1st to 99th percentile (a marker spans ~160)
SIDE_TOL = 0.15             # relative error of the marker's side in pixels (corner rounding)

# id -> (camera eye, target): 1.5 m in front of the marker, looking at it.
MARKER_VIEWS = {
    582: ((7.5, -8.4, 0.2), (7.5, -9.9, 0.2)),
    26: ((-7.5, -8.4, 0.2), (-7.5, -9.9, 0.2)),
    8: ((6.6, 3.0, 0.17), (5.1, 3.0, 0.17)),
}
# Views of textured walls without a marker: across a room, close up, oblique, a corner.
WALL_VIEWS = [
    ((0.0, 0.0, 0.2), (0.0, -9.9, 0.2)),
    ((0.0, -8.5, 1.0), (0.0, -9.9, 1.0)),
    ((-8.5, 5.0, 1.4), (-9.9, 5.0, 1.4)),
    ((7.5, 5.0, 0.5), (9.9, 8.0, 0.5)),
    ((-3.0, 8.0, 1.0), (-6.0, 9.9, 1.0)),
]


def render(client, eye, target, renderer=pybullet.ER_TINY_RENDERER):
    """RGB image (H x W x 3 uint8) from a camera at ``eye`` looking at ``target``."""
    view = pybullet.computeViewMatrix(eye, target, (0, 0, 1), physicsClientId=client)
    projection = pybullet.computeProjectionMatrixFOV(VFOV_DEG, WIDTH / HEIGHT, NEAR, FAR,
                                                     physicsClientId=client)
    _, _, rgba, _, _ = pybullet.getCameraImage(WIDTH, HEIGHT, view, projection,
                                               renderer=renderer, physicsClientId=client)
    return np.reshape(np.asarray(rgba, dtype=np.uint8), (HEIGHT, WIDTH, 4))[:, :, :3]


def detect(rgb):
    """[(id, 4x2 corners)] of the DICT_ARUCO_ORIGINAL markers OpenCV finds in ``rgb``."""
    detector = cv2.aruco.ArucoDetector(
        cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_ARUCO_ORIGINAL),
        cv2.aruco.DetectorParameters())
    corners, ids, _ = detector.detectMarkers(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    if ids is None:
        return []
    return [(int(i), c.reshape(4, 2)) for i, c in zip(ids.ravel(), corners)]


def survey(client, renderer):
    """What the camera reads in every test view: {'markers': {id: [...]}, 'walls': [...]}"""
    found = {"markers": {}, "walls": []}
    for marker_id, (eye, target) in MARKER_VIEWS.items():
        found["markers"][marker_id] = [(i, c.tolist())
                                       for i, c in detect(render(client, eye, target, renderer))]
    for eye, target in WALL_VIEWS:
        found["walls"].append([i for i, _ in detect(render(client, eye, target, renderer))])
    return found


def check_marker_view(marker_id, detections):
    """One detection of marker_id, upright, unmirrored, of the expected size."""
    assert [i for i, _ in detections] == [marker_id]
    tl, tr, br, bl = np.asarray(detections[0][1])
    assert tl[0] < tr[0] and bl[0] < br[0] and tl[1] < bl[1] and tr[1] < br[1]
    eye, target = MARKER_VIEWS[marker_id]
    distance = math.dist(eye, target) - 0.002          # the printed face is 2 mm proud
    expected = FOCAL_PX * MARKER_SIZE / distance
    assert abs(np.linalg.norm(tr - tl) / expected - 1.0) < SIDE_TOL


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return str(tmp_path_factory.mktemp("world_cache"))


@pytest.fixture(scope="module")
def built(cache_dir):
    client = pybullet.connect(pybullet.DIRECT)
    try:
        yield build_world(client, load_world(ROOMS), cache_dir)
    finally:
        pybullet.disconnect(client)


@pytest.fixture(scope="module")
def tiny_survey(built):
    return survey(built.client_id, pybullet.ER_TINY_RENDERER)


@pytest.mark.parametrize("marker_id", sorted(MARKER_VIEWS))
def test_marker_is_read_from_the_front(tiny_survey, marker_id):
    check_marker_view(marker_id, tiny_survey["markers"][marker_id])


def test_wall_texture_gives_no_detections(tiny_survey):
    assert tiny_survey["walls"] == [[] for _ in WALL_VIEWS]


def test_bodies(built):
    client = built.client_id
    assert len(built.body_ids) == 1 + 17 + 3 + 3        # a body per visual/collision pair
    assert {built.body_models[b] for b in built.marker_bodies.values()} == {
        "aruco_582", "aruco_26", "aruco_8"}
    assert built.body_models[built.ground_id] == "ground_plane"
    top = pybullet.getAABB(built.ground_id, physicsClientId=client)[1][2]
    assert top == pytest.approx(0.0, abs=0.01)           # AABB margin
    hit = pybullet.rayTest((1, 1, 1), (1, 1, -1), physicsClientId=client)[0]
    assert hit[0] == built.ground_id and hit[3][2] == pytest.approx(0.0, abs=1e-6)
    hit = pybullet.rayTest((2, 0, 0.2), (2, -20, 0.2), physicsClientId=client)[0]
    assert built.body_models[hit[0]] == "wall_south_2"
    assert hit[3][1] == pytest.approx(-9.9, abs=1e-6)
    for body in built.body_ids:
        assert pybullet.getDynamicsInfo(body, -1, physicsClientId=client)[0] == 0.0  # static


def test_walls_look_uneven_and_low_contrast(built):
    for eye, target in WALL_VIEWS[1:3]:             # close-ups: the wall fills the image
        grey = render(built.client_id, eye, target).mean(axis=2)
        assert WALL_STD_RANGE[0] < grey.std() < WALL_STD_RANGE[1]
        assert np.percentile(grey, 99) - np.percentile(grey, 1) < WALL_MAX_SPREAD


def test_wall_texture_is_deterministic_and_seamless():
    tile = textures.wall_texture()
    assert tile.shape == (512, 512, 3) and tile.dtype == np.uint8
    assert np.array_equal(tile, textures.wall_texture())
    assert np.array_equal(tile[:, :, 0], tile[:, :, 2])               # grey
    grey = tile[:, :, 0].astype(float)
    assert abs(grey.mean() - 128.0) < 2.0 and 8.0 < grey.std() < 20.0
    inside = np.abs(np.diff(grey, axis=0)).mean()
    for wrap in (np.abs(grey[0] - grey[-1]), np.abs(grey[:, 0] - grey[:, -1])):
        assert wrap.mean() < 1.5 * inside                              # no seam


def test_marker_plate_texture():
    plate = textures.marker_plate_texture("DICT_ARUCO_ORIGINAL", 582, 0.09, (0.2, 0.2))
    height, width = plate.shape[:2]
    assert width % 4 == 0 and height % 4 == 0                          # OpenGL row alignment
    ink = np.argwhere(plate[:, :, 0] < 128)
    (top, left), (bottom, right) = ink.min(axis=0), ink.max(axis=0) + 1
    assert (right - left) / width == pytest.approx(0.45, abs=0.005)    # 0.09 m of 0.2 m
    assert (top, left) == (height - bottom, width - right)             # centred
    assert [i for i, _ in detect(plate)] == [582]


def test_rebuild_reuses_the_cache(built, cache_dir):
    before = {name: os.stat(os.path.join(cache_dir, name)).st_mtime_ns
              for name in os.listdir(cache_dir)}
    client = pybullet.connect(pybullet.DIRECT)
    try:
        again = build_world(client, load_world(ROOMS), cache_dir)
    finally:
        pybullet.disconnect(client)
    after = {name: os.stat(os.path.join(cache_dir, name)).st_mtime_ns
             for name in os.listdir(cache_dir)}
    assert after == before and len(again.body_ids) == len(built.body_ids)


QUADRANTS = {"red": (255, 0, 0), "green": (0, 255, 0), "blue": (0, 0, 255),
             "yellow": (255, 255, 0)}


def test_image_texture_is_upright_and_unmirrored_on_every_side(tmp_path):
    """An image file on a box, seen from outside each side face: top-left stays top-left.

    The image is 30 px wide (not a multiple of 4), so the aligned copy is exercised too.
    """
    image = np.zeros((20, 30, 3), np.uint8)
    image[:10, :15], image[:10, 15:] = QUADRANTS["red"], QUADRANTS["green"]
    image[10:, :15], image[10:, 15:] = QUADRANTS["blue"], QUADRANTS["yellow"]
    textures.write_png(str(tmp_path / "quadrants.png"), image)
    (tmp_path / "box.world").write_text("""<?xml version="1.0"?>
<sdf version="1.6"><world name="t"><model name="box"><static>true</static>
  <pose>0 0 1 0 0 0.3</pose><link name="l"><visual name="v">
  <geometry><box><size>1 1 1</size></box></geometry>
  <material><pbr><metal><albedo_map>quadrants.png</albedo_map></metal></pbr></material>
</visual></link></model></world></sdf>""")
    client = pybullet.connect(pybullet.DIRECT)
    try:
        build_world(client, load_world(str(tmp_path / "box.world")), str(tmp_path / "cache"))
        for angle in np.arange(4) * math.pi / 2 + 0.3:         # the four side faces
            eye = (1.2 * math.cos(angle), 1.2 * math.sin(angle), 1.0)
            rgb = render(client, eye, (0, 0, 1))
            # the face spans about +-200 px around the image centre at 0.7 m
            seen = [tuple(rgb[240 + dy, 320 + dx] > 40)
                    for dy, dx in ((-100, -100), (-100, 100), (100, -100), (100, 100))]
            expected = [tuple(np.array(QUADRANTS[c]) > 40)
                        for c in ("red", "green", "blue", "yellow")]
            assert seen == expected, angle
    finally:
        pybullet.disconnect(client)


def egl_survey(cache_dir):
    """survey() with the EGL renderer; None when the plugin does not load here."""
    import pkgutil
    client = pybullet.connect(pybullet.DIRECT)
    try:
        loader = pkgutil.get_loader("eglRenderer")
        if loader is None or pybullet.loadPlugin(loader.get_filename(), "_eglRendererPlugin",
                                                 physicsClientId=client) < 0:
            return None
        build_world(client, load_world(ROOMS), cache_dir)
        return survey(client, pybullet.ER_BULLET_HARDWARE_OPENGL)
    finally:
        pybullet.disconnect(client)


def test_egl_renderer_reads_the_markers_too(cache_dir):
    """In a child process: a renderer crash must fail this test, not kill the session."""
    env = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(apf_explorer.__file__)))
    done = subprocess.run([sys.executable, os.path.abspath(__file__), "--egl", cache_dir],
                          env=env, capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = [line for line in done.stdout.splitlines() if line.startswith(EGL_TAG)]
    assert len(lines) == 1, done.stdout[-2000:]
    result = json.loads(lines[0][len(EGL_TAG):])
    if result is None:
        pytest.skip("the EGL renderer plugin does not load on this machine")
    for marker_id in MARKER_VIEWS:
        check_marker_view(marker_id, result["markers"][str(marker_id)])
    assert result["walls"] == [[] for _ in WALL_VIEWS]


if __name__ == "__main__":
    if sys.argv[1:2] == ["--egl"]:
        print(EGL_TAG + json.dumps(egl_survey(sys.argv[2])))
