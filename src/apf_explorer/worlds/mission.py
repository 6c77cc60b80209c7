"""A world's own mission: ``NAME.mission.yaml`` beside ``NAME.world`` (rospy-free).

What a mission needs to know of a world besides its geometry: the rooms to visit, in
order (each one's ``interior``, ``arrival`` point and exploration settings), the ``base``
the robot returns to, and the ``spawn`` pose. The navigation reads it from its ``~world``
(unless ``~rooms`` / ``~base`` override it), the launch files take their default spawn
pose from it (:func:`main` ``--spawn``), the world generator copies its base world's and
writes one beside every world it makes, and the benchmarks (bench/mission,
bench/montecarlo, the campaigns, :mod:`apf_explorer.analysis.mission_checks`) tell with
it which room a marker is in and where the base is. The format::

    rooms:                            # visited in this order
      - name: room1
        interior: [5.1, 9.9, -9.9, -0.1]  # [m] [x_min, x_max, y_min, y_max], or a
                                          #     polygon [[x, y], [x, y], [x, y], ...]
        arrival: [7.8, -2.5]          # [m] where the robot goes first, inside the room
        direction: [0.0, -1.0]        # the way the room extends from it (default [0, -1])
        max_steps: 8                  # exploration steps at most (default 10)
    base: [0.0, 0.0]                  # [m] start and end of the mission (default: spawn)
    spawn: {x: 0.0, y: 0.0, yaw: 0.0} # [m, m, rad] (default 0 0 0)

A file that is not so is a :class:`MissionError`: one line naming the file and the key,
e.g. ``worlds/corridor.mission.yaml: rooms[1].arrival: expected [x, y], two finite
numbers, got [1.0]``.

Command line: ``python -m apf_explorer.worlds.mission WORLD`` checks the world's mission
and prints it with the room of every marker; ``--spawn x|y|yaw`` prints that coordinate
of the spawn pose (0 for a world without a mission file; the launch files' default).
"""
import math
import os
import sys
from dataclasses import dataclass
from typing import Optional, Tuple

from apf_explorer.errors import ArgumentParser, UserError, run_main

SUFFIX = ".mission.yaml"
ROOM_KEYS = ("name", "interior", "arrival", "direction", "max_steps")
TOP_KEYS = ("rooms", "base", "spawn")
DEFAULT_DIRECTION = (0.0, -1.0)
DEFAULT_MAX_STEPS = 10
#: [m] a marker plate this far outside a room's interior is still in it (its back is on
#: the wall face, 1 mm out; config/montecarlo.yaml's face_tolerance)
MARKER_TOLERANCE = 0.05


class MissionError(UserError):
    """A world's mission file is missing or wrong: one line naming the file and the key."""


def mission_path(world_path):
    """The mission file of a world: ``NAME.world`` -> ``NAME.mission.yaml``."""
    root, _ = os.path.splitext(world_path)
    return root + SUFFIX


@dataclass(frozen=True)
class MissionRoom:
    """A room: its ``interior`` outline (counter-clockwise points [m]; ``box`` when it was
    given as [x_min, x_max, y_min, y_max]), ``arrival`` point, the ``direction`` it extends
    in from there (unit vector) and ``max_steps`` of exploration."""
    name: str
    interior: Tuple[Tuple[float, float], ...]
    arrival: Tuple[float, float]
    direction: Tuple[float, float] = DEFAULT_DIRECTION
    max_steps: int = DEFAULT_MAX_STEPS
    box: Optional[Tuple[float, float, float, float]] = None

    def contains(self, p, tolerance=0.0):
        """True when ``p`` lies in the interior or within ``tolerance`` of its outline."""
        return _in_polygon(self.interior, p) or (
            tolerance > 0.0 and _outline_distance(self.interior, p) <= tolerance)

    def navigation_room(self):
        """The room as the navigation's ``~rooms`` entry."""
        return {"name": self.name, "goal": list(self.arrival),
                "direction": list(self.direction), "max_steps": self.max_steps}

    def as_dict(self):
        return {"name": self.name,
                "interior": list(self.box) if self.box else [list(p) for p in self.interior],
                "arrival": list(self.arrival), "direction": list(self.direction),
                "max_steps": self.max_steps}


