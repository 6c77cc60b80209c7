"""Tests of the SDF reader (apf_explorer.worlds.sdf_reader) and what is derived from a world:
the shipped world, bad worlds, the CLI.

The expected geometry is that of /work/shared/reference/original-world.md (the original
Gazebo project), repeated here once as the pass/fail reference.
"""
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import apf_explorer
from apf_explorer.geometry import quaternion_from_matrix
from apf_explorer.viz.world_markers import marker_primitives
from apf_explorer.worlds.derived import aruco_markers, footprints_2d
from apf_explorer.worlds.model import WorldError
from apf_explorer.worlds.model import rotation_rpy
from apf_explorer.worlds.sdf_reader import load_world

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ROOMS = os.path.join(ROOT, "worlds", "rooms.world")
DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data")
APF_NS = 'xmlns:apf="https://github.com/apf-explorer/sdf"'

# original-world.md: walls (x, y, yaw) 7.5 x 0.2 x 2.8 at z 1.4; cylinders r 0.5, h 1, z 0.5;
# markers (id -> centre, facing).
WALLS = [(-6.2, -10.0, 0), (0.0, -10.0, 0), (6.2, -10.0, 0), (-6.2, 10.0, 0), (0.0, 10.0, 0),
         (6.2, 10.0, 0), (-10.0, -6.2, 1.5708), (-10.0, 0.0, 1.5708), (-10.0, 6.2, 1.5708),
         (10.0, -6.2, 1.5708), (10.0, 0.0, 1.5708), (10.0, 6.2, 1.5708),
         (-8.65226, 0.584538, 0), (-5.00256, -6.31662, 1.5708), (4.98337, -7.78398, 1.5708),
         (8.79234, 0.0, 0), (5.0, 2.545, 1.5708)]
WALL_SIZE = (7.5, 0.2, 2.8)
CYLINDERS = [(3.48937, -0.019632), (-0.012494, -3.03042), (0.166623, 3.10243)]
MARKERS = {582: ((7.5, -9.9, 0.2), (0, 1, 0)), 26: ((-7.5, -9.9, 0.2), (0, 1, 0)),
           8: ((5.1, 3.0, 0.17), (1, 0, 0))}
MARKER_SIZE, PLATE_SIZE = 0.09, (0.002, 0.2, 0.2)
POSITION_TOL = 0.003    # [m] the printed face is 2 mm in front of the wall face
ANGLE_TOL = 1e-4        # yaw 1.5708 is pi/2 to 4e-6 rad


@pytest.fixture(scope="module")
def rooms():
    return load_world(ROOMS)


def models_named(world, prefix):
    return [m for m in world.models if m.name.startswith(prefix)]


# --------------------------------------------------------------------- shipped world


def test_rooms_world_has_the_original_walls(rooms):
    walls = models_named(rooms, "wall_")
    assert len(walls) == len(WALLS) == 17
    found = sorted((round(m.pose[0], 5), round(m.pose[1], 5), m.pose[5]) for m in walls)
    assert found == sorted((round(x, 5), round(y, 5), yaw) for x, y, yaw in WALLS)
    for model in walls:
        assert model.static and model.pose[2] == pytest.approx(1.4)
        shapes = [s for link in model.links for s in link.shapes]
        assert {(s.kind, s.size, s.collision) for s in shapes} == {
            ("box", WALL_SIZE, True), ("box", WALL_SIZE, False)}
        assert [s.texture.kind for s in shapes if s.visual] == ["wall"]


def test_rooms_world_has_cylinders_and_ground(rooms):
    cylinders = models_named(rooms, "cylinder_")
    assert sorted(m.pose[:3] for m in cylinders) == sorted((x, y, 0.5) for x, y in CYLINDERS)
    for model in cylinders:
        for shape in model.links[0].shapes:
            assert (shape.kind, shape.radius, shape.length) == ("cylinder", 0.5, 1.0)
    planes = [p for p in rooms.placed_shapes() if p.shape.kind == "plane"]
    assert {p.model.name for p in planes} == {"ground_plane"}
    assert all(p.shape.normal == (0.0, 0.0, 1.0) and p.position[2] == 0.0 for p in planes)
    assert rooms.gravity == (0.0, 0.0, -9.8)


