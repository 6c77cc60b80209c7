"""Unseen worlds for the Monte-Carlo benchmark (issue 9), rospy-free.

From a base world (``worlds/rooms.world``, read with :mod:`apf_explorer.worlds.sdf_reader`;
its rooms and faces found by :mod:`.scene`) and a seed, :func:`generate_world` makes a
variant in which

- every ArUco marker is moved to a random place on an inner wall face of its own room:
  the plate's back on the face, facing into the room, its centre 0.1..0.5 m high,
  uniform over the usable length of the room's faces; the plate and end margins lie on
  one face (not over a wall end, a corner or a door opening), no wall stands in front
  of it (``marker_front_depth``), no cylinder stands in front of it
  (``marker_view_depth``), and it keeps ``marker_spacing`` from every other marker;
- every cylinder is moved by up to ``cylinder_shift`` (uniform over the disc), keeping
  a passable gap (2 robot radii + ``passage_margin``) to every wall and every other
  cylinder and ``robot_radius + point_margin`` from the spawn point and every arrival
  point, so the rooms stay reachable.

:func:`trap_world` adds a U of three boxes to the base world (markers and cylinders
where they were): across a leg of the mission (from room 1 toward room 2 by default),
its mouth toward the robot coming along the leg, where the APF planner (report eqs.
17-35) meets a local minimum (eq. 35) that the escape manoeuvre of section 6.1.6 has
to get out of.

Placement is :mod:`.placement`, plane geometry :mod:`.geometry2d`. The rooms, their
arrival points, the base and the spawn point come from the base world's mission file
(:mod:`.mission`, ``worlds/rooms.mission.yaml``; the navigation's only map knowledge),
each interior side snapped to the wall faces of the SDF that face into the room.

The world is written as SDF 1.6 that :func:`apf_explorer.worlds.sdf_reader.load_world`
reads (:func:`.sdf_writer.world_to_sdf` writes any world of the reader's subset), with
its own mission file (``NAME.mission.yaml``: the base world's rooms, their snapped
interiors) and a JSON file of metadata next to it (marker ids and rooms for scoring,
what moved, the trap's geometry).
Same seed and configuration, same bytes.

Command line::

    python -m apf_explorer.worlds.generator OUT.world [--seed N] [--trap]

prints a summary of what moved; bad input is one line and exit status 2.
"""
import argparse
import json
import math
import os
from dataclasses import dataclass, replace

import numpy as np

from apf_explorer.errors import run_main
from apf_explorer.jsonio import read_json, write_json
from apf_explorer.worlds.config import (GeneratorError, PKG_DIR, load_config, trap_variants,
                                       with_mission)
from apf_explorer.worlds.derived import aruco_markers
from apf_explorer.worlds.geometry2d import pose_from_matrix
from apf_explorer.worlds.mission import find_mission, mission_of, mission_path, write_mission
from apf_explorer.worlds.model import (Link, Model, Shape, World, ZERO_POSE, pose_matrix,
                                       rotation_rpy)
from apf_explorer.worlds.placement import (TRAP_MODELS, move_cylinders, place_markers,
                                           place_trap, rounded)
from apf_explorer.worlds.scene import PARALLEL, analyse, marker_plate
from apf_explorer.worlds.sdf_reader import load_world, summary
from apf_explorer.worlds.sdf_writer import world_to_sdf


@dataclass
class GeneratedWorld:
    """A generated :class:`~apf_explorer.worlds.model.World`, its JSON ``metadata`` and
    its :class:`~apf_explorer.worlds.mission.WorldMission` (:func:`world_mission`)."""
    world: World
    metadata: dict
    mission: object = None


def _moved_model(model, pose):
    return replace(model, pose=tuple(float(v) for v in pose))


def _marker_pose(model, p):
    """Model pose putting the plate's back on the face: plate frame x = n, z = up."""
    link, plate = marker_plate(model)
    n = p.face.n
    plate_m = np.eye(4)
    plate_m[:3, :3] = rotation_rpy(0.0, 0.0, math.atan2(n[1], n[0]))
    xy = p.face_point + n * p.depth / 2.0
    plate_m[:3, 3] = (xy[0], xy[1], p.z)
    inner = pose_matrix(link.pose) @ pose_matrix(plate.pose)
    return pose_from_matrix(plate_m @ np.linalg.inv(inner))