@dataclass(frozen=True)
class WorldMission:
    """A world's mission (the module docstring has the format); ``path``: its file."""
    rooms: Tuple[MissionRoom, ...]
    base: Tuple[float, float] = (0.0, 0.0)
    spawn: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    path: str = ""

    def room(self, name):
        for r in self.rooms:
            if r.name == name:
                return r
        raise KeyError(name)

    def room_of(self, p, tolerance=0.0):
        """Names of the rooms ``p`` is in (usually one or none)."""
        return [r.name for r in self.rooms if r.contains(p, tolerance)]

    def marker_rooms(self, world, tolerance=MARKER_TOLERANCE):
        """{marker id: room name} of the ArUco markers of ``world`` (a loaded
        :class:`~apf_explorer.worlds.model.World`) that lie in a room; MissionError for a
        marker in two rooms."""
        from apf_explorer.worlds.derived import aruco_markers
        out = {}
        for m in aruco_markers(world):
            homes = self.room_of(m.position[:2], tolerance)
            if len(homes) > 1:
                raise MissionError("%s: marker %d at (%.2f, %.2f) is in rooms %s: interiors "
                                   "overlap" % (self.path, m.id, m.position[0], m.position[1],
                                                " and ".join(homes)))
            if homes:
                out[m.id] = homes[0]
        return out

    def navigation_rooms(self):
        return [r.navigation_room() for r in self.rooms]

    def as_dict(self):
        return {"rooms": [r.as_dict() for r in self.rooms], "base": list(self.base),
                "spawn": {"x": self.spawn[0], "y": self.spawn[1], "yaw": self.spawn[2]}}


# ------------------------------------------------------------------------ geometry


def _in_polygon(poly, p):
    """Even-odd rule (any simple polygon), points on the outline count as inside."""
    x, y = float(p[0]), float(p[1])
    if _outline_distance(poly, p) <= 1e-9:
        return True
    inside = False
    n = len(poly)
    for i in range(n):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % n]
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


def _outline_distance(poly, p):
    best = math.inf
    n = len(poly)
    for i in range(n):
        (ax, ay), (bx, by) = poly[i], poly[(i + 1) % n]
        dx, dy = bx - ax, by - ay
        denom = dx * dx + dy * dy
        t = 0.0 if denom == 0.0 else min(1.0, max(0.0, ((p[0] - ax) * dx + (p[1] - ay) * dy)
                                                  / denom))
        best = min(best, math.hypot(p[0] - (ax + t * dx), p[1] - (ay + t * dy)))
    return best


def _signed_area(poly):
    return 0.5 * sum(poly[i][0] * poly[(i + 1) % len(poly)][1]
                     - poly[(i + 1) % len(poly)][0] * poly[i][1] for i in range(len(poly)))


# ------------------------------------------------------------------------ parsing


def _number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _pair(value, where):
    if not (isinstance(value, (list, tuple)) and len(value) == 2 and all(map(_number, value))):
        raise MissionError("%s: expected [x, y], two finite numbers, got %r" % (where, value))
    return (float(value[0]), float(value[1]))


def _interior(value, where):
    """(outline, box) of an ``interior`` value."""
    if isinstance(value, (list, tuple)) and len(value) == 4 and all(map(_number, value)):
        x0, x1, y0, y1 = (float(v) for v in value)
        if not (x0 < x1 and y0 < y1):
            raise MissionError("%s: box %r: expected [x_min, x_max, y_min, y_max] with "
                               "x_min < x_max and y_min < y_max" % (where, list(value)))
        return ((x0, y0), (x1, y0), (x1, y1), (x0, y1)), (x0, x1, y0, y1)
    if not (isinstance(value, (list, tuple)) and len(value) >= 3
            and all(isinstance(p, (list, tuple)) for p in value)):
        raise MissionError("%s: expected a box [x_min, x_max, y_min, y_max] or a polygon "
                           "[[x, y], [x, y], [x, y], ...], got %r" % (where, value))
    poly = [_pair(p, "%s[%d]" % (where, i)) for i, p in enumerate(value)]
    area = _signed_area(poly)
    if abs(area) < 1e-6:
        raise MissionError("%s: the polygon has no area" % where)
    if area < 0:
        poly.reverse()
    return tuple(poly), None


