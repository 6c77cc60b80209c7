"""The ``mobile_navigation_node``: online APF planner + I/O-linearization controller +
the marker-search mission, technical report chapter 6.

Thin rospy layer over the rospy-free cores:
:mod:`apf_explorer.navigation.apf` (eqs. 17-35), :mod:`apf_explorer.navigation.controller`
(eqs. 36-46) and :mod:`apf_explorer.navigation.mission` (sections 6.1.5, 6.1.6).

Two threads at 100 Hz of simulated time, as the report's boost threads: the planner
(steps the mission, which runs the APF or a manoeuvre, and publishes the setpoints
under a lock) and the controller (tracks the latest setpoints with the odometry it
has, publishes the wheel commands). Both wait for the first odometry (and the planner
for the first scan); the subscriber callbacks run in rospy's own threads.

Topics (relative names; the launch file runs the node in the root namespace, so
``navigation/setpoint`` is ``/navigation/setpoint``):

- subscribes ``odom`` (nav_msgs/Odometry: pose in the odometry frame, twist in the
  child frame per REP 105; the only localisation), ``scan`` (sensor_msgs/LaserScan),
  ``aruco_marker_publisher/markers_list`` (std_msgs/UInt32MultiArray; every listed id
  counts, not only index 0; the ArUco node sends one per camera frame, empty when it
  reads nothing, so it is watched for staleness like /odom and /scan);
- publishes ``left_wheel_velocity_controller/command`` and
  ``right_wheel_velocity_controller/command`` (std_msgs/Float64, rad/s),
  ``mission/status`` (std_msgs/String, latched: "<state> room=<room>: <detail>";
  "stopped room=<room>: no /scan for 0.3 s ..." while the stale-input stop holds the
  wheels, the mission's line again when the data returns),
  ``mission/result`` (std_msgs/String, latched: the result record as JSON, once, at the
  end; :mod:`apf_explorer.navigation.result`), ``navigation/setpoint`` (nav_msgs/Odometry: pose = position setpoint, twist =
  velocity setpoint; the robot's own position and zero while turning or stopped; every
  controller cycle, 100 Hz, so the simulator's lockstep can wait on it),
  ``navigation/tracking_error`` (std_msgs/Float64, the norm of eq. 46 on the point B,
  100 Hz), ``navigation/scan_to_command_latency`` (std_msgs/Float64 [s, simulated]:
  with every wheel command that tracks a planner step, now minus the header stamp of
  the /scan that fed that step, on this node's clock, which the lockstepped simulator
  runs ahead of within its slack (values down to -15 ms with the defaults); none while
  the stale-input stop holds the wheels),
  ``navigation/markers`` (visualization_msgs/MarkerArray: goals, the total APF force
  as an arrow, local-minimum events), ``navigation/odom_path`` (nav_msgs/Path of the
  odometry), ``navigation/apf_force`` (geometry_msgs/Vector3Stamped: the total APF force
  f_t [m/s^2] of every planner step, stamped with the step's time, from the planner
  thread: bench/rates measures the planner's own rate and lag on it).

Safety: an input older than ``~stale_timeout`` (the id list: ``~markers_stale_timeout``)
holds the wheels at zero until it is fresh again
(:class:`~apf_explorer.navigation.safety.InputWatch`); one older than
``~max_stale_time`` ends the mission ``aborted`` ("no /odom for 30.0 s ..."), the robot
stopped: a dead ArUco node ends it so, never ``not_found``. Before each cycle the
controller waits for an /odom older than ``~odom_wait_age`` or a /scan older than
``~scan_wait_age`` whose messages are still on their way (with the setpoint held, so
the lockstepped simulator waits too), at most ``~input_wait_wall`` of wall time
(:class:`~apf_explorer.navigation.safety.CatchUp`; ``input_waits`` in the result). A message with non-finite or
absurd values (:mod:`apf_explorer.inputcheck`: a NaN pose, a scan of NaNs, an id beyond
the dictionary) is refused as missing data, counted (``refused_inputs`` in the result)
and logged once per ``~warn_period``. An exception in the planner or controller thread zeroes the wheels and ends the
mission ``aborted`` with the error as the reason: one line on the screen, the traceback
in the node's log file only.

At the end of the mission it stops the wheels, writes ``~result_file`` (JSON; empty =
none) and exits: status 0 for the outcomes found and not_found, 1 for aborted; a bad
parameter is one line on stderr and status 2 before anything moves.
"""
import json
import logging
import math
import sys
import threading
import time

import numpy as np

import rospy
from geometry_msgs.msg import Point, PoseStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from std_msgs.msg import ColorRGBA, Float64, String, UInt32MultiArray
from visualization_msgs.msg import Marker, MarkerArray

from apf_explorer import inputcheck, params, rawmsg
from apf_explorer.errors import UserError, run_main
from apf_explorer.interfaces import Interface, publishes, subscribes
from apf_explorer.jsonio import write_json
from apf_explorer.navigation.apf import ApfGains, ApfPlanner
from apf_explorer.navigation.controller import IoLinController
from apf_explorer.navigation.idconfirm import IdConfirmation
from apf_explorer.navigation.mission import (ARUCO_ORIGINAL_MAX_ID, Mission, MissionConfig,
                                             Observation, Scan, parse_marker_id,
                                             parse_rooms)
from apf_explorer.navigation import result as mission_result
from apf_explorer.navigation.safety import CatchUp, InputWatch, control_cycle
from apf_explorer.paramschema import FrameId, Param, Schema
from apf_explorer.robotgeometry import WHEEL_RADIUS, WHEEL_SEPARATION, robot_geometry
from apf_explorer.simrate import SimRate, request_rates, synchronous_publisher
from apf_explorer.tfcache import RawTfListener, TfCache, TfLookupError
from apf_explorer.worlds.mission import MissionError, navigation_mission
from apf_explorer.geometry import quaternion_yaw
# global fallback on /map (issue 14)
from nav_msgs.msg import OccupancyGrid
from rospy.numpy_msg import numpy_msg
from apf_explorer.navigation.global_planner import GlobalPlanner, GridMap, PlannerConfig

PROG = 'navigation'
WORLD_ERROR_GRACE = 30.0     # [s wall] see _main
#: the ArUco node's id list, published for every camera frame it processes (empty when
#: it reads nothing): the input whose staleness says the detector is alive
MARKERS_TOPIC = 'aruco_marker_publisher/markers_list'
PROMPT = "Set the id to search among 8, 26 and 582: "
PROFILES = ('default', 'report')
_MISSING = object()
#: traceback of a thread's error: the node's log file only (the root logger's file
#: handler; rospy's screen handler hangs on the 'rosout' logger)
_file_log = logging.getLogger('apf_explorer.navigation')


def profiled(get_param, profile):
    """``get_param`` that first looks in ``~profiles/<profile>/`` (profile != default)."""
    if profile == 'default':
        return get_param

    def get(name, default):
        value = get_param('~profiles/%s/%s' % (profile, name.lstrip('~')), _MISSING)
        return get_param(name, default) if value is _MISSING else value
    return get


