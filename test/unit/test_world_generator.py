"""The world generator (apf_explorer.worlds.generator): generated worlds load with the
simulator's SDF loader, markers sit on inner wall faces of their own rooms facing into
them at 0.1..0.5 m, cylinders move <= 0.5 m and stay passable, same seed same world,
and trap worlds hold a U of three boxes across the leg, open toward the robot.

Bounds from issue 9 (marker heights, cylinder shift) and config/montecarlo.yaml (the
passable gap 2 x 0.31 + 0.2 m, the 0.81 m clearance of the spawn and arrival points).
The geometric checks here use the walls' outlines from footprints_2d, not the
generator's own face bookkeeping."""
import json
import math
import os

import numpy as np
import pytest

from apf_explorer import params
from apf_explorer.worlds import config, geometry2d, placement, scene, sdf_writer
from apf_explorer.worlds import generator as g
from apf_explorer.worlds.derived import aruco_markers, footprints_2d
from apf_explorer.worlds.mission import MissionError, load_mission, mission_path
from apf_explorer.worlds.model import WorldError
from apf_explorer.worlds.sdf_reader import load_world

SEEDS = range(12)
ROOMS_WORLD = os.path.join(os.path.dirname(__file__), "..", "..", "worlds", "rooms.world")
TRAP_WORLD = os.path.join(os.path.dirname(ROOMS_WORLD), "trap.world")
ORIGINAL_ROOMS = {582: "room1", 26: "room2", 8: "room3"}
MARKER_Z = (0.1, 0.5)        # issue 9
MAX_SHIFT = 0.5              # issue 9
EPS = 1e-6


@pytest.fixture(scope="module")
def cfg():
    return config.load_config()


@pytest.fixture(scope="module")
def base():
    return load_world(config.load_config().path("worlds/rooms.world"))


@pytest.fixture(scope="module")
def worlds(cfg, tmp_path_factory):
    """(loaded world, metadata) for each seed, through the written file."""
    out = tmp_path_factory.mktemp("worlds")
    made = []
    for seed in SEEDS:
        path = str(out / ("w%d.world" % seed))
        gen = g.generate_world(seed, cfg)
        g.save(gen, path)
        made.append((load_world(path), g.load_metadata(path)))
    return made


@pytest.fixture(scope="module")
def traps(cfg, tmp_path_factory):
    out = tmp_path_factory.mktemp("traps")
    made = []
    for seed in range(6):
        path = str(out / ("t%d.world" % seed))
        g.save(g.trap_world(seed, cfg), path)
        made.append((load_world(path), g.load_metadata(path)))
    return made


def walls_of(world):
    return [(fp.model, geometry2d.ccw(np.array(fp.points))) for fp in footprints_2d(world)
            if fp.kind == "polygon"]


def circles_of(world):
    return {fp.model: fp for fp in footprints_2d(world) if fp.kind == "circle"}


def in_any(walls, p):
    return [m for m, poly in walls if geometry2d.inside(poly, p, eps=-1e-9)]


def boundary_dist(poly, p):
    n = len(poly)
    return min(geometry2d.segment_distance(poly[i], poly[(i + 1) % n], p) for i in range(n))


def interior(meta, room):
    return meta["rooms"][room]["interior"]


def contains(box, p, tol=0.0):
    x0, x1, y0, y1 = box
    return x0 - tol <= p[0] <= x1 + tol and y0 - tol <= p[1] <= y1 + tol


# ---------------------------------------------------------------------------- loading


def test_generated_worlds_load_and_keep_every_model(worlds, base):
    names = [m.name for m in base.models]
    for world, meta in worlds:
        assert [m.name for m in world.models] == names
        assert sorted(m.id for m in aruco_markers(world)) == sorted(ORIGINAL_ROOMS)
        assert {m["id"]: m["room"] for m in meta["markers"]} == ORIGINAL_ROOMS
        assert meta["kind"] == "random" and meta["trap"] is None
        # walls and the ground are untouched
        for model in world.models:
            if model.name.startswith("wall") or model.name == "ground_plane":
                assert model.pose == base.model(model.name).pose


