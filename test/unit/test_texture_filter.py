"""The ray-cast camera's filtered texture sampling (trilinear and anisotropic) (sim/raycam.py, ``texture_filter``)
against PyBullet's TinyRenderer.

TinyRenderer samples textures nearest-texel (bullet3 examples/TinyRenderer/model.cpp,
Model::diffuse: one texel, no mip levels) with one sample per pixel, and raycam's
``nearest`` reproduces it pixel for pixel (test_raycam). What a filtering renderer
approximates is the average of the scene over each pixel's area: that reference is
TinyRenderer rendered SUPERSAMPLE times finer in both directions and averaged over each
pixel's SUPERSAMPLE x SUPERSAMPLE block. A patch of the robot's camera (its focal
length, PATCH pixels around the optical axis) looks at marker 582 of rooms.world from
several distances and angles; over the plate (the marker and its white backing) the
trilinear image must be nearer that reference than the nearest-texel image is.

Bounds from what was measured when the test was written (SUPERSAMPLE 8), as the ratio
trilinear / nearest of the mean absolute difference over the plate: head-on beyond 1 m
0.45 to 0.67; oblique (30 to 60 degrees) 0.93 to 1.16, since the trilinear level is
isotropic (OpenGL's log2 of the larger footprint: the column's, shortened by the angle)
and blurs along the rows as much as across; 2.4 at 1.0 m head-on, where the marker's
cells fall on whole pixels so that nearest is nearly exact, while the trilinear level
blurs over about 1.5 pixels; over all views the summed differences 0.89.
"""
import math
import os

import numpy as np
import pybullet
import pytest

from apf_explorer.sim import raycam
from apf_explorer.sim.renderer import PyBulletCamera
from apf_explorer.worlds.sdf_reader import load_world
from apf_explorer.sim.sensors import CameraModel
from apf_explorer.sim.world import build_world

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ROOMS = os.path.join(ROOT, "worlds", "rooms.world")
ROBOT_CAMERA = CameraModel()       # 640 x 480, hfov 1.047 rad: its focal length
PATCH = (160, 120)                 # [px] the patch rendered around the optical axis
SUPERSAMPLE = 8                    # reference: TinyRenderer this many times finer
MARKER_CENTRE = (7.5, -9.9, 0.2)   # [m] marker 582 (rooms.world), facing +y
# (distance [m], angle off the marker's normal [deg]) of the views
VIEWS = ((1.0, 0.0), (1.5, 0.0), (2.0, 0.0), (3.0, 0.0), (2.0, 45.0), (3.0, -30.0),
         (1.5, 60.0))
HEAD_ON_RATIO = 0.8                # head-on beyond 1 m: trilinear / nearest below this
OBLIQUE_RATIO = 1.3                # off the normal (isotropic level: see above)
CLOSE_RATIO = 3.0                  # the 1.0 m head-on view, where nearest is nearly exact
TOTAL_RATIO = 0.95                 # summed over all views (0.89 measured)
# anisotropic (rip maps), measured when it was written: head-on 0.48-0.61 of nearest
# beyond 1 m, 2.06 at 1.0 m; off axis 0.53-0.84 (trilinear 0.93-1.29); summed 0.67
EXTRA_OBLIQUE = ((1.5, 75.0), (1.0, 60.0))
ANISO_OBLIQUE_RATIO = 0.95         # off the normal: anisotropic / nearest below this
ANISO_TOTAL_RATIO = 0.8            # summed over the views
PLATE_LEVEL = 150                  # grey levels above the wall's (mean 128, sd 14 before
                                   # shading): the plate's white (and the marker inside)


def patch_camera(scale):
    """The robot camera's focal length on a PATCH-sized image, ``scale`` times finer."""
    width = PATCH[0]
    hfov = 2.0 * math.atan((width / 2.0) / ROBOT_CAMERA.fx)
    return CameraModel(width * scale, PATCH[1] * scale, hfov, ROBOT_CAMERA.near,
                       ROBOT_CAMERA.far)


def pose(distance, angle_deg):
    """(eye, target, up) of a level camera at the marker's height looking at its centre."""
    a = math.radians(angle_deg)
    centre = np.array(MARKER_CENTRE) + (0.0, 0.001, 0.0)      # the plate's front face
    eye = centre + distance * np.array([math.sin(a), math.cos(a), 0.0])
    return eye, centre, np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def renderers(tmp_path_factory):
    world = load_world(ROOMS)
    client = pybullet.connect(pybullet.DIRECT)
    try:
        build_world(client, world, str(tmp_path_factory.mktemp("filter_world_cache")))
        small = patch_camera(1)
        yield (PyBulletCamera(client, patch_camera(SUPERSAMPLE)),
               {name: raycam.RayCamera(world, small, texture_filter=name)
                for name in raycam.TEXTURE_FILTERS})
    finally:
        pybullet.disconnect(client)