def test_rooms_world_markers(rooms):
    markers = {m.id: m for m in aruco_markers(rooms)}
    assert set(markers) == set(MARKERS)
    for marker_id, (centre, facing) in MARKERS.items():
        marker = markers[marker_id]
        assert marker.model == "aruco_%d" % marker_id
        assert (marker.dictionary, marker.size) == ("DICT_ARUCO_ORIGINAL", MARKER_SIZE)
        assert np.allclose(marker.position, centre, atol=POSITION_TOL)
        assert np.allclose(marker.normal, facing, atol=ANGLE_TOL)
        assert np.allclose(marker.up, (0, 0, 1), atol=ANGLE_TOL)
        plate = rooms.model(marker.model).links[0].shapes[0]
        assert plate.size == PLATE_SIZE and plate.texture.aruco.id == marker_id


def test_marker_plates_lie_flat_on_a_wall_face(rooms):
    """The back of each plate touches a wall's face: in front of the wall, not inside it."""
    walls = [p for p in rooms.placed_shapes() if p.model.name.startswith("wall_")
             and p.shape.collision]
    for marker in aruco_markers(rooms):
        back = np.array(marker.position) - np.array(marker.normal) * PLATE_SIZE[0]
        touching = []
        for wall in walls:
            local = wall.rotation.T @ (back - wall.matrix[:3, 3])
            if abs(local[0]) < WALL_SIZE[0] / 2 and abs(local[2]) < WALL_SIZE[2] / 2:
                touching.append(abs(abs(local[1]) - WALL_SIZE[1] / 2))
        assert touching and min(touching) < 1e-4, marker.id


def test_footprints(rooms):
    prints = footprints_2d(rooms)
    polygons = [f for f in prints if f.kind == "polygon"]
    circles = [f for f in prints if f.kind == "circle"]
    assert (len(polygons), len(circles)) == (17, 3)      # the ground plane is left out
    south_2 = next(f for f in polygons if f.model == "wall_south_2")
    assert sorted(south_2.points) == sorted(
        [(-3.75, -10.1), (3.75, -10.1), (3.75, -9.9), (-3.75, -9.9)])
    assert (south_2.zmin, south_2.zmax) == pytest.approx((0.0, 2.8))
    east = next(f for f in polygons if f.model == "wall_east_2")
    assert len(east.points) == 4
    assert sorted(tuple(np.round(p, 3)) for p in east.points) == [
        (9.9, -3.75), (9.9, 3.75), (10.1, -3.75), (10.1, 3.75)]    # yaw 1.5708, not pi/2
    for circle in circles:
        assert circle.radius == 0.5 and (circle.zmin, circle.zmax) == pytest.approx((0, 1))
    assert sorted(c.centre for c in circles) == sorted(CYLINDERS)


def test_marker_primitives(rooms):
    items = marker_primitives(rooms)
    kinds = [i["kind"] for i in items]
    # 17 walls + 3 plates + 3 printed squares are cubes; 3 cylinders; the ground left out.
    assert (kinds.count("cube"), kinds.count("cylinder"), len(items)) == (23, 3, 26)
    assert len({i["id"] for i in items}) == len(items)
    labelled = {i["text"]: i for i in items if i["text"] is not None}
    assert sorted(labelled) == ["ArUco 26", "ArUco 582", "ArUco 8"]
    assert labelled["ArUco 582"]["scale"] == PLATE_SIZE
    assert labelled["ArUco 582"]["ns"] == "aruco_582"
    # each label in front of its marker, off the wall, where a top view shows it
    for m in aruco_markers(rooms):
        offset = np.subtract(labelled["ArUco %d" % m.id]["label_position"], m.position)
        assert np.dot(offset[:2], m.normal[:2]) > 0.5 and offset[2] > 0
    for item in items:
        assert math.isclose(np.linalg.norm(item["quaternion"]), 1.0)
        assert len(item["position"]) == len(item["scale"]) == 3 and len(item["rgba"]) == 4
    cylinder = next(i for i in items if i["kind"] == "cylinder")
    assert cylinder["scale"] == (1.0, 1.0, 1.0) and cylinder["position"][2] == 0.5