def _box_model(name, centre, size, yaw, rgba):
    pose = (float(centre[0]), float(centre[1]), size[2] / 2.0, 0.0, 0.0, float(yaw))
    shapes = [Shape("collision", "box", ZERO_POSE, True, False, size=tuple(size)),
              Shape("visual", "box", ZERO_POSE, False, True, size=tuple(size),
                        rgba=tuple(rgba))]
    return Model(name, pose, True, [Link("link", ZERO_POSE, shapes)])


def _base(cfg, base):
    """(world, path, cfg) of the base world: ``base`` (with its own mission file) or the
    configuration's."""
    if base and os.path.abspath(base) != os.path.abspath(cfg.path(cfg.base_world)):
        world = load_world(base)
        return world, base, with_mission(cfg, mission_of(base), os.path.abspath(base))
    path = cfg.path(cfg.base_world)
    return load_world(path), path, cfg


def _common_metadata(kind, seed, scene, cfg, base_path):
    rel = os.path.relpath(base_path, PKG_DIR) if base_path.startswith(PKG_DIR) else base_path
    return {"generator": "apf_explorer.worlds.generator", "kind": kind, "seed": int(seed),
            "base_world": rel,
            "base": list(cfg.base), "spawn": list(cfg.spawn),
            "rooms": {r.name: {"interior": [round(v, 5) for v in r.interior],
                               "arrival": list(r.arrival)} for r in scene.rooms.values()},
            "robot_radius": cfg.robot_radius, "passage": round(cfg.passage, 4),
            "point_clearance": round(cfg.point_clearance, 4)}


def _marker_metadata(marker_id, room, position, normal, wall, original):
    return {"id": int(marker_id), "room": room, "position": rounded(position, 5),
            "normal": rounded(normal, 6), "wall": wall, "original": rounded(original, 5)}


def generate_world(seed, cfg=None, base=None):
    """Markers moved on their rooms' walls, cylinders moved a little: a GeneratedWorld."""
    cfg = cfg or load_config()
    world, base_path, cfg = _base(cfg, base)
    scene = analyse(world, cfg)
    rng = np.random.default_rng(int(seed))
    cylinders = move_cylinders(scene, cfg, rng)
    markers = place_markers(scene, cylinders, cfg, rng)
    by_model = {c.model: c for c in cylinders}
    by_marker = {p.model: p for p in markers}
    originals = {m.model: m for m in scene.markers}
    models = []
    for model in world.models:
        if model.name in by_model:
            old = {c.model: c for c in scene.cylinders}[model.name]
            delta = by_model[model.name].centre - old.centre
            pose = list(model.pose)
            pose[0] += float(delta[0])
            pose[1] += float(delta[1])
            model = _moved_model(model, pose)
        elif model.name in by_marker:
            model = _moved_model(model, _marker_pose(model, by_marker[model.name]))
        models.append(model)
    new = replace(world, name="%s_seed%d" % (world.name, int(seed)), models=models)
    meta = _common_metadata("random", seed, scene, cfg, base_path)
    placed = {m.model: m for m in aruco_markers(new)}
    meta["markers"] = [_marker_metadata(p.id, p.room, placed[p.model].position,
                                        placed[p.model].normal, p.face.model,
                                        originals[p.model].position) for p in markers]
    meta["cylinders"] = [{"model": c.model, "radius": c.radius,
                          "from": rounded(old.centre), "to": rounded(c.centre),
                          "shift": round(float(np.linalg.norm(c.centre - old.centre)), 4)}
                         for c, old in zip(cylinders, scene.cylinders)]
    meta["trap"] = None
    return GeneratedWorld(new, meta, world_mission(meta, cfg))


