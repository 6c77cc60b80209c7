"""The ROS-free ArUco detector (apf_explorer.vision.detector) on synthetic OpenCV images.

Markers of DICT_ARUCO_ORIGINAL on a white plate are projected with a pinhole camera (the
simulator's: 640 x 480, hfov 1.047 rad) onto a low-contrast grey noise background like the
simulated walls, at known poses; the detector must read the ids, nothing on a bare
background, and recover the distance within 5 % (issue 4).
"""
import functools
import math
import os

import cv2
import numpy as np
import pytest
import yaml

from apf_explorer.vision import detector as D

WIDTH, HEIGHT, HFOV = 640, 480, 1.047
FX = (WIDTH / 2.0) / math.tan(HFOV / 2.0)
K = np.array([[FX, 0.0, (WIDTH - 1) / 2.0], [0.0, FX, (HEIGHT - 1) / 2.0], [0.0, 0.0, 1.0]])
P = np.hstack([K, np.zeros((3, 1))])
INTRINSICS = D.Intrinsics.from_camera_info(K.ravel(), [0.0] * 5, P.ravel(), WIDTH, HEIGHT)
MARKER = 0.09        # [m] printed side
PLATE = 0.2          # [m] white plate side
POSE_TOLERANCE = 0.05  # issue 4: pose of a synthetic marker within 5 %
CONFIG = os.path.join(os.path.dirname(__file__), "..", "..", "config", "aruco.yaml")


@functools.lru_cache(maxsize=None)
def _background(seed, mean, spread):
    rng = np.random.default_rng(seed)
    img = np.zeros((HEIGHT, WIDTH))
    for cells, weight in ((16, 1.0), (64, 0.6), (320, 0.4)):   # blotches to fine grain
        small = rng.standard_normal((cells * HEIGHT // WIDTH, cells))
        img += weight * cv2.resize(small, (WIDTH, HEIGHT), interpolation=cv2.INTER_CUBIC)
    img = mean + spread * (img - img.mean()) / img.std()
    return np.clip(img, 0, 255).astype(np.uint8)


def background(seed=0, mean=128.0, spread=14.0):
    """Low-contrast grey noise with blotches at several scales (like the wall texture)."""
    return _background(seed, mean, spread).copy()


def plate_texture(marker_id, px_per_cell=20):
    """The marker (7 x 7 cells) centred on a white plate, as a square uint8 image."""
    dictionary = D.get_dictionary("DICT_ARUCO_ORIGINAL")
    marker_px = 7 * px_per_cell
    plate_px = int(round(marker_px * PLATE / MARKER))
    plate = np.full((plate_px, plate_px), 255, np.uint8)
    off = (plate_px - marker_px) // 2
    plate[off:off + marker_px, off:off + marker_px] = cv2.aruco.generateImageMarker(
        dictionary, marker_id, marker_px)
    return plate, plate_px * MARKER / marker_px   # image, plate side [m] actually drawn


def rotation(roll_deg=0.0, pitch_deg=0.0, yaw_deg=0.0):
    """Marker orientation in the camera frame: facing the camera (marker z towards it),
    then rotated about the camera's x (roll), y (pitch) and the marker normal (yaw)."""
    facing = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])  # marker x right, y up
    rx, _ = cv2.Rodrigues(np.array([math.radians(roll_deg), 0, 0]))
    ry, _ = cv2.Rodrigues(np.array([0, math.radians(pitch_deg), 0]))
    rz, _ = cv2.Rodrigues(np.array([0, 0, math.radians(yaw_deg)]))
    return rx @ ry @ facing @ rz


def render(marker_id, distance, rot=None, offset=(0.0, 0.0), noise=0.0, seed=0,
           contrast=1.0):
    """Grey image of the plate at ``distance`` [m] straight ahead (plus ``offset`` [m] in
    x, y), orientation ``rot``; returns (image, true translation)."""
    rot = rotation() if rot is None else rot
    tex, plate_side = plate_texture(marker_id)
    h = plate_side / 2.0
    corners3 = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]])
    tvec = np.array([offset[0], offset[1], distance])
    pts = (rot @ corners3.T).T + tvec
    img_pts = (K @ pts.T).T
    img_pts = (img_pts[:, :2] / img_pts[:, 2:]).astype(np.float32)
    n = tex.shape[0] - 1
    src = np.float32([[0, 0], [n, 0], [n, n], [0, n]])
    H = cv2.getPerspectiveTransform(src, img_pts)
    grey = (128 + (tex.astype(float) - 128) * contrast).clip(0, 255).astype(np.uint8)
    warped = cv2.warpPerspective(grey, H, (WIDTH, HEIGHT), flags=cv2.INTER_AREA)
    mask = cv2.warpPerspective(np.full_like(tex, 255), H, (WIDTH, HEIGHT),
                               flags=cv2.INTER_LINEAR)
    img = background(seed).astype(float)
    alpha = mask.astype(float) / 255.0
    img = img * (1 - alpha) + warped.astype(float) * alpha
    if noise:
        img += np.random.default_rng(seed + 100).normal(0.0, noise, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8), tvec