SCHEMA = Schema('mobile_navigation_node', 'config/navigation.yaml', [
    Param('profile', 'default', str, '', "default, or a profile of ~profiles whose "
          "entries replace the parameters' values (launch arg)", choices=PROFILES,
          in_yaml=False),
    Param('marker_id', '', None, '', "the id to search for, an integer in 0..1023; "
          "empty or ask = ask on the terminal (launch arg; resolve_marker_id)", in_yaml=False),
    Param('planner_rate', 100.0, float, 'Hz',
          "simulated time; the report's planner thread", above=0),
    Param('controller_rate', 100.0, float, 'Hz',
          "simulated time; the report's controller thread (Ts 10 ms)", above=0),
    Param('max_dt_factor', 5.0, float, '-',
          "a late cycle integrates at most this many nominal periods", minimum=1.0),
    Param('stale_timeout', 0.3, float, 's',
          "simulated; odometry or scan older than this stops the wheels", above=0),
    Param('max_stale_time', 30.0, float, 's',
          "simulated; an input missing (or stale) this long is lost for good: the mission "
          "ends aborted, \"no /odom for 30.0 s ...\", the robot stopped (while the wheels are "
          "held the mission is not stepped, so its max_time would never come)", above=0),
    Param('odom_wait_age', 0.001, float, 's',
          "simulated; before a cycle the controller waits", above=0),
    Param('scan_wait_age', 0.1, float, 's',
          "simulated; ... and for a /scan older than this", above=0),
    Param('input_wait_wall', 1.0, float, 's wall',
          "... at most this long; an input given up on is not waited for until it returns",
          above=0),
    Param('warn_period', 2.0, float, 's',
          "throttle period of repeated warnings (and of the stopped status line's age while "
          "the stop lasts)", above=0),
    Param('markers_stale_timeout', 2.0, float, 's',
          "simulated; the ArUco id list (one per 10 Hz camera frame, empty when nothing is "
          "read) older than this stops the wheels as stale_timeout does for /odom and /scan,"
          " and past max_stale_time ends the mission aborted: a dead detector is never "
          "not_found (longer than stale_timeout: a frame's detection may lag)", above=0),
    Param('markers_stale_wall', 2.0, float, 's wall',
          "... and older than this in wall time too", above=0),
    Param('marker_confirm_frames', 2, int, '-',
          "an ArUco id counts once listed in this many of the last marker_confirm_window "
          "frames (1: at its first read, the report's)", minimum=1),
    Param('marker_confirm_window', 5, int, '-',
          "... camera frames (markers_list messages, one per frame)", minimum=1),
    Param('max_abs_position', 1000.0, float, 'm',
          "an /odom position farther than this from the origin is absurd", above=0),
    Param('max_input_speed', 10.0, float, 'm/s',
          "an /odom speed above this is absurd (the robot: ~1 m/s)", above=0),
    Param('min_valid_fraction', 0.5, float, '-',
          "a scan with fewer non-NaN ranges than this is missing data",
          minimum=0.0, maximum=1.0),
    Param('odom_frame', 'odom', FrameId, '',
          "frame of /odom's pose, of the goals and of the published setpoints"),
    Param('base_frame', 'robot_footprint', FrameId, '',
          "robot frame; the lidar's pose in it comes from tf"),
    Param('tf_timeout', 10.0, float, 's', "to find the lidar's pose in tf at start", above=0),
    Param('odom_rate', 0.0, float, 'Hz sim',
          "/odom as this node asks the odometry for it", minimum=0.0),
    Param('tf_rate', 5.0, float, 'Hz sim',
          "/tf from the odometry (only map -> odom is read here, with each /map; "
          "robot_state_publisher's wheels come whole; 0 = all)", minimum=0.0),
    Param('seed', 0, int, '', 'random escapes (numpy generator seed)', minimum=0),
    Param('result_file', '', str, '',
          "JSON result written at the end; \"\" = none (launch arg)"),
    Param('world', '', str, '',
          "the world file; its mission file (NAME.mission.yaml beside it) gives the rooms, "
          "the base and the spawn pose unless ~rooms / ~base are set (launch arg)",
          in_yaml=False),
    Param('rooms', [], list, '',
          "empty: the world's rooms; else {name, goal: [x, y], direction, max_steps} "
          "each, replacing them", group='mission'),
    Param('base', [], list, 'm',
          "start and end of the mission; [] = the world's base", group='mission'),
    Param('k_a', 1.7, float, '',
          "attractive gain (report 1.6); cruise speed ~ k_a / k_d = 0.85 m/s",
          above=0, group='gains'),
    Param('k_r', 0.08, float, '', 'repulsive gain (report 0.08)', minimum=0.0, group='gains'),
    Param('k_d', 2.0, float, '1/s',
          "damping k, eq. 34 (report 2.5)", minimum=0.0, group='gains'),
    Param('eta_0', 2.0, float, 'm',
          "range of influence of the fake obstacles (report 2)", above=0, group='gains'),
    Param('gamma', 2.0, float, '',
          "repulsive exponent, eq. 25 (report 2)", minimum=1.0, group='gains'),
    Param('sector_deg', 180.0, float, 'deg',
          "lidar sector ahead that repels", minimum=1.0, maximum=360.0, group='gains'),
    Param('switch_radius', 1.0, float, 'm',
          "conic -> paraboloid switch, eq. 21", above=0, group='gains'),
    Param('max_setpoint_speed', 1.0, float, 'm/s',
          "clamp of the velocity setpoint (anti wind-up); 0 = none",
          minimum=0.0, group='gains'),
    Param('lm_force', 0.05, float, '', 'eq. 35: |f_t| below this ...', above=0, group='gains'),
    Param('lm_potential', 0.5, float, '',
          "eq. 35: ... while U_t is above this", minimum=0.0, group='gains'),
    Param('lm_grace', 1.0, float, 's',
          "\"not at the start\": eq. 35 is ignored this long after a reset",
          minimum=0.0, group='gains'),
    Param('lm_persist', 0.2, float, 's',
          "eq. 35 must hold this long (0 = one cycle, as the report)",
          minimum=0.0, group='gains'),
    Param('b', 0.1, float, 'm',
          "point B ahead of the wheel axle (report 0.1)", above=0, group='controller'),
    Param('k1', 0.1, float, '1/s',
          "position gain on y1 (report 0.1)", minimum=0.0, group='controller'),
    Param('k2', 0.1, float, '1/s',
          "position gain on y2 (report 0.1)", minimum=0.0, group='controller'),
    WHEEL_RADIUS.grouped('controller'),
    WHEEL_SEPARATION.grouped('controller'),
    Param('max_wheel_speed', 9.0, float, 'rad/s',
          "both wheels scaled down together beyond it; 0 = none",
          minimum=0.0, group='controller'),
    Param('max_wheel_accel', 30.0, float, 'rad/s^2',
          "rate limiter (the report's future-work filter); 0 = off",
          minimum=0.0, group='controller'),
    Param('arrive_tolerance', 0.3, float, 'm',
          "a goal is reached within this distance ...", above=0, group='mission'),
    Param('arrive_speed', 0.15, float, 'm/s',
          "... at this speed or less", above=0, group='mission'),
    Param('rotate_speed', 1.4, float, 'rad/s',
          "w of the 360-degree turn, v = 0 (report 0.5)", above=0, group='mission'),
    Param('rotate_angle_deg', 360.0, float, 'deg',
          "one full turn, measured on the odometry yaw",
          minimum=1.0, maximum=720.0, group='mission'),
    Param('explore_step', 1.5, float, 'm',
          "each step moves the goal this far into the room (report 1)",
          above=0, group='mission'),
    Param('min_step', 0.4, float, 'm',
          "if less than this is left before the far side: explored",
          minimum=0.0, group='mission'),
    Param('far_side_distance', 1.8, float, 'm',
          "the robot stops this far from the room's far side (lidar)",
          minimum=0.0, group='mission'),
    Param('far_side_width_deg', 10.0, float, 'deg',
          "half width of the lidar look-up toward the far side",
          minimum=0.5, maximum=90.0, group='mission'),
    Param('side_clearance', 1.6, float, 'm',
          "> 0: zig-zag toward the side walls, stopping this far from them",
          minimum=0.0, group='mission'),
    Param('max_lateral', 2.0, float, 'm',
          "largest zig-zag offset from the arrival point's line",
          minimum=0.0, group='mission'),
    Param('explore_leg_timeout', 40.0, float, 's',
          "an exploration step taking longer turns where it is", minimum=0.0, group='mission'),
    Param('retrace', True, bool, '',
          "go back out the way the robot came in (arrival point, then ...)", group='mission'),
    Param('retrace_distance', 3.5, float, 'm',
          "... the odometry-path point this far before the arrival",
          minimum=0.0, group='mission'),
    Param('pass_tolerance', 0.6, float, 'm',
          "pass-through waypoints count as reached this close", above=0, group='mission'),
    Param('escape_back', 1.0, float, 'm',
          "the \"[\" / \"]\" manoeuvre: back (away from the goal) ...",
          minimum=0.0, group='mission'),
    Param('escape_side', 3.0, float, 'm', '... sideways ...', minimum=0.0, group='mission'),
    Param('escape_forward', 1.0, float, 'm', '... forward', minimum=0.0, group='mission'),
    Param('escape_side_rule', 'open', str, '',
          "open (side the lidar sees freer) | report (negative y) | random",
          choices=('open', 'report', 'random'), group='mission'),
    Param('escape_speed', 0.3, float, 'm/s',
          "setpoint speed of the manoeuvre's moves", above=0, group='mission'),
    Param('escape_stop_range', 0.4, float, 'm',
          "a move stops when a lidar range toward its direction is below",
          above=0, group='mission'),
    Param('escape_stop_width_deg', 45.0, float, 'deg',
          "half width of \"toward its direction\"",
          minimum=1.0, maximum=90.0, group='mission'),
    Param('move_tolerance', 0.15, float, 'm',
          "a move is complete this close to its end point", above=0, group='mission'),
    Param('move_timeout', 6.0, float, 's',
          "beyond its nominal duration a move ends anyway", minimum=0.0, group='mission'),
    Param('same_radius', 1.0, float, 'm',
          "a minimum this close to an earlier one (same goal) repeats it",
          above=0, group='mission'),
    Param('random_min', 1.0, float, 'm',
          "random move length on the first repeat: uniform in", above=0, group='mission'),
    Param('random_max', 2.5, float, 'm',
          "[random_min, random_max] times the repeat count ...", above=0, group='mission'),
    Param('random_cap', 6.0, float, 'm', '... at most this', above=0, group='mission'),
    Param('stall_time', 12.0, float, 's',
          "no progress toward the goal for this long = trapped; 0 = off",
          minimum=0.0, group='mission'),
    Param('stall_progress', 0.3, float, 'm',
          "the progress that counts", minimum=0.0, group='mission'),
    Param('max_time', 900.0, float, 's',
          "simulated; the mission aborts beyond it", above=0, group='mission'),
    Param('global_fallback', True, bool, '',
          "false = the report's escapes only", group='mission'),
    Param('oscillation_window', 6.0, float, 's',
          "simulated: moved less than oscillation_distance over this",
          minimum=0.0, group='mission'),
    Param('oscillation_distance', 0.3, float, 'm',
          "window (goal farther than switch_radius) = a minimum; 0 = off",
          minimum=0.0, group='mission'),
    Param('lookahead', 1.0, float, 'm',
          "of path ahead of the robot's nearest path point: the APF's goal",
          above=0, group='mission'),
    Param('release_distance', 1.0, float, 'm',
          "the plain APF again once this far from the minimum", above=0, group='mission'),
    Param('path_deviation', 1.0, float, 'm',
          "the robot this far from the path: replan", above=0, group='mission'),
    Param('max_replans', 3, int, '',
          "detours on one leg that did not get past, before the escapes",
          minimum=0, group='mission'),
    Param('detour_eta_0', 0.8, float, 'm',
          "range of influence of the fake obstacles while a path is followed",
          minimum=0.0, group='mission'),
    Param('detour_speed', 0.5, float, 'm/s',
          "clamp of the velocity setpoint while a path is followed",
          minimum=0.0, group='mission'),
    Param('repeat_eta_0', 0.5, float, 'm',
          "range of influence while following the path from a minimum met twice",
          minimum=0.0, group='mission'),
    Param('avoid_radius', 0.75, float, 'm',
          "disc round a minimum met twice, costlier to plan through ...",
          minimum=0.0, group='mission'),
    Param('avoid_cost', 10.0, float, '-',
          "... by this much per metre, per repeat", minimum=0.0, group='mission'),
    Param('robot_radius', 0.5, float, 'm',
          "cells nearer than this to an obstacle are not enterable: the path uses gaps of "
          "1.0 m and more, those the APF gets through (the robot's half width is 0.225 m, "
          "its bounding circle 0.31 m; at 0.30 paths led through the 0.9 m between cylinder "
          "1 and room 1's wall, where the APF stops)", minimum=0.0, group='global_planner'),
    Param('inflation_margin', 0.3, float, 'm',
          "beyond robot_radius, a band of cost rising toward obstacles",
          minimum=0.0, group='global_planner'),
    Param('margin_cost', 8.0, float, '-',
          "extra cost per metre at the band's inner edge (0 at its outer)",
          minimum=0.0, group='global_planner'),
    Param('unknown_cost', 1.0, float, '-',
          "extra cost per metre through unknown cells (allowed)",
          minimum=0.0, group='global_planner'),
    Param('occupied_threshold', 50, int, '0..100',
          "a /map cell at or above this is an obstacle (the mapping node publishes 100 "
          "occupied, 0 free, -1 unknown)", minimum=1, maximum=100, group='global_planner'),
    Param('start_search_radius', 0.6, float, 'm',
          "a start inside the lethal band plans from the nearest free cell",
          minimum=0.0, group='global_planner'),
    Param('goal_search_radius', 1.0, float, 'm',
          "a goal inside it is moved to the nearest free cell within this",
          minimum=0.0, group='global_planner'),
    Param('viz_rate', 5.0, float, 'Hz',
          "simulated; /navigation/markers (force arrow, goal, minima)", above=0),
    Param('force_arrow_scale', 0.5, float, 'm per m/s^2',
          "length of the force arrow", above=0),
    Param('path_spacing', 0.1, float, 'm',
          "between the poses of /navigation/odom_path", above=0),
    Param('path_every', 5, int, '',
          "/navigation/odom_path is published every path_every-th markers update", minimum=1),
], doc="APF planner, I/O-linearization controller and the marker-search mission, "
       "report chapter 6 (`apf_explorer.navigation.node`).",
   sections={'profiles': "{name: {parameter: value}}: `profile:=report` takes the values of "
             "`profiles/report` (the report's exact gains) over the parameters' own."})