def area_average(image):
    """The SUPERSAMPLE x SUPERSAMPLE block means of a fine grey image."""
    h, w = PATCH[1], PATCH[0]
    grey = image[..., 0].astype(np.float64)
    return grey.reshape(h, SUPERSAMPLE, w, SUPERSAMPLE).mean(axis=(1, 3))


def plate_errors(renderers, distance, angle_deg):
    """Mean absolute difference over the plate to the area-averaged TinyRenderer image,
    per filter."""
    tiny, cams = renderers
    view = pose(distance, angle_deg)
    reference = area_average(tiny.render_view(*view)[0])
    images = {name: cam.render_view(*view)[0][..., 0].astype(np.float64)
              for name, cam in cams.items()}
    # the plate: white or enclosed by white in the reference's rows (the marker inside)
    bright = reference >= PLATE_LEVEL
    rows = np.maximum.accumulate(bright, axis=1) & np.maximum.accumulate(bright[:, ::-1],
                                                                         axis=1)[:, ::-1]
    plate = rows & np.maximum.accumulate(bright, axis=0) \
        & np.maximum.accumulate(bright[::-1], axis=0)[::-1]
    assert plate.sum() > 500          # the plate is in view
    return {name: float(np.abs(img - reference)[plate].mean()) for name, img in images.items()}


def test_trilinear_is_nearer_the_area_averaged_tinyrenderer_than_nearest(renderers):
    errors = {view: plate_errors(renderers, *view) for view in VIEWS}
    for (distance, angle), e in errors.items():
        ratio = e["trilinear"] / e["nearest"]
        bound = OBLIQUE_RATIO if angle else CLOSE_RATIO if distance <= 1.0 else HEAD_ON_RATIO
        assert ratio < bound, "%.1f m, %.0f deg: trilinear %.2f, nearest %.2f grey levels" % (
            distance, angle, e["trilinear"], e["nearest"])
    total = {name: sum(e[name] for e in errors.values()) for name in raycam.TEXTURE_FILTERS}
    assert total["trilinear"] < TOTAL_RATIO * total["nearest"], total


def test_anisotropic_is_nearer_still_off_axis_and_as_near_head_on(renderers):
    """The rip-mapped filter averages the footprint's own rectangle: head-on it is the
    trilinear filter's equal (both below HEAD_ON_RATIO of nearest beyond 1 m), off axis
    nearer the reference than both the others in every view."""
    errors = {view: plate_errors(renderers, *view) for view in VIEWS + EXTRA_OBLIQUE}
    for (distance, angle), e in errors.items():
        what = "%.1f m, %.0f deg: %s" % (distance, angle,
                                         ", ".join("%s %.2f" % kv for kv in e.items()))
        if angle:
            assert e["anisotropic"] < ANISO_OBLIQUE_RATIO * e["nearest"], what
            assert e["anisotropic"] < e["trilinear"], what
        elif distance > 1.0:
            assert e["anisotropic"] < HEAD_ON_RATIO * e["nearest"], what
        else:
            assert e["anisotropic"] < CLOSE_RATIO * e["nearest"], what
    total = {name: sum(e[name] for e in errors.values()) for name in raycam.TEXTURE_FILTERS}
    assert total["anisotropic"] < ANISO_TOTAL_RATIO * total["nearest"], total


def test_the_simulator_offers_every_filter_of_the_camera():
    from apf_explorer.sim.config import ENGINE_PARAMS
    param = next(p for p in ENGINE_PARAMS if p.name == "texture_filter")
    assert tuple(param.choices) == raycam.TEXTURE_FILTERS


def test_nearest_area_averaged_is_the_reference_itself(renderers):
    """The reference is what raycam's own nearest sampling gives when supersampled the same
    way (so the differences above are the filter's, not the renderers')."""
    tiny, _ = renderers
    world = load_world(ROOMS)
    fine = raycam.RayCamera(world, patch_camera(SUPERSAMPLE), texture_filter="nearest")
    view = pose(2.0, 45.0)
    a = area_average(fine.render_view(*view)[0])
    b = area_average(tiny.render_view(*view)[0])
    assert np.abs(a - b).mean() < 0.05


def test_unknown_texture_filter_is_refused():
    with pytest.raises(ValueError, match="texture_filter 'bicubic'"):
        raycam.RayCamera(load_world(ROOMS), CameraModel(64, 48), texture_filter="bicubic")