def test_writer_round_trip_of_the_original(base, tmp_path):
    path = tmp_path / "rooms_copy.world"
    path.write_text(sdf_writer.world_to_sdf(base, "copy"))
    copy = load_world(str(path))
    a, b = list(base.placed_shapes()), list(copy.placed_shapes())
    assert len(a) == len(b)
    for pa, pb in zip(a, b):
        assert (pa.model.name, pa.shape.name, pa.shape.kind) == \
            (pb.model.name, pb.shape.name, pb.shape.kind)
        assert np.allclose(pa.matrix, pb.matrix, atol=1e-9)
        assert pa.shape.size == pb.shape.size and pa.shape.radius == pb.shape.radius
        assert pa.shape.rgba == pb.shape.rgba
        assert (pa.shape.texture is None) == (pb.shape.texture is None)
        if pa.shape.texture is not None:
            assert pa.shape.texture.kind == pb.shape.texture.kind
    assert aruco_markers(base) == aruco_markers(copy)


# ---------------------------------------------------------------------------- markers


def test_markers_on_inner_wall_faces_of_their_rooms(worlds):
    for world, meta in worlds:
        walls = walls_of(world)
        circles = circles_of(world)
        rooms = {m["id"]: m["room"] for m in meta["markers"]}
        for marker in aruco_markers(world):
            room = interior(meta, rooms[marker.id])
            pos, n = np.array(marker.position), np.array(marker.normal)
            up = np.array(marker.up)
            assert abs(n[2]) < EPS and np.allclose(up, (0, 0, 1), atol=EPS)
            assert MARKER_Z[0] - EPS <= pos[2] <= MARKER_Z[1] + EPS
            plate = world.model(marker.model).links[0].shapes[0]
            depth, width, height = plate.size
            back = pos[:2] - n[:2] * depth             # where the plate touches the wall
            side = np.array([-n[1], n[0]])
            owners = None
            for u in (-width / 2, 0.0, width / 2):     # the whole plate is on one wall face
                p = back + u * side
                assert in_any(walls, p - n[:2] * 0.01), (marker.id, meta["seed"], "no wall")
                # collinear walls overlap by tens of micrometres (yaw 1.5708 is not pi/2):
                # the plate's back is on the outline of at least one of them
                on = {m for m, poly in walls if boundary_dist(poly, p) < EPS}
                owners = on if owners is None else owners & on
                assert owners, (marker.id, meta["seed"], "plate not on one wall face")
                assert not in_any(walls, p + n[:2] * 0.01), (marker.id, meta["seed"])
            # the plate is inside its own room and faces into it
            assert contains(room, pos, tol=0.05), (marker.id, meta["seed"])
            assert contains(room, pos[:2] + n[:2] * 0.5), (marker.id, meta["seed"])
            # nothing stands right in front of it: no wall, no cylinder within 0.3 m
            for u in np.linspace(-width / 2, width / 2, 5):
                for d in (0.05, 0.15, 0.3):
                    q = back + u * side + n[:2] * d
                    assert not in_any(walls, q), (marker.id, meta["seed"])
                    for c in circles.values():
                        assert math.dist(q, c.centre) > c.radius
        # the markers do not overlap one another
        ms = aruco_markers(world)
        for i, a in enumerate(ms):
            for b in ms[i + 1:]:
                assert math.dist(a.position, b.position) > 0.3


def test_markers_spread_over_the_walls_of_each_room(worlds):
    walls_used = {}
    for _, meta in worlds:
        for m in meta["markers"]:
            walls_used.setdefault(m["id"], set()).add(m["wall"])
            assert m["position"] != m["original"]
    for marker_id, used in walls_used.items():
        assert len(used) >= 3, (marker_id, used)     # not always the same wall


# -------------------------------------------------------------------------- cylinders


def test_cylinders_moved_at_most_half_a_metre_and_passable(worlds, base, cfg):
    before = circles_of(base)
    points = [cfg.spawn] + list(cfg.arrivals.values())
    moved = 0
    for world, meta in worlds:
        after = circles_of(world)
        walls = walls_of(world)
        assert set(after) == set(before)
        for name, c in after.items():
            shift = math.dist(c.centre, before[name].centre)
            assert shift <= MAX_SHIFT + EPS
            moved += shift > 0.01
            for _, poly in walls:
                assert geometry2d.point_polygon_distance(poly, c.centre) - c.radius >= 0.82 - EPS
            for other, o in after.items():
                if other != name:
                    assert math.dist(c.centre, o.centre) - c.radius - o.radius >= 0.82 - EPS
            for p in points:
                assert math.dist(c.centre, p) - c.radius >= 0.81 - EPS
    assert moved >= len(before) * len(worlds) * 0.8     # they do move


# ---------------------------------------------------------------------- determinism