#: read in degrees, used in radians: parameter -> the name the cores take
_DEGREES = {'sector_deg': 'sector', 'rotate_angle_deg': 'rotate_angle',
            'far_side_width_deg': 'far_side_width', 'escape_stop_width_deg': 'escape_stop_width'}


def read_params(get_param):
    """Read and check every private parameter (:data:`SCHEMA`; ~marker_id is
    :func:`resolve_marker_id`'s); returns a dict, the cores' arguments grouped in
    ``gains``, ``controller``, ``mission`` and ``global_planner``; the controller's
    wheel geometry is :func:`apf_explorer.robotgeometry.robot_geometry`'s
    (``robot_description``'s unless ``~wheel_radius`` / ``~wheel_separation`` override
    it), ``wheel_geometry_origin`` one line saying where it came from.

    Raises :class:`apf_explorer.params.ParamError` (one line) on a bad value.
    """
    profile = SCHEMA['profile'].check(get_param('~profile', 'default'))
    if profile != 'default' and get_param('~profiles/' + profile, _MISSING) is _MISSING:
        raise params.ParamError("parameter ~profile=%r: no ~profiles/%s in the parameter "
                                "server (load config/navigation.yaml)" % (profile, profile))
    v = SCHEMA.read(profiled(get_param, profile))
    v['profile'] = profile
    for key in ('stale_timeout', 'markers_stale_timeout'):
        if v['max_stale_time'] <= v[key]:
            raise params.ParamError("parameter ~max_stale_time=%r: expected more than "
                                    "~%s=%r [s]" % (v['max_stale_time'], key, v[key]))
    if v['marker_confirm_frames'] > v['marker_confirm_window']:
        raise params.ParamError("parameter ~marker_confirm_frames=%r: expected at most "
                                "~marker_confirm_window=%r" % (v['marker_confirm_frames'],
                                                               v['marker_confirm_window']))
    for key in ('odom_wait_age', 'scan_wait_age'):
        if v[key] >= v['stale_timeout']:
            raise params.ParamError("parameter ~%s=%r: expected less than ~stale_timeout="
                                    "%r [s]" % (key, v[key], v['stale_timeout']))
    v['result_file'] = v['result_file'].strip()
    p = {k: v[k] for k in SCHEMA.names if SCHEMA[k].group is None and k != 'marker_id'}
    groups = {}
    for group in ('gains', 'controller', 'mission', 'global_planner'):
        groups[group] = {_DEGREES.get(k, k): math.radians(x) if k in _DEGREES else x
                         for k, x in v.group(group).items()}
    controller = groups['controller']
    geometry, p['wheel_geometry_origin'] = robot_geometry(
        get_param, controller['wheel_radius'], controller['wheel_separation'])
    controller.update(wheel_radius=geometry.radius, wheel_separation=geometry.separation)
    gains = groups['gains']
    gains['max_speed'] = gains.pop('max_setpoint_speed')
    gains['dt'] = 1.0 / p['planner_rate']
    m = groups['mission']
    mission = None
    if not m['rooms'] or not m['base']:
        mission = navigation_mission(v['world'])
    m['rooms'] = parse_rooms(m['rooms'] or mission.navigation_rooms(),
                             '~rooms' if m['rooms'] else mission.path + ': rooms')
    base = m['base'] or list(mission.base)
    if (len(base) != 2
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in base)):
        raise params.ParamError("parameter ~base=%r: expected [x, y] in metres" % (base,))
    m['base'] = (float(base[0]), float(base[1]))
    if m['random_max'] < m['random_min']:
        raise params.ParamError("parameters ~random_min=%r > ~random_max=%r: expected "
                                "random_min <= random_max" % (m['random_min'], m['random_max']))
    gp = groups['global_planner']
    gp['margin'] = gp.pop('inflation_margin')
    p.update(gains=gains, controller=groups['controller'], mission=m, global_planner=gp)
    return p