def trap_world(seed, cfg=None, base=None, variant=None):
    """The base world plus a trap: a GeneratedWorld. ``variant``: None (a U of three
    boxes across the configured leg), a :class:`TrapVariant`, or an index into
    :func:`trap_variants`."""
    cfg = cfg or load_config()
    if isinstance(variant, int):
        variants = trap_variants(cfg)
        if not variants:
            raise GeneratorError("generator.trap.legs: none configured")
        variant = variants[variant % len(variants)]
    world, base_path, cfg = _base(cfg, base)
    scene = analyse(world, cfg)
    clash = [m.name for m in world.models if m.name in TRAP_MODELS]
    if clash:
        raise GeneratorError("the base world already has a model named %s" % clash[0])
    rng = np.random.default_rng(int(seed))
    trap = place_trap(scene, scene.cylinders, cfg, rng, variant)
    boxes = [_box_model(n, c, s, y, cfg.trap.rgba) for n, c, s, y in trap.boxes()]
    new = replace(world, name="%s_trap_seed%d" % (world.name, int(seed)),
                  models=list(world.models) + boxes)
    meta = _common_metadata("trap", seed, scene, cfg, base_path)
    meta["markers"] = [_marker_metadata(m.id, scene.marker_room[m.id], m.position, m.normal,
                                        None, m.position) for m in scene.markers]
    meta["cylinders"] = [{"model": c.model, "radius": c.radius, "from": rounded(c.centre),
                          "to": rounded(c.centre), "shift": 0.0} for c in scene.cylinders]
    room = cfg.trap.marker_room if variant is None else variant.leg.marker_room
    target = [m.id for m in scene.markers if scene.marker_room[m.id] == room]
    meta["trap"] = dict(trap.metadata(), marker_room=room,
                        marker_id=target[0] if target else None)
    if variant is not None:
        meta["trap"].update(variant=variant.name, leg=variant.leg.name,
                            placement=variant.placement)
    return GeneratedWorld(new, meta, world_mission(meta, cfg))


def world_mission(meta, cfg):
    """The generated world's :class:`~apf_explorer.worlds.mission.WorldMission`: the base
    world's, each room's interior the one snapped to the SDF's faces (``meta['rooms']``)."""
    from dataclasses import replace as dc_replace
    rooms = []
    for r in cfg.mission.rooms:
        x0, x1, y0, y1 = (float(v) for v in meta["rooms"][r.name]["interior"])
        rooms.append(dc_replace(r, box=(x0, x1, y0, y1),
                                interior=((x0, y0), (x1, y0), (x1, y1), (x0, y1))))
    return dc_replace(cfg.mission, rooms=tuple(rooms), path="")


def metadata_path(world_path):
    """The JSON file next to a world file: NAME.world -> NAME.json."""
    root, _ = os.path.splitext(world_path)
    return root + ".json"


def save(generated, path):
    """Write the world to ``path``, its mission file and its metadata next to it; returns
    the world as :func:`apf_explorer.worlds.sdf_reader.load_world` reads it back (a check
    that it loads)."""
    meta = dict(generated.metadata, world=os.path.basename(path))
    how = "%s(%d)" % ("trap_world" if meta["kind"] == "trap" else "generate_world",
                      meta["seed"])            # (no double hyphen inside an XML comment)
    comment = ("%s world made by apf_explorer.worlds.generator.%s from %s with the\n"
               "configuration of config/montecarlo.yaml. Metadata (marker ids and rooms, what "
               "moved): %s" % (meta["kind"], how, meta["base_world"],
                               os.path.basename(metadata_path(path))))
    directory = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(directory, exist_ok=True)
        with open(path, "w") as fh:
            fh.write(world_to_sdf(generated.world, comment))
        write_json(metadata_path(path), meta)
        write_mission(mission_path(path), generated.mission,
                      "The mission of %s: the rooms, base and spawn pose of %s\n(its "
                      "interiors snapped to the wall faces), written by "
                      "apf_explorer.worlds.generator." % (os.path.basename(path),
                                                           meta["base_world"]))
    except OSError as err:
        raise GeneratorError("%s: cannot write (%s)" % (path, err.strerror or err)) from None
    return load_world(path)