def test_same_seed_same_world_other_seed_other_world(cfg):
    a = sdf_writer.world_to_sdf(g.generate_world(7, cfg).world)
    b = sdf_writer.world_to_sdf(g.generate_world(7, cfg).world)
    c = sdf_writer.world_to_sdf(g.generate_world(8, cfg).world)
    assert a == b and a != c
    ta = sdf_writer.world_to_sdf(g.trap_world(3, cfg).world)
    assert ta == sdf_writer.world_to_sdf(g.trap_world(3, cfg).world)
    assert ta != sdf_writer.world_to_sdf(g.trap_world(4, cfg).world)


# ------------------------------------------------------------------------------ traps


def test_trap_world_geometry(traps, base, cfg):
    for world, meta in traps:
        trap = meta["trap"]
        boxes = {m.name: m for m in world.models if m.name.startswith("trap_")}
        assert sorted(boxes) == ["trap_back", "trap_left", "trap_right"]
        # everything else is the original world
        assert [m.name for m in world.models][:len(base.models)] == [m.name for m in base.models]
        assert all(world.model(m.name).pose == m.pose for m in base.models)
        assert trap["marker_id"] == 26 and trap["marker_room"] == "room2"
        fps = {fp.model: geometry2d.ccw(np.array(fp.points)) for fp in footprints_2d(world)
               if fp.model in boxes}
        others = [(m, p) for m, p in walls_of(world) if m not in boxes]
        start, end = np.array(trap["leg_start"]), np.array(trap["leg_end"])
        back, d = np.array(trap["back"]), np.array(trap["direction"])
        leg = (end - start) / np.linalg.norm(end - start)
        assert float(d @ leg) > math.cos(math.radians(5.0)) - EPS
        pocket = back - d * trap["depth"] / 2.0

        def first_hit(direction, limit=5.0):
            for s in np.arange(0.02, limit, 0.02):
                q = pocket + s * np.asarray(direction)
                for name, poly in fps.items():
                    if geometry2d.inside(poly, q):
                        return name, s
            return None, None

        l = np.array([-d[1], d[0]])
        assert first_hit(d)[0] == "trap_back"
        assert first_hit(l)[0] == "trap_left"
        assert first_hit(-l)[0] == "trap_right"
        assert first_hit(-d)[0] is None                # open toward the leg start
        assert first_hit(l)[1] + first_hit(-l)[1] == pytest.approx(trap["inner_width"], abs=0.05)
        assert first_hit(d)[1] == pytest.approx(trap["depth"] / 2.0, abs=0.05)
        # across the leg: the leg's line passes through the back box
        s = np.linspace(0.0, 1.0, 2000)[:, None]
        line = start + s * (end - start)
        assert any(geometry2d.inside(fps["trap_back"], q) for q in line)
        # clear of walls, cylinders, spawn and arrival points, and of the robot's start
        for name, poly in fps.items():
            for _, wall in others:
                assert geometry2d.polygon_distance(poly, wall) >= 0.82 - EPS
            for c in circles_of(world).values():
                assert geometry2d.point_polygon_distance(poly, c.centre) - c.radius >= 0.82 - EPS
            for p in [cfg.spawn, trap["leg_start"]] + list(cfg.arrivals.values()):
                assert geometry2d.point_polygon_distance(poly, p) >= 0.81 - EPS
            fp = [f for f in footprints_2d(world) if f.model == name][0]
            assert fp.zmin == pytest.approx(0.0) and fp.zmax == pytest.approx(1.0)


# ------------------------------------------------------------------------- bad input


def test_bad_configuration_is_one_line_naming_the_parameter():
    mission = load_mission(mission_path(ROOMS_WORLD))
    with pytest.raises(params.ParamError, match=r"generator\.cylinder_shift=-1.*>= 0"):
        config.config_from_dict({"cylinder_shift": -1}, mission=mission)
    with pytest.raises(params.ParamError, match=r"generator\.marker_z.*low <= high"):
        config.config_from_dict({"marker_z": [0.5, 0.1]}, mission=mission)
    with pytest.raises(params.ParamError, match=r"generator\.trap\.leg_end='room9'"):
        config.config_from_dict({"trap": {"leg_end": "room9"}}, mission=mission)
    # the rooms are the base world's own now: the old keys are refused, naming why
    with pytest.raises(params.ParamError, match=r"generator\.rooms: unknown .*mission file"):
        config.config_from_dict({"rooms": {"room1": [5, 10, -10, 0]}}, mission=mission)
    with pytest.raises(params.ParamError, match=r"generator\.navigation_config: unknown"):
        config.config_from_dict({"navigation_config": "config/navigation.yaml"},
                                mission=mission)