#: ``~marker_id`` values that mean "ask on the terminal" (roslaunch drops an empty
#: ``marker_id:=`` from its command line, so the launch files' default would apply).
ASK = ('', 'ask')


def resolve_marker_id(get_param, stdin=None, stdout=None):
    """The target id: ``~marker_id`` if set (checked, one-line error otherwise); when it
    is unset, empty or ``ask`` and stdin is a terminal, asked as the original did, again
    after every answer that is not an id; unset without a terminal is an error."""
    stdin = stdin or sys.stdin
    stdout = stdout or sys.stdout
    value = get_param('~marker_id', '')
    if not (isinstance(value, str) and value.strip().lower() in ASK):
        return parse_marker_id(value, 'parameter ~marker_id')
    if not (hasattr(stdin, 'isatty') and stdin.isatty()):
        raise params.ParamError(
            "parameter ~marker_id is %s and stdin is not a terminal to ask on: give "
            "marker_id:=<id> (an integer in 0..%d, e.g. 8, 26 or 582)"
            % ("not set" if not value.strip() else "%r" % value, ARUCO_ORIGINAL_MAX_ID))
    while True:
        stdout.write(PROMPT)
        stdout.flush()
        line = stdin.readline()
        if not line:
            raise params.ParamError("no marker id given (end of input on stdin)")
        try:
            return parse_marker_id(line, 'answer')
        except params.ParamError as err:
            stdout.write("%s\n" % err)


def input_watch(cfg, odom, scan, markers, wall_clock=time.monotonic):
    """The stale-input watch of the node's three inputs (their resolved topic names):
    /odom and /scan with ``~stale_timeout``, the ArUco id list with
    ``~markers_stale_timeout`` (and ``~markers_stale_wall`` of wall time: no lockstep
    holds the simulator for the detector), all lost after ``~max_stale_time``."""
    return InputWatch(cfg['stale_timeout'], (odom, scan, markers),
                      report_period=cfg['warn_period'], give_up=cfg['max_stale_time'],
                      limits={markers: cfg['markers_stale_timeout']},
                      wall_limits={markers: cfg['markers_stale_wall']},
                      wall_clock=wall_clock)


def _yaw(q):
    """Yaw of a geometry_msgs/Quaternion (geometry.quaternion_yaw of its fields)."""
    return quaternion_yaw((q.x, q.y, q.z, q.w))


def _color(r, g, b, a=1.0):
    return ColorRGBA(r, g, b, a)