def _room(item, i, names, where_file):
    where = "%s: rooms[%d]" % (where_file, i)
    if not isinstance(item, dict):
        raise MissionError("%s: expected a mapping {name, interior, arrival, direction, "
                           "max_steps}, got %r" % (where, item))
    extra = sorted(set(item) - set(ROOM_KEYS))
    if extra:
        raise MissionError("%s: unknown key %s (accepted: %s)"
                           % (where, ", ".join(map(str, extra)), ", ".join(ROOM_KEYS)))
    for key in ("name", "interior", "arrival"):
        if key not in item:
            raise MissionError("%s: %s missing (a room needs name, interior and arrival)"
                               % (where, key))
    name = item["name"]
    if not isinstance(name, str) or not name.strip() or name == "base":
        raise MissionError("%s.name: expected a non-empty name other than 'base', got %r"
                           % (where, name))
    if name in names:
        raise MissionError("%s.name: %r: a second room of that name" % (where, name))
    names.add(name)
    outline, box = _interior(item["interior"], where + ".interior")
    arrival = _pair(item["arrival"], where + ".arrival")
    room = MissionRoom(name, outline, arrival, box=box)
    if not room.contains(arrival):
        raise MissionError("%s.arrival: (%g, %g) is not inside the room's interior"
                           % (where, arrival[0], arrival[1]))
    direction = _pair(item.get("direction", list(DEFAULT_DIRECTION)), where + ".direction")
    norm = math.hypot(*direction)
    if norm < 1e-9:
        raise MissionError("%s.direction: expected a non-zero vector, got %r"
                           % (where, list(direction)))
    steps = item.get("max_steps", DEFAULT_MAX_STEPS)
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
        raise MissionError("%s.max_steps: expected an integer >= 0, got %r" % (where, steps))
    return MissionRoom(name, outline, arrival, (direction[0] / norm, direction[1] / norm),
                       steps, box)


def parse_mission(doc, path="<mission>"):
    """A checked :class:`WorldMission` from the YAML document ``doc`` of file ``path``."""
    if not isinstance(doc, dict):
        raise MissionError("%s: expected a mapping with rooms, base, spawn, got %r"
                           % (path, doc))
    extra = sorted(set(doc) - set(TOP_KEYS))
    if extra:
        raise MissionError("%s: unknown key %s (accepted: %s)"
                           % (path, ", ".join(map(str, extra)), ", ".join(TOP_KEYS)))
    rooms_in = doc.get("rooms")
    if not isinstance(rooms_in, list) or not rooms_in:
        raise MissionError("%s: rooms: expected a non-empty list of rooms {name, interior, "
                           "arrival, direction, max_steps}, got %r" % (path, rooms_in))
    names = set()
    rooms = tuple(_room(item, i, names, path) for i, item in enumerate(rooms_in))
    spawn_in = doc.get("spawn", {})
    if not isinstance(spawn_in, dict) or set(spawn_in) - {"x", "y", "yaw"}:
        raise MissionError("%s: spawn: expected {x, y, yaw} [m, m, rad], got %r"
                           % (path, spawn_in))
    spawn = []
    for key in ("x", "y", "yaw"):
        v = spawn_in.get(key, 0.0)
        if not _number(v):
            raise MissionError("%s: spawn.%s: expected a finite number, got %r" % (path, key, v))
        spawn.append(float(v))
    base = _pair(doc["base"], path + ": base") if "base" in doc else (spawn[0], spawn[1])
    return WorldMission(rooms, base, tuple(spawn), path)


def load_mission(path):
    """The checked :class:`WorldMission` of the mission file ``path``."""
    import yaml
    try:
        with open(path) as fh:
            doc = yaml.safe_load(fh)
    except FileNotFoundError:
        raise MissionError("%s: no such mission file" % path) from None
    except (OSError, yaml.YAMLError) as err:
        raise MissionError("%s: cannot read the mission file: %s"
                           % (path, " ".join(str(err).split()))) from None
    return parse_mission(doc, path)


def find_mission(world_path):
    """The :class:`WorldMission` beside ``world_path``, None when it has no mission file."""
    path = mission_path(world_path)
    return load_mission(path) if os.path.exists(path) else None