def test_the_rooms_are_the_base_worlds_mission(cfg, tmp_path):
    assert cfg.rooms == {"room1": (5.1, 9.9, -9.9, -0.1),
                         "room2": (-9.9, -5.10256, -9.9, 0.484538),
                         "room3": (5.1, 9.9, 0.1, 9.9)}
    assert cfg.arrivals == {"room1": (7.8, -2.5), "room2": (-7.5, -1.5), "room3": (7.5, 8.0)}
    assert cfg.base == (0.0, 0.0) and cfg.spawn == (0.0, 0.0)
    # a base world without a mission file, or with a polygon room: one line
    bare = tmp_path / "bare.world"
    bare.write_text(open(ROOMS_WORLD).read())
    with pytest.raises(MissionError, match=r"bare\.world: the world has no mission "
                                                    r"file \(bare\.mission\.yaml"):
        g.generate_world(0, cfg, base=str(bare))
    (tmp_path / "bare.mission.yaml").write_text(
        "rooms: [{name: a, interior: [[5, -10], [10, -10], [10, 0]], arrival: [9, -8]}]\n")
    with pytest.raises(config.GeneratorError, match=r"room a: the generator needs a box"):
        g.generate_world(0, cfg, base=str(bare))


def test_impossible_requests_are_one_line_errors(cfg):
    from dataclasses import replace
    tight = replace(cfg, passage_margin=5.0)      # no cylinder can keep 5.6 m from walls
    with pytest.raises(config.GeneratorError, match="cylinder_1: no place within"):
        g.generate_world(0, replace(tight, max_tries=50))
    far = replace(cfg, face_snap=0.01, rooms=dict(cfg.rooms, room1=(5.5, 10.0, -10.0, 0.0)))
    with pytest.raises(config.GeneratorError, match="room room1: no wall face .* west side"):
        g.generate_world(0, far)
    with pytest.raises(WorldError, match="no such world file"):
        g.generate_world(0, cfg, base="/nonexistent.world")


def test_command_line(tmp_path, capsys):
    out = tmp_path / "t.world"
    assert g.main([str(out), "--seed", "2", "--trap"]) == 0
    text = capsys.readouterr().out
    assert "markers 582, 26, 8" in text and "trap: U" in text
    assert g.load_metadata(str(out))["kind"] == "trap"


def test_example_trap_world_is_up_to_date(cfg, tmp_path):
    """worlds/trap.world (+ trap.json) is trap_world(0) as the generator writes it today."""
    example = cfg.path("worlds/trap.world")
    fresh = tmp_path / "trap.world"
    g.save(g.trap_world(0, cfg), str(fresh))
    assert open(example).read() == fresh.read_text()
    assert json_load(g.metadata_path(example)) == json_load(str(tmp_path / "trap.json"))
    assert open(mission_path(example)).read() == (tmp_path / "trap.mission.yaml").read_text()


def test_a_generated_world_carries_its_mission(tmp_path):
    path = str(tmp_path / "g.world")
    gen = g.generate_world(4)
    g.save(gen, path)
    mission = load_mission(mission_path(path))
    base = load_mission(mission_path(ROOMS_WORLD))
    assert [r.name for r in mission.rooms] == [r.name for r in base.rooms]
    for r, b in zip(mission.rooms, base.rooms):
        assert (r.arrival, r.direction, r.max_steps) == (b.arrival, b.direction, b.max_steps)
        assert list(r.box) == pytest.approx(gen.metadata["rooms"][r.name]["interior"])
    assert (mission.base, mission.spawn) == (base.base, base.spawn)
    # and its markers, wherever they moved, are in the rooms the metadata says
    assert mission.marker_rooms(load_world(path)) == {
        m["id"]: m["room"] for m in gen.metadata["markers"]}


def json_load(path):
    with open(path) as fh:
        return json.load(fh)