_WHEEL = "wheel speed command [rad/s], every controller cycle (0 while the stale-input stop holds)"
_TF = "the laser's pose (once) and map -> odom with each /map (read raw)"
INTERFACE = Interface('mobile_navigation_node', [
    subscribes('odom', 'nav_msgs/Odometry', "the only localisation (read from the bytes; "
               "asked at `odom_rate`, 0: every message)"),
    subscribes('scan', 'sensor_msgs/LaserScan', "the APF's obstacles (read from the bytes)"),
    subscribes(MARKERS_TOPIC, 'std_msgs/UInt32MultiArray', "every id listed counts; watched "
               "for staleness like /odom and /scan"),
    subscribes('map', 'nav_msgs/OccupancyGrid', "the grid of the global fallback (issue 14)",
               when='`global_fallback`'),
    subscribes('/tf', 'tf2_msgs/TFMessage', _TF + "; asks for {tf_rate}"),
    subscribes('/tf_static', 'tf2_msgs/TFMessage', _TF),
    publishes('left_wheel_velocity_controller/command', 'std_msgs/Float64', "the left " + _WHEEL,
              rate='{controller_rate}'),
    publishes('right_wheel_velocity_controller/command', 'std_msgs/Float64',
              "the right " + _WHEEL, rate='{controller_rate}'),
    publishes('mission/status', 'std_msgs/String', "latched, \"<state> room=<room>: "
              "<detail>\" (states: navigation/mission.py's STATES), e.g. `explore room=room2: "
              "exploring room2: turning 360 deg (step 1)`, `stopped room=room1: no /scan "
              "for 0.3 s ...`; for people, never parsed", rate='on change'),
    publishes('mission/result', 'std_msgs/String', "latched, the result record as JSON "
              "(schema: navigation/result.py; the supervisor reads the outcome here)",
              rate='once, at the end'),
    publishes('navigation/setpoint', 'nav_msgs/Odometry', "pose = position setpoint, twist = "
              "velocity setpoint (the simulator's lockstep waits on it)",
              rate='{controller_rate}'),
    publishes('navigation/tracking_error', 'std_msgs/Float64', "[m] the norm of report eq. "
              "46 on point B", rate='{controller_rate}'),
    publishes('navigation/scan_to_command_latency', 'std_msgs/Float64', "[s simulated] from "
              "a scan's stamp to the wheel command computed from it (none while stopped)",
              rate='{controller_rate}'),
    publishes('navigation/apf_force', 'geometry_msgs/Vector3Stamped', "the total APF force "
              "f_t [m/s^2] of each planner step, stamped with its time",
              rate='{planner_rate}'),
    publishes('navigation/markers', 'visualization_msgs/MarkerArray', "latched: goals (red "
              "spheres, labelled), the current goal (orange), the APF force (blue arrow), "
              "local minima (purple), the global path (green)", rate='{viz_rate}'),
    publishes('navigation/odom_path', 'nav_msgs/Path', "latched, the odometry's path",
              rate='every {path_every:v}th markers update'),
])