def marker_rooms(world_path):
    """{marker id: room name} of the world at ``world_path``: from the metadata
    :func:`save` wrote next to it when there is one, else the markers of the SDF inside
    the interiors of the world's mission file; None when neither tells (no metadata and
    no mission file). MissionError for a mission file that is wrong."""
    meta = read_json(metadata_path(world_path))
    if isinstance(meta, dict) and isinstance(meta.get("markers"), list):
        try:
            return {int(m["id"]): str(m["room"]) for m in meta["markers"]}
        except (KeyError, TypeError, ValueError):
            pass
    mission = find_mission(world_path)
    return None if mission is None else mission.marker_rooms(load_world(world_path))


def load_metadata(world_path):
    """The metadata JSON written next to ``world_path`` by :func:`save`."""
    path = metadata_path(world_path)
    try:
        with open(path) as fh:
            return json.load(fh)
    except (OSError, ValueError) as err:
        raise GeneratorError("%s: cannot read the world's metadata (%s)"
                             % (path, getattr(err, "strerror", None) or err)) from None


def _facing(normal):
    """'+x', '-y', ... for an axis-aligned normal, else its heading in degrees."""
    for axis, name in ((0, "x"), (1, "y")):
        if abs(normal[axis]) > PARALLEL:
            return ("+" if normal[axis] > 0 else "-") + name
    return "%.0f deg" % math.degrees(math.atan2(normal[1], normal[0]))


def describe(meta):
    """Lines summarising a generated world's metadata."""
    lines = []
    for m in meta["markers"]:
        lines.append("marker %d (%s): (%.2f, %.2f, %.2f) facing %s%s" % (
            m["id"], m["room"], *m["position"], _facing(m["normal"]),
            "" if m["wall"] is None else " on %s" % m["wall"]))
    for c in meta["cylinders"]:
        if c["shift"]:
            lines.append("%s: moved %.2f m to (%.2f, %.2f)" % (c["model"], c["shift"],
                                                               *c["to"]))
    trap = meta.get("trap")
    if trap:
        lines.append("trap: %s %.2f m wide, %.2f m deep, back at (%.2f, %.2f), mouth toward "
                     "(%.2f, %.2f); search marker %s in %s"
                     % (trap.get("shape", "U"), trap["inner_width"], trap["depth"],
                        *trap["back"],
                        *trap["leg_start"], trap["marker_id"], trap["marker_room"]))
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m apf_explorer.worlds.generator",
        description="Write an unseen variant of the rooms world (markers moved on their "
                    "rooms' walls, cylinders moved) or a trap world, with its metadata "
                    "JSON next to it.")
    parser.add_argument("out", nargs="?",
                        help="world file to write (NAME.world; NAME.json beside it)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--trap", action="store_true", help="a trap world instead")
    parser.add_argument("--variant", type=int, help="with --trap: the trap variant's index "
                        "(leg, placement, shape; --list-variants) instead of the default U")
    parser.add_argument("--list-variants", action="store_true",
                        help="print the trap variants and exit")
    parser.add_argument("--base", help="base world, with its mission file beside it "
                        "(default: generator.base_world)")
    parser.add_argument("--config", help="configuration (default config/montecarlo.yaml)")
    args = parser.parse_args(argv)
    cfg = load_config(args.config, args.base)
    if args.list_variants:
        for i, v in enumerate(trap_variants(cfg)):
            print("%2d  %s (search marker of %s)" % (i, v.name, v.leg.marker_room))
        return 0
    if args.out is None:
        parser.error("the world file to write is required")
    if args.trap:
        gen = trap_world(args.seed, cfg, args.base, args.variant)
    else:
        gen = generate_world(args.seed, cfg, args.base)
    loaded = save(gen, args.out)
    print(summary(loaded))
    for line in describe(gen.metadata):
        print("  " + line)
    print("wrote %s, %s and %s" % (args.out, mission_path(args.out), metadata_path(args.out)))
    return 0


if __name__ == "__main__":
    run_main(main, "apf_explorer.worlds.generator")