def test_marker_rooms_of_a_world(tmp_path):
    # the original: found in the rooms of its mission file; the trap world: its
    # metadata next to it; a generated world: its metadata, with the markers moved
    assert g.marker_rooms(ROOMS_WORLD) == ORIGINAL_ROOMS
    assert g.marker_rooms(TRAP_WORLD) == ORIGINAL_ROOMS
    path = str(tmp_path / "g.world")
    gen = g.generate_world(3)
    g.save(gen, path)
    assert g.marker_rooms(path) == {m["id"]: m["room"] for m in gen.metadata["markers"]}
    # the metadata wins over the mission file
    copy = tmp_path / "copy.world"
    copy.write_text(open(ROOMS_WORLD).read())
    (tmp_path / "copy.mission.yaml").write_text(open(mission_path(ROOMS_WORLD)).read())
    (tmp_path / "copy.json").write_text(json.dumps({"markers": [{"id": 582, "room": "roomX"}]}))
    assert g.marker_rooms(str(copy)) == {582: "roomX"}
    (tmp_path / "copy.json").write_text("{not json")
    assert g.marker_rooms(str(copy)) == ORIGINAL_ROOMS
    # without a mission file and without metadata: unknown
    (tmp_path / "copy.mission.yaml").unlink()
    assert g.marker_rooms(str(copy)) is None
    (tmp_path / "bare.world").write_text("""<?xml version="1.0"?>
<sdf version="1.6"><world name="w"><model name="b"><static>true</static><link name="l">
<collision name="c"><geometry><box><size>1 1 1</size></box></geometry></collision>
</link></model></world></sdf>""")
    assert g.marker_rooms(str(tmp_path / "bare.world")) is None


# ------------------------------------------------------------- the class of traps (issue 14)


def test_trap_variants_cover_every_leg_both_shapes_and_the_doors(cfg):
    variants = config.trap_variants(cfg)
    legs = {v.leg.name for v in variants}
    assert {"base_room1", "room1_room2", "room2_room3", "room3_base"} <= legs
    assert {v.shape for v in variants} == {"U", "L"}
    assert {v.placement for v in variants} == {"mid", "door"}
    ends = {v.leg.end for v in variants}
    assert "base" in ends and {"room1", "room2", "room3"} <= ends   # to rooms and home


@pytest.mark.parametrize("index", range(12))
def test_every_trap_variant_is_placed_open_toward_the_robot_with_a_way_round(cfg, base, index):
    variants = config.trap_variants(cfg)
    if index >= len(variants):
        pytest.skip("fewer variants configured")
    v = variants[index]
    gen = g.trap_world(index + 11, cfg, variant=index)
    trap = gen.metadata["trap"]
    assert trap["variant"] == v.name and trap["shape"] == v.shape
    names = sorted(m.name for m in gen.world.models if m.name.startswith("trap_"))
    assert len(names) == (3 if v.shape == "U" else 2) and "trap_back" in names
    # outer size 1-2.5 m, the mouth toward the leg's start
    assert 1.0 <= trap["inner_width"] + 2 * trap["thickness"] <= 2.5
    assert 0.7 <= trap["depth"] <= 2.0
    start, back, d = (np.array(trap[k]) for k in ("leg_start", "back", "direction"))
    to_start = start - back
    assert float(to_start @ d) < -trap["depth"]          # the start lies before the mouth
    assert abs(float(to_start @ np.array(trap["left"]))) < trap["inner_width"] / 2.0 + \
        float(np.linalg.norm(to_start)) * math.sin(math.radians(cfg.trap.yaw_jitter_deg) + 0.1)
    if v.placement == "door":
        door = np.array(v.leg.door)
        assert float(np.linalg.norm(door - back)) <= 2.0 + trap["thickness"] + 1.0
    # the passage: every box at least 2 robot radii + margin from every wall and cylinder
    found = scene.analyse(base, cfg)
    placed = placement.TrapPlacement(back, d, np.array(trap["left"]), trap["inner_width"],
                                     trap["depth"], trap["thickness"], trap["height"],
                                     tuple(start), tuple(trap["leg_end"]), trap["shape"],
                                     trap["side"] or 1)
    assert placement.trap_problems(placed, found, found.cylinders, cfg) == []
    # the run searches the marker of the room the leg leads the mission to
    assert found.marker_room[trap["marker_id"]] == v.leg.marker_room


def test_bad_trap_legs_are_one_line_errors():
    mission = load_mission(mission_path(ROOMS_WORLD))
    with pytest.raises(params.ParamError, match=r"generator\.trap\.legs\[0\]\.end='attic'"):
        config.config_from_dict({"trap": {"legs": [{"name": "a", "start": [0, 0], "end": "attic",
                                               "marker_room": "room1"}]}}, mission=mission)
    with pytest.raises(params.ParamError, match=r"generator\.trap\.shapes"):
        config.config_from_dict({"trap": {"shapes": ["O"]}}, mission=mission)
    with pytest.raises(params.ParamError, match=r"unknown key\(s\) colour"):
        config.config_from_dict({"trap": {"legs": [{"name": "a", "start": [0, 0], "end": "base",
                                               "marker_room": "room1", "colour": 1}]}},
                           mission=mission)