# ------------------------------------------------------------------------ pose maths


def world_file(tmp_path, body, header='<sdf version="1.6" %s>' % APF_NS):
    path = tmp_path / "test.world"
    path.write_text('<?xml version="1.0"?>\n%s\n<world name="test">\n%s\n</world>\n</sdf>\n'
                    % (header, body))
    return str(path)


def test_poses_compose_model_link_shape(tmp_path):
    path = world_file(tmp_path, """
      <model name="m"><static>true</static><pose>1 2 3 0 0 1.5707963267948966</pose>
        <link name="l"><pose>1 0 0 0 0 0</pose>
          <visual name="v"><pose>0 1 0 1.5707963267948966 0 0</pose>
            <geometry><box><size>1 2 3</size></box></geometry></visual></link></model>""")
    placed = list(load_world(path).placed_shapes())[0]
    # model yaw 90 deg: link +x offset lands on world +y; visual +y offset on world -x.
    assert np.allclose(placed.position, (1 - 1, 2 + 1, 3))
    # orientation: yaw 90 deg after roll 90 deg
    expected = rotation_rpy(0, 0, math.pi / 2) @ rotation_rpy(math.pi / 2, 0, 0)
    assert np.allclose(placed.rotation, expected)
    assert np.allclose(placed.quaternion, (0.5, 0.5, 0.5, 0.5))


@pytest.mark.parametrize("rpy", [(0.3, -0.2, 2.5), (3.0, 0.1, -3.0), (0.0, 1.5, 0.0),
                                 (math.pi, 0.0, 0.0), (0.0, 0.0, math.pi)])
def test_quaternion_from_matrix_round_trips(rpy):
    x, y, z, w = quaternion_from_matrix(rotation_rpy(*rpy))
    rebuilt = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    assert np.allclose(rebuilt, rotation_rpy(*rpy))


def test_tilted_shapes_have_convex_footprints(tmp_path):
    path = world_file(tmp_path, """
      <model name="m"><static>true</static><pose>0 0 1 0.5 0.3 0.2</pose><link name="l">
        <collision name="box"><geometry><box><size>1 2 0.5</size></box></geometry></collision>
        <collision name="can"><geometry><cylinder><radius>0.2</radius><length>1</length>
        </cylinder></geometry></collision></link></model>""")
    for footprint in footprints_2d(load_world(path)):
        points = np.array(footprint.points)
        assert footprint.kind == "polygon" and len(points) >= 6
        edges = np.roll(points, -1, axis=0) - points
        turns = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
        assert np.all(turns > 0)                     # convex, counter-clockwise
        assert footprint.zmin < 1.0 < footprint.zmax


# ------------------------------------------------------------------------ bad worlds


def error_line(path, mark="<!-- ERROR -->"):
    """Number of the line of ``path`` that holds ``mark``: where the error is expected."""
    with open(path) as stream:
        return next(n for n, line in enumerate(stream, 1) if mark in line)


@pytest.mark.parametrize("name, element, reason", [
    ("malformed_xml.world", "XML", "mismatched tag"),
    ("pose_five_numbers.world", "<pose>", "expected 6 numbers"),
    ("pose_not_a_number.world", "<pose>", "not a finite number: 'one'"),
    ("include.world", "<include>", "unsupported element"),
    ("mesh.world", "<mesh>", "unsupported element"),
    ("marker_id_out_of_range.world", "<model>", "outside DICT_ARUCO_ORIGINAL (ids 0..1023)"),
])
def test_bad_fixture_files(name, element, reason):
    path = os.path.join(DATA, name)
    with pytest.raises(WorldError) as caught:
        load_world(path)
    message = str(caught.value)
    assert message.startswith("%s:%d: %s: " % (path, error_line(path), element)), message
    assert reason in message and "\n" not in message