def mission_of(world_path):
    """The :class:`WorldMission` beside ``world_path``; MissionError when there is none."""
    mission = find_mission(world_path)
    if mission is None:
        raise MissionError("%s: the world has no mission file (%s beside it: its rooms, "
                           "base and spawn pose; README 'Your own world')"
                           % (world_path, os.path.basename(mission_path(world_path))))
    return mission


def navigation_mission(world_path, param_prefix="~"):
    """The mission of the navigation's ``~world`` when its ``~rooms`` or ``~base`` is empty
    (= the world's); a one-line error when there is no world or no mission file."""
    if not world_path:
        from apf_explorer.params import ParamError
        raise ParamError("parameter %sworld is empty and %srooms / %sbase are not set: "
                           "expected the world file (world:= launch argument), whose "
                           "mission file gives them" % ((param_prefix,) * 3))
    return mission_of(world_path)


def mission_yaml(mission, comment=""):
    """The text of a mission file for ``mission`` (``comment``: lines put on top)."""
    lines = ["# " + line if line else "#" for line in comment.splitlines()]
    lines.append("rooms:                 # visited in this order (apf_explorer.worlds.mission)")
    for r in mission.rooms:
        d = r.as_dict()
        lines.append("  - name: %s" % r.name)
        lines.append("    interior: %s   # [m]" % _flow(d["interior"]))
        lines.append("    arrival: %s   # [m]" % _flow(d["arrival"]))
        lines.append("    direction: %s" % _flow(d["direction"]))
        lines.append("    max_steps: %d" % r.max_steps)
    lines.append("base: %s             # [m]" % _flow(list(mission.base)))
    lines.append("spawn: {x: %r, y: %r, yaw: %r}   # [m, m, rad]" % mission.spawn)
    return "\n".join(lines) + "\n"


def _flow(value):
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_flow(v) for v in value) + "]"
    return repr(float(value))


def write_mission(path, mission, comment=""):
    """Write ``mission`` to ``path``; returns it as :func:`load_mission` reads it back."""
    with open(path, "w") as fh:
        fh.write(mission_yaml(mission, comment))
    return load_mission(path)


# ------------------------------------------------------------------------ command line


def describe(mission, world=None):
    """Lines summarising a mission (and the room of each of ``world``'s markers)."""
    lines = []
    markers = mission.marker_rooms(world) if world is not None else {}
    for r in mission.rooms:
        ids = sorted(i for i, room in markers.items() if room == r.name)
        lines.append("%s: arrival (%g, %g), direction (%g, %g), max_steps %d; markers %s"
                     % (r.name, *r.arrival, *r.direction, r.max_steps,
                        ", ".join(map(str, ids)) or "none"))
    lines.append("base (%g, %g), spawn x %g y %g yaw %g" % (*mission.base, *mission.spawn))
    if world is not None:
        from apf_explorer.worlds.derived import aruco_markers
        loose = sorted(m.id for m in aruco_markers(world) if m.id not in markers)
        if loose:
            lines.append("markers in no room: %s" % ", ".join(map(str, loose)))
    return lines


def main(argv=None):
    parser = ArgumentParser(prog="world_mission",
                            description="Check a world's mission file (NAME.mission.yaml "
                                        "beside NAME.world) and print it.")
    parser.add_argument("world", help="the .world file ('' with --spawn: no world, 0)")
    parser.add_argument("--spawn", choices=("x", "y", "yaw"),
                        help="print only this coordinate of the spawn pose (0 without a "
                             "mission file; launch files use it for their default)")
    args = parser.parse_args(argv)
    if args.spawn:
        mission = find_mission(args.world) if args.world else None
        spawn = mission.spawn if mission is not None else (0.0, 0.0, 0.0)
        print(repr(spawn[("x", "y", "yaw").index(args.spawn)]))
        return 0
    from apf_explorer.worlds.sdf_reader import load_world
    world = load_world(args.world)
    mission = mission_of(args.world)
    print("%s: %d rooms" % (mission.path, len(mission.rooms)))
    for line in describe(mission, world):
        print("  " + line)
    return 0


if __name__ == "__main__":
    run_main(lambda: main(sys.argv[1:]), "world_mission")