@pytest.fixture(scope="module")
def detector():
    return D.MarkerDetector("DICT_ARUCO_ORIGINAL", MARKER)


@pytest.mark.parametrize("marker_id", [8, 26, 582])
@pytest.mark.parametrize("distance,roll,pitch,yaw,noise", [
    (0.6, 0, 0, 0, 0.0),        # large, upright
    (1.5, 0, 0, 35, 3.0),       # rotated in plane, noisy
    (2.5, 10, 30, 200, 3.0),    # small (~20 px), tilted, upside down, noisy
    (1.0, -20, -45, 90, 5.0),   # strongly off axis, noisy
])
def test_reads_ids_scaled_rotated_noisy(detector, marker_id, distance, roll, pitch, yaw, noise):
    img, _ = render(marker_id, distance, rotation(roll, pitch, yaw), offset=(0.1, -0.05),
                    noise=noise, seed=marker_id)
    assert [d.id for d in detector.detect(img)] == [marker_id]


def test_three_markers_in_one_image(detector):
    img = background(3)
    for i, (marker_id, dx) in enumerate(((8, -0.35), (26, 0.0), (582, 0.35))):
        one, _ = render(marker_id, 1.2, rotation(0, 0, 40 * i), offset=(dx, 0.0), seed=3)
        inside = np.abs(np.arange(WIDTH) - (K[0, 2] + FX * dx / 1.2)) < 60
        img[:, inside] = one[:, inside]
    assert [d.id for d in detector.detect(img)] == [8, 26, 582]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bare_textured_background_gives_nothing(detector, seed):
    img = background(seed)
    assert detector.detect(img, INTRINSICS) == []
    # a white plate without a marker on it is not a marker either
    plate = img.copy()
    plate[200:280, 280:360] = 250
    assert detector.detect(plate, INTRINSICS) == []


@pytest.mark.parametrize("distance,roll,pitch,yaw,offset", [
    (0.5, 0, 0, 0, (0.0, 0.0)),
    (1.0, 0, 25, 10, (0.1, 0.05)),
    (1.5, 15, -30, 0, (-0.2, 0.0)),
    (2.5, 0, 0, 0, (0.0, 0.1)),
])
def test_pose_of_a_marker_at_a_known_distance(detector, distance, roll, pitch, yaw, offset):
    rot = rotation(roll, pitch, yaw)
    img, tvec = render(582, distance, rot, offset=offset, noise=2.0)
    found = detector.detect(img, INTRINSICS)
    assert [d.id for d in found] == [582]
    position = np.array(found[0].position)
    assert np.linalg.norm(position) == pytest.approx(np.linalg.norm(tvec), rel=POSE_TOLERANCE)
    assert np.linalg.norm(position - tvec) < POSE_TOLERANCE * np.linalg.norm(tvec)
    # the marker's z axis (out of its face) within 10 degrees of the truth
    q = found[0].quaternion
    z = np.array(D.rotate(q, (0.0, 0.0, 1.0)))
    assert math.degrees(math.acos(np.clip(z @ rot[:, 2], -1, 1))) < 10.0


def test_detection_without_intrinsics_has_no_pose(detector):
    img, _ = render(26, 1.0)
    (det,) = detector.detect(img)
    assert det.id == 26 and det.position is None and det.quaternion is None
    assert det.corners.shape == (4, 2)