def test_missing_file():
    path = os.path.join(DATA, "no_such.world")
    with pytest.raises(WorldError) as caught:
        load_world(path)
    assert str(caught.value) == "%s: no such world file" % path


PLATE = '<link name="p"><visual name="v"><geometry><box><size>%s</size></box></geometry>' \
        '</visual></link>'


# Each body has the offending element on the line marked <!--X-->.
@pytest.mark.parametrize("body, element, reason", [
    ('<model name="m">\n<static>false</static><!--X-->\n<link name="l"/></model>',
     "<static>", "not static"),
    ('<model name="m"><!--X-->\n<link name="l"/></model>', "<model>", "not static"),
    ('<model name="m"><static>true</static>\n<joint name="j" type="fixed"/><!--X-->\n</model>',
     "<joint>", "unsupported element"),
    ('<plugin name="p" filename="libp.so"/><!--X-->', "<plugin>", "unsupported element"),
    ('<model name="m"><static>true</static><link name="l"><visual name="v"><geometry>\n'
     '<heightmap/><!--X-->\n</geometry></visual></link></model>', "<heightmap>", "unsupported"),
    ('<model name="m"><static>true</static><link name="l">\n<visual name="v"><!--X-->\n'
     '</visual></link></model>', "<visual>", "missing <geometry>"),
    ('<model name="m"><static>true</static><link name="l"><collision name="c"><geometry>\n'
     '<box><size>1 0 1</size><!--X-->\n</box></geometry></collision></link></model>',
     "<size>", "positive"),
    ('<model name="m"><static>true</static><link name="l"><visual name="v"><geometry><box>'
     '<size>1 1 1</size></box></geometry><material>\n<diffuse>1 2 1 1</diffuse><!--X-->\n'
     '</material></visual></link></model>', "<diffuse>", "0..1"),
    ('<model name="m"><static>true</static><link name="l"><visual name="v"><geometry>'
     '<sphere><radius>1</radius></sphere></geometry>\n<material><!--X-->\n<script><name>'
     'apf/WallTexture</name></script></material></visual></link></model>', "<material>",
     "box and plane geometry only"),
    ('<model name="m"><static>true</static><link name="l"><visual name="v"><geometry><box>'
     '<size>1 1 1</size></box></geometry><material><script>\n<name>Gazebo/Grey</name><!--X-->'
     '\n</script></material></visual></link></model>', "<name>", "unknown material script"),
    ('<model name="m"><static>true</static><link name="l"><visual name="v"><geometry><box>'
     '<size>1 1 1</size></box></geometry><material><pbr><metal>\n'
     '<albedo_map>missing.png</albedo_map><!--X-->\n</metal></pbr></material></visual>'
     '</link></model>', "<albedo_map>", "no such image file"),
    ('<model name="m"><static>true</static>\n<pose frame="other">0 0 0 0 0 0</pose><!--X-->\n'
     '<link name="l"/></model>', "<pose>", "frame= is not supported"),
    ('<gravity>0 0</gravity><!--X-->', "<gravity>", "expected 3 numbers"),
    ('<model name="a"><static>true</static><link name="l"/></model>\n'
     '<model name="a"><!--X-->\n<static>true</static><link name="l"/></model>', "<model>",
     "duplicate model name"),
    ('<model name="aruco_x"><!--X-->\n<static>true</static>%s</model>' % (PLATE % "0.002 .2 .2"),
     "<model>", "must be aruco_<id>"),
    ('<model name="wall"><static>true</static>\n<apf:aruco size="0.09"/><!--X-->\n'
     '<link name="l"/></model>', "<apf:aruco>", "only a model named aruco_<id>"),
    ('<model name="aruco_3"><static>true</static>\n<apf:aruco size="0.3"/><!--X-->\n%s</model>'
     % (PLATE % "0.002 .2 .2"), "<apf:aruco>", "does not fit"),
    ('<model name="aruco_3"><static>true</static>\n<apf:aruco dictionary="DICT_9X9"/><!--X-->'
     '\n%s</model>' % (PLATE % "0.002 .2 .2"), "<apf:aruco>", "unknown dictionary"),
    ('<model name="aruco_50"><!--X-->\n<static>true</static><apf:aruco dictionary='
     '"DICT_4X4_50"/>%s</model>' % (PLATE % "0.002 .2 .2"), "<model>", "ids 0..49"),
    ('<model name="aruco_3"><static>true</static><link name="p">\n<visual name="v"><!--X-->\n'
     '<geometry><box><size>0.2 0.2 0.002</size></box></geometry></visual></link></model>',
     "<visual>", "thinnest along its local x"),
    ('<model name="m"><static>true</static>\n<pos>0 0 0 0 0 0</pos><!--X-->\n'
     '<link name="l"/></model>', "<pos>", "unsupported element"),
])
def test_bad_elements(tmp_path, body, element, reason):
    path = world_file(tmp_path, body)
    with pytest.raises(WorldError) as caught:
        load_world(path)
    message = str(caught.value)
    assert message.startswith("%s:%d: %s: " % (path, error_line(path, "<!--X-->"), element)), \
        message
    assert reason in message, message


