"""The mission's configuration: the rooms, :class:`MissionConfig` (every tunable of
:class:`~apf_explorer.navigation.mission.Mission`, with its unit) and the checks of the
parameters that are not plain numbers (the rooms list, the target marker id).

Rospy-free; the navigation node fills :class:`MissionConfig` from its parameters.
"""
import math
from dataclasses import dataclass
from typing import List, Tuple

from apf_explorer.geometry import TWO_PI
from apf_explorer.params import ParamError

#: Upper bound of marker ids in the original dictionary (DICT_ARUCO_ORIGINAL: 1024 ids).
ARUCO_ORIGINAL_MAX_ID = 1023


@dataclass
class Room:
    name: str
    goal: Tuple[float, float]                    # arrival point [m]
    direction: Tuple[float, float] = (0.0, -1.0)  # into the room (unit vector)
    max_steps: int = 10                          # exploration steps at most


@dataclass
class MissionConfig:
    rooms: List[Room]
    base: Tuple[float, float] = (0.0, 0.0)
    target_id: int = 8
    arrive_tolerance: float = 0.3     # [m] a goal is reached within this distance ...
    arrive_speed: float = 0.15        # [m/s] ... at this speed or less
    pass_tolerance: float = 0.6       # [m] pass-through waypoints (retrace)
    rotate_speed: float = 0.5         # [rad/s] the report's 0.5
    rotate_angle: float = TWO_PI      # [rad] one full turn
    explore_step: float = 1.0         # [m] the report's "y decreased by 1"
    min_step: float = 0.4             # [m] a shorter remaining step means "far side"
    far_side_distance: float = 1.8    # [m] closest approach to the room's far side
    far_side_width: float = math.radians(10.0)   # [rad] half width of that look-up
    side_clearance: float = 0.0       # [m] zig-zag to this distance from side walls; 0 = off
    max_lateral: float = 2.0          # [m] largest sideways offset from the arrival line
    explore_leg_timeout: float = 40.0  # [s] an exploration step that takes longer ends there
    retrace: bool = True              # leave a room the way the robot came in
    retrace_distance: float = 3.5     # [m] of odometry path before the arrival point
    escape_back: float = 1.0          # [m] the report's manoeuvre: back ...
    escape_side: float = 3.0          # [m] ... sideways ("down 3 m") ...
    escape_forward: float = 1.0       # [m] ... forward
    escape_side_rule: str = 'open'    # 'open' | 'report' (negative y) | 'random'
    escape_speed: float = 0.3         # [m/s] setpoint speed of the moves
    escape_stop_range: float = 0.4    # [m] a move stops at a lidar range below this
    escape_stop_width: float = math.radians(45.0)  # [rad] half width, around the motion
    move_tolerance: float = 0.15      # [m] a move is complete this close to its end
    move_timeout: float = 6.0         # [s] beyond the move's nominal duration
    same_radius: float = 1.0          # [m] a minimum this close to an earlier one repeats it
    random_min: float = 1.0           # [m] random move length, first repeat
    random_max: float = 2.5           # [m]
    random_cap: float = 6.0           # [m] longest random move
    stall_time: float = 12.0          # [s] no progress for this long = trapped; 0 = off
    stall_progress: float = 0.3       # [m] progress that counts
    oscillation_window: float = 0.0   # [s] moved less than oscillation_distance over this
    oscillation_distance: float = 0.3  # [m]   window = trapped (oscillating); 0 = off
    global_fallback: bool = False     # on a local minimum: plan on the map (issue 14)
    lookahead: float = 1.0            # [m] of path ahead of the robot: the APF's goal
    release_distance: float = 1.0     # [m] plain APF again this far past the minimum ...
    path_deviation: float = 1.0       # [m] farther than this from the path: replan
    max_replans: int = 3              # failed detours on one leg before the escapes
    detour_eta_0: float = 0.0         # [m] APF range of influence on a detour; 0 = the APF's
    detour_speed: float = 0.0         # [m/s] APF setpoint speed clamp on a detour; 0 = the APF's
    repeat_eta_0: float = 0.0         # [m] ... on a detour from a minimum met twice; 0 = detour_eta_0
    avoid_radius: float = 0.0         # [m] a minimum met twice: its disc costs more to plan through
    avoid_cost: float = 0.0           # [-] extra cost per metre in it, per repeat; 0 = off
    max_time: float = 900.0           # [s] simulated; beyond it the mission aborts
    marker_max_id: int = ARUCO_ORIGINAL_MAX_ID


_ROOM_KEYS = {'name', 'goal', 'direction', 'max_steps'}


def _pair(value, what):
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                       and math.isfinite(v) for v in value)):
        raise ParamError("%s=%r: expected [x, y], two finite numbers" % (what, value))
    return (float(value[0]), float(value[1]))


def parse_rooms(value, name='~rooms'):
    """Check the ``rooms`` parameter: a non-empty list of {name, goal: [x, y],
    direction: [dx, dy] (optional, default [0, -1]), max_steps (optional)}."""
    if not isinstance(value, (list, tuple)) or not value:
        raise ParamError("parameter %s=%r: expected a non-empty list of rooms "
                         "({name, goal: [x, y], direction: [dx, dy], max_steps})"
                         % (name, value))
    rooms, names = [], set()
    for i, item in enumerate(value):
        where = "parameter %s[%d]" % (name, i)
        if not isinstance(item, dict) or 'name' not in item or 'goal' not in item:
            raise ParamError("%s=%r: expected a mapping with at least name and goal"
                             % (where, item))
        extra = set(item) - _ROOM_KEYS
        if extra:
            raise ParamError("%s: unknown key(s) %s (accepted: %s)"
                             % (where, ", ".join(sorted(extra)), ", ".join(sorted(_ROOM_KEYS))))
        room_name = item['name']
        if not isinstance(room_name, str) or not room_name.strip() or room_name in names:
            raise ParamError("%s.name=%r: expected a non-empty, unique name"
                             % (where, room_name))
        names.add(room_name)
        goal = _pair(item['goal'], where + ".goal")
        direction = _pair(item.get('direction', [0.0, -1.0]), where + ".direction")
        norm = math.hypot(*direction)
        if norm < 1e-9:
            raise ParamError("%s.direction=%r: expected a non-zero vector"
                             % (where, list(direction)))
        steps = item.get('max_steps', 10)
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
            raise ParamError("%s.max_steps=%r: expected an integer >= 0" % (where, steps))
        rooms.append(Room(room_name, goal, (direction[0] / norm, direction[1] / norm), steps))
    return rooms


def parse_marker_id(value, name='~marker_id', max_id=ARUCO_ORIGINAL_MAX_ID):
    """The target id from a parameter or an answer: an int in 0..max_id.

    Accepts ints and strings of an integer (e.g. from a terminal); raises ParamError
    with one line otherwise.
    """
    accepted = "an integer id in 0..%d (DICT_ARUCO_ORIGINAL)" % max_id
    if isinstance(value, bool):
        raise ParamError("%s=%r: expected %s" % (name, value, accepted))
    if isinstance(value, str):
        text = value.strip()
        try:
            value = int(text, 10)
        except ValueError:
            raise ParamError("%s=%r: not an integer; expected %s" % (name, text, accepted))
    if isinstance(value, float):
        if not value.is_integer():
            raise ParamError("%s=%r: not an integer; expected %s" % (name, value, accepted))
        value = int(value)
    if not isinstance(value, int):
        raise ParamError("%s=%r: expected %s" % (name, value, accepted))
    if not 0 <= value <= max_id:
        raise ParamError("%s=%d: out of range; expected %s" % (name, value, accepted))
    return value