def test_result_and_debug_images(detector):
    img, _ = render(8, 1.0)
    rgb = np.repeat(img[:, :, None], 3, axis=2)
    found = detector.detect(img, INTRINSICS)
    drawn = detector.draw(rgb, found, INTRINSICS)
    assert drawn.shape == rgb.shape and drawn.dtype == np.uint8
    green = (drawn[:, :, 1] > 200) & (drawn[:, :, 0] < 50) & (drawn[:, :, 2] < 50)
    assert green.sum() > 100                      # the outline
    red = (drawn[:, :, 0] > 200) & (drawn[:, :, 1] < 50) & (drawn[:, :, 2] < 50)
    assert red.sum() > 10                         # the x axis, red in rgb
    assert np.array_equal(detector.draw(rgb, [], INTRINSICS), rgb)
    debug = detector.threshold_image(img)
    assert debug.shape == img.shape and set(np.unique(debug)) <= {0, 255}
    # the marker's black border is "dark" (255) in the threshold image somewhere near it
    x, y = found[0].corners.mean(axis=0).astype(int)
    assert debug[y - 40:y + 40, x - 40:x + 40].max() == 255


# -- image conversion ---------------------------------------------------------------------

def test_decode_rgb_bgr_rgba_mono_and_padding():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (4, 5, 3), dtype=np.uint8)
    gray_ref = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    g, c = D.decode_image("rgb8", 5, 4, 15, rgb.tobytes())
    assert np.array_equal(c, rgb) and np.array_equal(g, gray_ref)
    g, c = D.decode_image("bgr8", 5, 4, 15, rgb[:, :, ::-1].tobytes())
    assert np.array_equal(c, rgb)
    rgba = np.dstack([rgb, np.full((4, 5), 7, np.uint8)])
    assert np.array_equal(D.decode_image("rgba8", 5, 4, 20, rgba.tobytes())[1], rgb)
    bgra = np.dstack([rgb[:, :, ::-1], np.full((4, 5), 7, np.uint8)])
    assert np.array_equal(D.decode_image("bgra8", 5, 4, 20, bgra.tobytes())[1], rgb)
    # rows padded to 8 bytes
    padded = np.zeros((4, 8), np.uint8)
    padded[:, :5] = gray_ref
    g, c = D.decode_image("mono8", 5, 4, 8, padded.tobytes())
    assert c is None and np.array_equal(g, gray_ref)
    # 16 bit grey keeps the top byte, little and big endian
    words = gray_ref.astype(np.uint16) * 256 + 3
    assert np.array_equal(D.decode_image("mono16", 5, 4, 10, words.astype("<u2").tobytes())[0],
                          gray_ref)
    assert np.array_equal(D.decode_image("16UC1", 5, 4, 10, words.astype(">u2").tobytes(),
                                         is_bigendian=1)[0], gray_ref)


@pytest.mark.parametrize("encoding,width,height,step,size,error", [
    ("yuv422", 4, 4, 8, 32, D.UnsupportedEncoding),
    ("32FC1", 4, 4, 16, 64, D.UnsupportedEncoding),
    ("rgb8", 4, 4, 12, 47, D.ImageError),        # data one byte short
    ("rgb8", 4, 4, 11, 64, D.ImageError),        # step shorter than a row
    ("rgb8", 0, 4, 12, 48, D.ImageError),        # empty
    ("mono8", 640, 480, 640, 0, D.ImageError),
])
def test_decode_refuses_malformed(encoding, width, height, step, size, error):
    with pytest.raises(error):
        D.decode_image(encoding, width, height, step, bytes(size))


def test_encode_round_trip():
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, (3, 4, 3), dtype=np.uint8)
    f = D.encode_image(rgb)
    assert (f["encoding"], f["width"], f["height"], f["step"]) == ("rgb8", 4, 3, 12)
    assert np.array_equal(D.decode_image(f["encoding"], f["width"], f["height"], f["step"],
                                         f["data"])[1], rgb)
    f = D.encode_image(rgb[:, :, 0])
    assert (f["encoding"], f["step"]) == ("mono8", 4)
    with pytest.raises(ValueError):
        D.encode_image(np.zeros((2, 2, 2), np.uint8))


# -- configuration ------------------------------------------------------------------------

def test_bad_settings_are_refused_with_their_name():
    with pytest.raises(D.DetectorConfigError, match="dictionary"):
        D.MarkerDetector("DICT_NOPE")
    with pytest.raises(D.DetectorConfigError, match="marker_size"):
        D.MarkerDetector(marker_size=0.0)
    with pytest.raises(D.DetectorConfigError, match="corner_refinement"):
        D.MarkerDetector(corner_refinement="FAST")
    with pytest.raises(D.DetectorConfigError, match="adaptive_thresh_win_size_min"):
        D.MarkerDetector(adaptive_thresh_win_size_min=31, adaptive_thresh_win_size_max=5)
    with pytest.raises(D.DetectorConfigError, match="min_marker_perimeter_rate"):
        D.MarkerDetector(min_marker_perimeter_rate=0.5, max_marker_perimeter_rate=0.4)
    with pytest.raises(D.DetectorConfigError, match="no_such_setting"):
        D.MarkerDetector(no_such_setting=1)