@SCHEMA.document
class NavigationNode(object):
    """The mission node; ``cfg`` is :func:`read_params`'s."""

    def __init__(self, cfg, target_id):
        self.cfg = cfg
        self.target_id = target_id
        m = dict(cfg['mission'])
        self.mission = Mission(MissionConfig(target_id=target_id, **m),
                               ApfPlanner(ApfGains(**cfg['gains'])),
                               rng=np.random.default_rng(cfg['seed']),
                               global_planner=GlobalPlanner(PlannerConfig(
                                   **cfg['global_planner'])) if m['global_fallback'] else None)
        self.controller = IoLinController(**cfg['controller'])
        self.stale = cfg['stale_timeout']
        self.warn_period = cfg['warn_period']

        self._lock = threading.Lock()
        self._arrived = threading.Condition(self._lock)   # notified on /odom and /scan
        self._odom = None             # (t_receipt, x, y, yaw, vx_world, vy_world)
        self._scan_msg = None         # (t_receipt, rawmsg.LaserScanFields, pose at receipt,
                                      #  header stamp [s])
        self._scan = None             # Scan built by the planner thread
        self._scan_stamp = None
        self._ids = set()             # marker ids (confirmed) since the planner's last cycle
        self._confirm = IdConfirmation(cfg['marker_confirm_frames'],
                                       cfg['marker_confirm_window'])
        self._cmd = None              # (latest mission Command, header stamp of its scan)
        self._odom_name = rospy.resolve_name('odom')
        self._scan_name = rospy.resolve_name('scan')
        self._markers_name = rospy.resolve_name(MARKERS_TOPIC)
        self.watch = input_watch(cfg, self._odom_name, self._scan_name, self._markers_name)
        self.catchup = CatchUp(self.watch, (self._odom_name, self._scan_name),
                               {self._odom_name: cfg['odom_wait_age'],
                                self._scan_name: cfg['scan_wait_age']},
                               cfg['input_wait_wall'])
        self.refusals = inputcheck.Refusals()   # refused input messages, per topic
        self._status_lock = threading.Lock()
        self._finished = threading.Event()
        self._exit_reason = None      # a UserError of a thread, raised again by run()
        self._failure = None          # (t, reason) of the first thread that failed
        self._laser_pose = None
        self._path = Path()
        self._path.header.frame_id = cfg['odom_frame']
        self._path_last = None
        self._viz_count = 0
        self._wall_start = None

        # tf (the laser's pose once, map -> odom with each /map) from /tf and /tf_static
        # read raw (apf_explorer.tfcache), not tf2_ros's listener deserialising all of /tf
        self._tf = TfCache(cache_time=10.0)
        request_rates({t: r for t, r in (('/tf', cfg['tf_rate']), (rospy.resolve_name('odom'),
                                                                    cfg['odom_rate'])) if r > 0})
        self._tf_listener = RawTfListener(self._tf, 'navigation', warn_period=self.warn_period)
        # The 100 Hz topics are sent from the threads that make them (queue_size None):
        # rospy's queued publisher hands every message to a thread per subscriber, a
        # thread switch that costs more CPU than the send (simrate.synchronous_publisher).
        self.p_left = synchronous_publisher('left_wheel_velocity_controller/command', Float64)
        self.p_right = synchronous_publisher('right_wheel_velocity_controller/command', Float64)
        self.p_status = rospy.Publisher('mission/status', String, queue_size=10, latch=True)
        self.p_result = rospy.Publisher('mission/result', String, queue_size=1, latch=True)
        self.p_setpoint = synchronous_publisher('navigation/setpoint', Odometry)
        self.p_error = synchronous_publisher('navigation/tracking_error', Float64)
        self.p_latency = synchronous_publisher('navigation/scan_to_command_latency', Float64)
        self.p_force = synchronous_publisher('navigation/apf_force', Vector3Stamped)
        self.p_markers = rospy.Publisher('navigation/markers', MarkerArray, queue_size=2,
                                         latch=True)
        self._goal_markers = []      # sent with every visualisation array (_publish_goals)
        self.p_path = rospy.Publisher('navigation/odom_path', Path, queue_size=1, latch=True)
        # /odom (200 Hz) raw: the pose and twist are read from the bytes (apf_explorer.rawmsg)
        rospy.Subscriber('odom', rospy.AnyMsg, self._on_odom, queue_size=20, tcp_nodelay=True)
        rospy.Subscriber('scan', rospy.AnyMsg, self._on_scan, queue_size=2, tcp_nodelay=True)
        rospy.Subscriber(MARKERS_TOPIC, UInt32MultiArray, self._on_markers, queue_size=20)
        if m['global_fallback']:      # issue 14: the grid for the global fallback
            rospy.Subscriber('map', numpy_msg(OccupancyGrid), self._on_map, queue_size=1)
        self._status_text = None
        self._publish_status()
        rospy.loginfo("navigation: target id %d, profile %s, rooms %s", target_id,
                      cfg['profile'], ", ".join(r.name for r in self.mission.cfg.rooms))
        rospy.loginfo("navigation: controller's %s", cfg['wheel_geometry_origin'])

    # -- callbacks ---------------------------------------------------------------------
    def _on_odom(self, raw):
        try:
            msg = rawmsg.read_odometry(raw._buff)
        except rawmsg.RawMessageError as err:
            self._refuse(self._odom_name, "malformed: %s" % err)
            return
        (px, py, pz), q = msg.position, msg.orientation
        lin = msg.linear
        problem = inputcheck.pose_problem(msg.position, q, lin, self.cfg['max_abs_position'],
                                          self.cfg['max_input_speed'])
        if problem is not None:
            self._refuse(self._odom_name, problem)
            return
        yaw = quaternion_yaw(q)
        c, s = math.cos(yaw), math.sin(yaw)
        vx, vy = c * lin[0] - s * lin[1], s * lin[0] + c * lin[1]   # child -> odom frame
        now = rospy.get_time()
        with self._lock:
            self._odom = (now, px, py, yaw, vx, vy)
            self.watch.seen(self._odom_name, now, msg.stamp)
            self.catchup.seen(self._odom_name)
            self._arrived.notify_all()
        last = self._path_last
        if last is None or math.hypot(px - last[0], py - last[1]) >= self.cfg['path_spacing']:
            self._path_last = (px, py)
            ps = PoseStamped()
            ps.header.frame_id = self.cfg['odom_frame']
            ps.header.stamp = rospy.Time.from_sec(msg.stamp)
            pos, ori = ps.pose.position, ps.pose.orientation
            pos.x, pos.y, pos.z = px, py, pz
            ori.x, ori.y, ori.z, ori.w = q
            with self._lock:
                self._path.poses.append(ps)

    def _refuse(self, name, problem):
        """A message of input ``name`` refused: counted, a warning once per warn_period;
        the watch does not see it (missing data)."""
        with self._lock:
            line = self.refusals.refuse(name, problem)
        rospy.logwarn_throttle(self.warn_period, "navigation: " + line)

    def _on_scan(self, raw):
        # read from the bytes (apf_explorer.rawmsg): the ranges as one numpy view, the
        # same float32 values genpy's tuple would hold, at a tenth of its cost
        try:
            msg = rawmsg.read_scan(raw._buff)
        except rawmsg.RawMessageError as err:
            self._refuse(self._scan_name, "malformed: %s" % err)
            return
        problem = inputcheck.scan_problem(msg.ranges, msg.angle_min, msg.angle_increment,
                                          msg.range_min, msg.range_max,
                                          self.cfg['min_valid_fraction'])
        if problem is not None:
            self._refuse(self._scan_name, problem)
            return
        now = rospy.get_time()
        stamp = float(msg.stamp_secs) + float(msg.stamp_nsecs) / 1e9   # as Time.to_sec
        with self._lock:
            odom = self._odom
            self._scan_msg = (now, msg, None if odom is None else odom[1:4], stamp)
            self.watch.seen(self._scan_name, now, stamp)
            self.catchup.seen(self._scan_name)
            self._arrived.notify_all()

    def _on_map(self, msg):
        """The latest /map to the mission, placed in the odometry frame with tf (the
        cells stay the message's own numpy array: numpy_msg deserialises with frombuffer)."""
        try:
            (tx, ty, _), rotation = self._tf.lookup(self.cfg['odom_frame'].lstrip('/'),
                                                    msg.header.frame_id.lstrip('/'))
        except TfLookupError as err:
            rospy.logwarn_throttle(self.warn_period, "navigation: /map not used: no tf %s <- "
                                   "%s: %s" % (self.cfg['odom_frame'], msg.header.frame_id, err))
            return
        o = msg.info.origin
        yaw_t, yaw_o = quaternion_yaw(rotation), _yaw(o.orientation)
        c, s = math.cos(yaw_t), math.sin(yaw_t)
        origin = (tx + c * o.position.x - s * o.position.y,
                  ty + s * o.position.x + c * o.position.y, yaw_t + yaw_o)
        try:
            grid = GridMap.from_flat(msg.data, msg.info.width, msg.info.height,
                                     msg.info.resolution, origin, msg.header.stamp.to_sec())
        except ValueError as err:
            rospy.logwarn_throttle(self.warn_period, "navigation: /map not used: %s" % err)
            return
        self.mission.set_map(grid)

    def _on_markers(self, msg):
        problem = inputcheck.ids_problem(msg.data, ARUCO_ORIGINAL_MAX_ID)
        if problem is not None:
            self._refuse(self._markers_name, problem)
            return
        now = rospy.get_time()
        with self._lock:
            confirmed = self._confirm.update(msg.data)
            self._ids.update(confirmed)
            self.watch.seen(self._markers_name, now)
        if len(confirmed) < len(set(msg.data)):
            rospy.loginfo_throttle(self.warn_period, "navigation: ids %s read, not (yet) in "
                                   "%d of the last %d frames: not acted on" % (
                                       sorted(set(msg.data) - set(confirmed)),
                                       self._confirm.needed, self._confirm.window))

    # -- helpers ------------------------------------------------------------------------
    def _publish_status(self):
        """The mission's status line, or the stale-input stop's while it holds the wheels
        (both threads call this). The line is built under the status lock, so that a
        thread holding an older view cannot publish it after a newer one."""
        with self._status_lock:
            with self._lock:
                stopped = self.watch.status_detail()
            text = self.mission.status
            if stopped is not None:
                text = "stopped room=%s: %s" % (self.mission.room or '-', stopped)
            if text != self._status_text:
                self._status_text = text
                self.p_status.publish(String(text))
                rospy.loginfo("navigation: %s", text)

    def _wheels(self, left, right):
        self.p_left.publish(Float64(left))
        self.p_right.publish(Float64(right))

    def _lookup_laser(self, frame):
        try:
            (x, y, _), q = self._tf.wait_lookup(
                self.cfg['base_frame'].lstrip('/'), frame.lstrip('/'), None,
                self.cfg['tf_timeout'], clock=rospy.get_time, is_shutdown=rospy.is_shutdown)
        except TfLookupError as err:
            raise UserError("no tf from %s to the scan's frame %s within %.0f s: %s"
                            % (self.cfg['base_frame'], frame, self.cfg['tf_timeout'], err))
        return (x, y, quaternion_yaw(q))

    def _inputs(self, now):
        """(fresh, lost): whether every input is fresh, and the reason to end the mission
        when one has been missing longer than ~max_stale_time (else None)."""
        with self._lock:
            fresh = self.watch.stale(now) is None
            return fresh, (None if fresh else self.watch.lost(now))

    def _guarded(self, name, loop):
        """Run a thread's loop; an exception stops the wheels and ends the mission:
        ``aborted`` with the error as the reason, one line on the screen (a UserError is
        raised again by :meth:`run`: one line and exit status 2)."""
        try:
            loop()
        except Exception as err:      # noqa: BLE001 - any error ends the mission
            try:
                self._wheels(0.0, 0.0)
            except Exception:         # noqa: BLE001 - shutting down: run() tries again
                pass
            try:
                now = rospy.get_time()
            except Exception:         # noqa: BLE001
                now = None
            reason = "%s error: %s" % (name, err if isinstance(err, UserError)
                                       else "%s: %s" % (type(err).__name__, err))
            with self._lock:
                first = self._failure is None
                if first:
                    self._failure = (now, reason)
                    if isinstance(err, UserError):
                        self._exit_reason = err
            if first and not isinstance(err, UserError):
                rospy.logerr("navigation: %s; mission aborted, wheels stopped", reason)
                if logging.getLogger().handlers:   # else Python's last resort: stderr
                    _file_log.error("navigation: %s thread", name, exc_info=True)
            self._finished.set()

    # -- planner thread ---------------------------------------------------------------
    def _wait_inputs(self, need_scan):
        while not rospy.is_shutdown() and not self._finished.is_set():
            with self._lock:
                ok = self._odom is not None and (not need_scan or self._scan_msg is not None)
            if ok:
                return True
            time.sleep(0.01)
        return False

    def planner_loop(self):
        try:
            self._guarded('planner', self._planner_loop)
        finally:
            self._finished.set()      # the planner ends when the mission does

    def _planner_loop(self):
        if not self._wait_inputs(need_scan=True):
            return
        with self._lock:
            frame = self._scan_msg[1].frame_id
        self._laser_pose = self._lookup_laser(frame)
        rospy.loginfo("navigation: lidar %s at (%.3f, %.3f, %.3f) in %s", frame,
                      self._laser_pose[0], self._laser_pose[1], self._laser_pose[2],
                      self.cfg['base_frame'])
        rate = SimRate(self.cfg['planner_rate'])
        nominal = 1.0 / self.cfg['planner_rate']
        last_t = None
        next_viz = 0.0
        viz_period = 1.0 / self.cfg['viz_rate']
        force_msg = Vector3Stamped()          # the planner's own output, every step
        force_msg.header.frame_id = self.cfg['odom_frame']
        self._publish_goals()
        self._wall_start = time.monotonic()
        while not rospy.is_shutdown() and not self._finished.is_set():
            now = rate.tick        # the cycle's own tick (SimRate.tick), not the clock's
            if last_t is not None and now < last_t:
                # ended at the old time line's last instant (sim_time_s stays >= 0)
                self.mission.abort(last_t, "simulated time moved backwards (%.3f -> %.3f s)"
                                   % (last_t, now))
                break
            fresh, lost = self._inputs(now)
            if lost is not None:
                # the stop holds the wheels at zero already; the mission ends here
                self.mission.abort(now, lost)
                break
            if fresh:
                dt = nominal if last_t is None else min(max(now - last_t, 0.0),
                                                        self.cfg['max_dt_factor'] * nominal)
                obs, scan_stamp = self._observation(now, dt)
                cmd = self.mission.step(obs)
                with self._lock:
                    self._cmd = (cmd, scan_stamp)
                force_msg.header.stamp = rospy.Time.from_sec(now)
                force_msg.vector.x, force_msg.vector.y = cmd.force
                self.p_force.publish(force_msg)
                self._publish_status()
                if now >= next_viz:
                    next_viz = now + viz_period
                    self._publish_viz(obs, cmd)
            last_t = now
            if self.mission.done:
                break
            try:
                rate.sleep()
            except rospy.ROSTimeMovedBackwardsException:
                self.mission.abort(last_t, "simulated time moved backwards (%.3f -> %.3f s)"
                                   % (last_t, rospy.get_time()))
                break
            except rospy.ROSInterruptException:
                break
        self._publish_status()

    def _observation(self, now, dt):
        with self._lock:
            t, x, y, yaw, vx, vy = self._odom
            scan_msg = self._scan_msg
            ids = tuple(sorted(self._ids))
            self._ids.clear()
        stamp, msg, pose, header_stamp = scan_msg
        if stamp != self._scan_stamp:
            self._scan_stamp = stamp
            self._scan = Scan(msg.ranges, msg.angle_min, msg.angle_increment,
                              pose if pose is not None else (x, y, yaw), self._laser_pose,
                              msg.range_min, msg.range_max, stamp=stamp)
        return (Observation(now, (x, y, yaw), (vx, vy), self._scan, ids, dt), header_stamp)

    # -- controller thread ------------------------------------------------------------
    def controller_loop(self):
        self._guarded('controller', self._controller_loop)

    def _controller_loop(self):
        if not self._wait_inputs(need_scan=False):
            return
        rate = SimRate(self.cfg['controller_rate'])
        nominal = 1.0 / self.cfg['controller_rate']
        sp_msg = Odometry()
        sp_msg.header.frame_id = self.cfg['odom_frame']
        sp_msg.child_frame_id = self.cfg['odom_frame']
        sp_msg.pose.pose.orientation.w = 1.0
        last_t = None
        while not rospy.is_shutdown() and not self._finished.is_set():
            with self._lock:    # inputs still on their way: before this cycle's setpoint
                gave_up = self.catchup.gave_up
                self.catchup.wait(self._arrived, rospy.get_time, rospy.is_shutdown)
                gave_up = self.catchup.gave_up > gave_up
            if gave_up:
                rospy.logwarn("navigation: %s not received within %.1f s of wall time at "
                              "%.3f s simulated: going on without waiting for it"
                              % (" and ".join(self.catchup.last_given_up),
                                 self.catchup.wall_limit, rospy.get_time()))
            now = rate.tick        # the cycle's own tick: one setpoint stamp a tick
            dt = nominal if last_t is None else min(max(now - last_t, 0.0), 5.0 * nominal)
            last_t = now
            with self._lock:
                command = self._cmd
                odom = self._odom
                out = control_cycle(now, dt, self.watch, self.controller, command, odom[1:4])
                stale = self.watch.stale_input
            self._wheels(out.w_left, out.w_right)
            if out.latency is not None:   # to the command as sent, on the clock
                self.p_latency.publish(Float64(out.latency + rospy.get_time() - now))
            if out.event == 'stop':
                rospy.logwarn("navigation: no fresh %s for %.1f s (simulated): wheels stopped"
                              % (stale, self.stale))
            elif out.event == 'resume':
                rospy.loginfo("navigation: inputs fresh again: resuming")
            elif self.watch.active:
                rospy.logwarn_throttle(self.warn_period, "navigation: still no fresh %s: "
                                       "wheels stopped" % stale)
            if out.event is not None or self.watch.active:
                self._publish_status()
            # every cycle, also when stopped: the simulator's lockstep may wait on it
            sp_msg.header.stamp = rospy.Time.from_sec(now)
            sp_msg.pose.pose.position.x, sp_msg.pose.pose.position.y = out.sp_q
            sp_msg.twist.twist.linear.x, sp_msg.twist.twist.linear.y = out.sp_v
            self.p_setpoint.publish(sp_msg)
            self.p_error.publish(Float64(out.tracking_error))
            try:
                rate.sleep()
            except (rospy.ROSTimeMovedBackwardsException, rospy.ROSInterruptException):
                break
        self._wheels(0.0, 0.0)

    # -- visualisation ------------------------------------------------------------------
    def _marker(self, ns, mid, kind, x, y, z, scale, color, text=None):
        m = Marker()
        m.header.frame_id = self.cfg['odom_frame']
        m.header.stamp = rospy.Time(0)
        m.ns, m.id, m.type, m.action = ns, mid, kind, Marker.ADD
        m.pose.position = Point(x, y, z)
        m.pose.orientation.w = 1.0
        m.scale.x, m.scale.y, m.scale.z = scale
        m.color = color
        if text is not None:
            m.text = text
        return m

    def _publish_goals(self):
        out = MarkerArray()
        mc = self.mission.cfg
        goals = [(r.name, r.goal) for r in mc.rooms] + [('base', mc.base)]
        for i, (name, (gx, gy)) in enumerate(goals):
            out.markers.append(self._marker('goals', i, Marker.SPHERE, gx, gy, 0.1,
                                            (0.3, 0.3, 0.3), _color(0.9, 0.1, 0.1, 0.8)))
            out.markers.append(self._marker('goal_labels', i, Marker.TEXT_VIEW_FACING,
                                            gx, gy + 0.45, 0.5, (0.45, 0.45, 0.45),
                                            _color(1.0, 1.0, 1.0), name))  # above the dot
        # also sent again with every visualisation array: the topic is latched, and a
        # subscriber that connects later (rviz opened mid-mission, a test's log on a
        # loaded machine) would otherwise only ever get the latest, goal-less array
        self._goal_markers = list(out.markers)
        self.p_markers.publish(out)

    def _publish_viz(self, obs, cmd):
        out = MarkerArray()
        out.markers.extend(self._goal_markers)
        x, y, _ = obs.pose
        arrow = self._marker('apf_force', 0, Marker.ARROW, 0.0, 0.0, 0.0, (0.04, 0.08, 0.1),
                             _color(0.1, 0.4, 1.0))
        fx, fy = cmd.force
        k = self.cfg['force_arrow_scale']
        arrow.points = [Point(x, y, 0.3), Point(x + k * fx, y + k * fy, 0.3)]
        out.markers.append(arrow)
        if cmd.goal is not None:
            out.markers.append(self._marker('current_goal', 0, Marker.CYLINDER, cmd.goal[0],
                                            cmd.goal[1], 0.02, (0.25, 0.25, 0.04),
                                            _color(1.0, 0.6, 0.0, 0.8)))
        for i, ev in enumerate(self.mission.minima):
            out.markers.append(self._marker('local_minima', i, Marker.SPHERE, ev.position[0],
                                            ev.position[1], 0.15, (0.25, 0.25, 0.25),
                                            _color(0.8, 0.0, 0.8, 0.8)))
        self._detour_markers(out)
        self.p_markers.publish(out)
        self._viz_count += 1
        if self._viz_count % self.cfg['path_every'] == 0:
            with self._lock:
                self._path.header.stamp = rospy.Time.from_sec(obs.t)
                self.p_path.publish(self._path)

    def _detour_markers(self, out):
        """Issue 14: the global path being followed and its waypoint (deleted when none)."""
        detour = self.mission.detour
        path = self._marker('global_path', 0, Marker.LINE_STRIP, 0.0, 0.0, 0.0,
                            (0.05, 0.0, 0.0), _color(0.0, 0.8, 0.2, 0.9))
        wp = self._marker('path_waypoint', 0, Marker.SPHERE, 0.0, 0.0, 0.2, (0.2, 0.2, 0.2),
                          _color(0.0, 0.8, 0.2, 0.9))
        if detour is None:
            path.action = wp.action = Marker.DELETE
        else:
            pts = detour.points[detour.index::4]
            path.points = [Point(float(px), float(py), 0.05) for px, py in pts]
            if len(path.points) < 2:
                path.points.append(Point(float(detour.points[-1][0]),
                                         float(detour.points[-1][1]), 0.05))
            wp.pose.position = Point(float(detour.target[0]), float(detour.target[1]), 0.2)
        out.markers += [path, wp]

    # -- run ------------------------------------------------------------------------------
    def run(self):
        """Run the mission; returns the exit status (0 found / not_found, 1 aborted)."""
        threads = [threading.Thread(target=self.planner_loop, name='planner', daemon=True),
                   threading.Thread(target=self.controller_loop, name='controller',
                                    daemon=True)]
        for th in threads:
            th.start()
        while not self._finished.is_set() and not rospy.is_shutdown():
            self._finished.wait(0.1)
        self._finished.set()
        for th in threads:
            th.join(2.0)
        with self._lock:
            failure = self._failure
        if failure is not None:       # the mission ends with the thread's error
            t = failure[0] if failure[0] is not None else rospy.get_time()
            self.mission.abort(t, failure[1])
        if not self.mission.done:
            self.mission.abort(rospy.get_time(), "node shut down before the mission ended")
        for _ in range(3):
            self._wheels(0.0, 0.0)
            time.sleep(0.05)
        self._publish_status()
        wall = None if self._wall_start is None else time.monotonic() - self._wall_start
        result = self.mission.result(wall)
        with self._lock:
            result['refused_inputs'] = dict(self.refusals.counts)
            result['unconfirmed_ids'] = {str(k): v for k, v in
                                         sorted(self._confirm.unconfirmed().items())}
            result['input_stops'] = self.watch.stops
            result['input_waits'] = {'cycles': self.catchup.waits,
                                     'wall_s': round(self.catchup.waited, 3),
                                     'gave_up': self.catchup.gave_up,
                                     'given_up': dict(self.catchup.given_up)}
        rospy.loginfo("navigation: %s", json.dumps(
            {k: v for k, v in result.items() if k != 'minima'}))
        self.p_result.publish(String(mission_result.dumps(result)))
        if self.cfg['result_file']:
            write_json(self.cfg['result_file'], result)
        time.sleep(0.3)                # let the last zero wheel commands and status go out
        if isinstance(self._exit_reason, Exception):
            raise self._exit_reason
        return 0 if result['outcome'] in ('found', 'not_found') else 1