@pytest.mark.parametrize("header, element, reason", [
    ('<sdf version="1.2">', "<sdf>", "version="),
    ('<sdf version="1.6">', "<sdf>", "xmlns:apf is not declared"),
])
def test_bad_root(tmp_path, header, element, reason):
    path = world_file(tmp_path, '<model name="aruco_1"><static>true</static>'
                                '<apf:aruco/>%s</model>' % (PLATE % "0.002 .2 .2"), header)
    with pytest.raises(WorldError) as caught:
        load_world(path)
    assert str(caught.value).startswith("%s:2: %s: " % (path, element))
    assert reason in str(caught.value)


def test_ignored_and_foreign_elements_are_skipped(tmp_path):
    path = world_file(tmp_path, """<physics type="ode"><max_step_size>0.001</max_step_size>
      </physics><gui/><other:thing xmlns:other="urn:x"><include/></other:thing>
      <model name="m"><static>true</static><link name="l"><inertial><mass>1</mass></inertial>
      <collision name="c"><surface/><geometry><sphere><radius>1</radius></sphere></geometry>
      </collision></link></model>""")
    world = load_world(path)
    assert [m.name for m in world.models] == ["m"]


def test_file_texture_is_resolved_next_to_the_world(tmp_path):
    (tmp_path / "tex").mkdir()
    (tmp_path / "tex" / "brick.png").write_bytes(b"not checked by the loader")
    path = world_file(tmp_path, """<model name="m"><static>true</static><link name="l">
      <visual name="v"><geometry><box><size>1 1 1</size></box></geometry><material><pbr>
      <metal><albedo_map>tex/brick.png</albedo_map></metal></pbr></material></visual></link>
      </model>""")
    texture = load_world(path).models[0].links[0].shapes[0].texture
    assert (texture.kind, texture.mapping) == ("file", "stretch")
    assert texture.path == str(tmp_path / "tex" / "brick.png")


# ---------------------------------------------------------------------- command line


def run_cli(path):
    env = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(apf_explorer.__file__)))
    return subprocess.run([sys.executable, "-m", "apf_explorer.worlds.sdf_reader", path], env=env,
                          capture_output=True, text=True, check=False)


def test_cli_summary():
    done = run_cli(ROOMS)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert len(lines) == 1 and "24 models" in lines[0] and "markers 582, 26, 8" in lines[0]


def test_cli_error_is_one_line_with_status_2():
    path = os.path.join(DATA, "pose_five_numbers.world")
    done = run_cli(path)
    assert done.returncode == 2
    assert done.stdout == ""
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and "%s:%d: <pose>: " % (path, error_line(path)) in lines[0]