def test_settings_reach_opencv():
    det = D.MarkerDetector(corner_refinement="CONTOUR", adaptive_thresh_win_size_max=41,
                           min_marker_perimeter_rate=0.02)
    p = det.parameters
    assert p.cornerRefinementMethod == cv2.aruco.CORNER_REFINE_CONTOUR
    assert p.adaptiveThreshWinSizeMax == 41
    assert p.minMarkerPerimeterRate == pytest.approx(0.02)


def test_config_yaml_matches_the_code_defaults():
    """config/aruco.yaml documents the defaults: both must say the same."""
    with open(CONFIG) as f:
        cfg = yaml.safe_load(f)
    for name, default in D.DETECTOR_DEFAULTS.items():
        assert name in cfg, name
        assert cfg[name] == pytest.approx(default) if isinstance(default, float) \
            else cfg[name] == default, name
    assert cfg["dictionary"] == D.DEFAULT_DICTIONARY


def test_camera_info_intrinsics():
    i = D.Intrinsics.from_camera_info(K.ravel(), [0.1, 0, 0, 0, 0], P.ravel(), WIDTH, HEIGHT)
    assert np.allclose(i.camera_matrix, K) and not i.dist_coeffs.any()
    i = D.Intrinsics.from_camera_info(K.ravel(), [0.1, 0, 0, 0, 0], P.ravel(), WIDTH, HEIGHT,
                                      rectified=False)
    assert i.dist_coeffs[0] == pytest.approx(0.1)
    with pytest.raises(ValueError, match="calibrated"):
        D.Intrinsics.from_camera_info([0.0] * 9, [], [0.0] * 12, WIDTH, HEIGHT)
    with pytest.raises(ValueError):
        D.Intrinsics.from_camera_info(K.ravel(), [], [1.0] * 5, WIDTH, HEIGHT)


# -- rotations ----------------------------------------------------------------------------

def test_quaternion_from_matrix_and_compose():
    rng = np.random.default_rng(2)
    for _ in range(20):
        rot, _ = cv2.Rodrigues(rng.uniform(-3, 3, 3))
        q = D.quaternion_from_matrix(rot)
        for axis in np.eye(3):
            assert np.allclose(D.rotate(q, axis), rot @ axis, atol=1e-9)
    # the optical frame of the simulator's camera seen from robot_footprint: rpy
    # (-pi/2, 0, -pi/2) 0.2 m ahead, 0.1 m up; a point 1.5 m ahead of the lens (optical z)
    # is 1.7 m ahead of robot_footprint
    rot = np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])
    q = D.quaternion_from_matrix(rot)
    pos, orient = D.compose((0.2, 0.0, 0.1), q, (0.0, 0.0, 1.5), (0.0, 0.0, 0.0, 1.0))
    assert np.allclose(pos, (1.7, 0.0, 0.1))
    assert np.allclose(orient, q)


# -- benchmark geometry and bookkeeping (apf_explorer.bench.aruco_range) ------------------