def _world_loads(path):
    """Whether the world file ``path`` reads (the simulator's own check)."""
    from apf_explorer.worlds.sdf_reader import load_world
    try:
        load_world(path)
    except Exception:   # noqa: BLE001 - any reason: the simulator names it
        return False
    return True


def _main():
    from apf_explorer import receiver, rosguard
    rosguard.install()      # before init_node: see apf_explorer.rosguard
    receiver.receive_in_one_thread()   # every subscription read by one thread
    rospy.init_node('mobile_navigation_node')
    try:
        cfg = read_params(rospy.get_param)
    except MissionError:
        # A world that is itself missing or malformed has no mission file either: the
        # simulator names the world's problem and ends the launch; this node's line
        # ("no mission file") would only race it. Say it only if the world reads, or
        # if nothing ends the launch (this node alone) within WORLD_ERROR_GRACE.
        if not _world_loads(rospy.get_param('~world', '')):
            deadline = time.monotonic() + WORLD_ERROR_GRACE
            while not rospy.is_shutdown() and time.monotonic() < deadline:
                time.sleep(0.1)
            if rospy.is_shutdown():
                return 1
        raise
    target = resolve_marker_id(rospy.get_param)
    node = NavigationNode(cfg, target)
    status = node.run()
    rospy.signal_shutdown('mission over')
    return status


def main():
    """Entry point of nodes/navigation."""
    run_main(_main, PROG)