def test_bench_view_pose_and_ranges():
    from apf_explorer.bench import aruco_range as R
    # marker 582 faces +y: head-on from 1.5 m the robot stands 1.7 m away, facing -y
    x, y, yaw = R.view_pose((7.5, -9.9, 0.2), (0.0, 1.0, 0.0), 1.5, 0.0)
    assert (x, y, yaw) == pytest.approx((7.5, -9.9 + 1.7, -math.pi / 2))
    # 30 deg towards the marker's right seen from the front (-x for a +y normal)
    x, y, yaw = R.view_pose((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 2.0, math.radians(30))
    cam = np.array([x + 0.2 * math.cos(yaw), y + 0.2 * math.sin(yaw)])
    assert cam == pytest.approx([-1.0, math.sqrt(3.0)])
    assert math.atan2(-cam[1], -cam[0]) == pytest.approx(yaw)
    results = [R.DistanceResult(d, h, 10) for d, h in ((0.5, 10), (0.75, 9), (1.0, 8),
                                                       (1.25, 10), (1.5, 3))]
    sweep = R.Sweep(8, 0.0, results, "test")
    assert sweep.reliable_range(9) == 0.75 and sweep.farthest_read(9) == 1.25
    assert R.Sweep(8, 0.0, results[2:3], "test").reliable_range(9) is None
    assert R.summary_ms([0.001, 0.003])["mean"] == pytest.approx(2.0)


# -- cost settings --------------------------------------------------------------------------

@pytest.mark.parametrize("marker_id", [8, 26, 582])
@pytest.mark.parametrize("distance", [0.4, 1.5, 3.5])
def test_one_threshold_pass_reads_large_and_small_markers(detector, marker_id, distance):
    """The shipped settings threshold once (window 3 px): the marker's outline is found
    from close up (large uniform cells) to 3.5 m (2 px cells, bench/aruco_range's head-on
    range)."""
    p = detector.parameters
    assert p.adaptiveThreshWinSizeMin == p.adaptiveThreshWinSizeMax == 3
    img, tvec = render(marker_id, distance, seed=marker_id)
    found = detector.detect(img, INTRINSICS)
    assert [d.id for d in found] == [marker_id]
    assert np.linalg.norm(found[0].tvec) == pytest.approx(np.linalg.norm(tvec),
                                                          rel=POSE_TOLERANCE)


def test_opencv_threads():
    before = cv2.getNumThreads()
    try:
        assert D.set_opencv_threads(1) == 1 == cv2.getNumThreads()
        assert D.set_opencv_threads(0) >= 1          # OpenCV's default: one per core
        with pytest.raises(D.DetectorConfigError, match="opencv_threads"):
            D.set_opencv_threads(-1)
    finally:
        cv2.setNumThreads(before)


def test_node_parameters_default_to_the_yaml_and_refuse_bad_threads():
    """The node's ~param defaults (code) and config/aruco.yaml say the same; a negative
    ~opencv_threads stops the node with a line naming it."""
    from apf_explorer import params
    from apf_explorer.vision.node import read_params
    with open(CONFIG) as f:
        cfg = yaml.safe_load(f)
    from_yaml = read_params(lambda name, default: cfg.get(name.lstrip("~"), default))
    from_code = read_params(lambda name, default: default)
    assert from_yaml == from_code
    assert from_code[0]["opencv_threads"] == 1
    with pytest.raises(params.ParamError, match="opencv_threads"):
        read_params(lambda name, default: -1 if name == "~opencv_threads" else default)


def test_node_converts_a_repeated_camera_info_once(monkeypatch):
    """The camera sends the same camera_info with every frame: the node converts it once,
    and again only when it changes; a refused one is not remembered as converted."""
    import threading
    import types
    from apf_explorer.vision import node as N
    calls = []
    real = N.Intrinsics.from_camera_info

    def counting(*args):
        calls.append(args)
        return real(*args)
    monkeypatch.setattr(N.Intrinsics, "from_camera_info", counting)
    monkeypatch.setattr(N.rospy, "loginfo", lambda *a, **k: None)
    monkeypatch.setattr(N.rospy, "logwarn_throttle", lambda *a, **k: None)
    pub = types.SimpleNamespace(cfg={"image_is_rectified": True}, warn_period=5.0,
                                _info_key=None, _info_lock=threading.Lock(),
                                _intrinsics=None, _info_error=None, _info_topic="camera_info")

    def info(fx):
        k = [fx, 0.0, 319.5, 0.0, fx, 239.5, 0.0, 0.0, 1.0]
        return types.SimpleNamespace(width=WIDTH, height=HEIGHT, K=tuple(k), D=(0.0,) * 5,
                                     P=tuple(k[:3] + [0.0] + k[3:6] + [0.0] + k[6:] + [0.0]))
    for _ in range(3):
        N.ArucoMarkerPublisher._on_info(pub, info(FX))
    assert len(calls) == 1 and pub._intrinsics.camera_matrix[0, 0] == pytest.approx(FX)
    N.ArucoMarkerPublisher._on_info(pub, info(2 * FX))
    assert len(calls) == 2 and pub._intrinsics.camera_matrix[0, 0] == pytest.approx(2 * FX)
    for _ in range(2):
        N.ArucoMarkerPublisher._on_info(pub, info(0.0))    # uncalibrated: refused each time
    assert len(calls) == 4 and pub._info_error
    assert pub._intrinsics.camera_matrix[0, 0] == pytest.approx(2 * FX)
