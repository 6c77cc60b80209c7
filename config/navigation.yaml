# Parameters of the navigation node (apf_explorer.navigation.node, node name
# mobile_navigation_node), loaded into its private namespace by launch/navigation.launch.
# Technical report chapter 6. The top level is the tuned default profile; profile:=report
# (launch arg) overlays profiles/report below: the report's exact gains and manoeuvres.

# -- loops -----------------------------------------------------------------------------
planner_rate: 100.0      # [Hz] simulated time; the report's planner thread
controller_rate: 100.0   # [Hz] simulated time; the report's controller thread (Ts 10 ms)
max_dt_factor: 5.0       # [-] a late cycle integrates at most this many nominal periods
stale_timeout: 0.3       # [s] simulated; odometry or scan older than this stops the wheels
                         # (age from the older of receipt time and header stamp; an input
                         # never received counts from the start); /mission/status then says
                         # "stopped room=..: no /scan for 0.3 s ..." until fresh data returns
max_stale_time: 30.0     # [s] simulated; an input missing (or stale) this long is lost for
                         # good: the mission ends aborted, "no /odom for 30.0 s ...", the
                         # robot stopped (while the wheels are held the mission is not
                         # stepped, so its max_time would never come)
odom_wait_age: 0.001     # [s] simulated; before a cycle the controller waits (wall time,
                         # before the setpoint that lets the lockstepped simulator go on)
                         # for an /odom older than this whose messages are on their way:
                         # the lockstep's hold on the odometry (mission.launch's lockstep
                         # topics are the setpoint only). 1 ms: each cycle tracks with the
                         # /odom of its own time, on any machine (0.03 let it use one up to
                         # 30 ms old when the odometry lagged: mission 8 then read 582 a
                         # step earlier, 151.4 s instead of 164.4, odometry error 0.120 /
                         # 0.244 m against 0.051 / 0.143, one bench/mission each)
scan_wait_age: 0.1       # [s] simulated; ... and for a /scan older than this (a receiving
                         # thread behind the node's clock on a loaded machine)
input_wait_wall: 1.0     # [s wall] ... at most this long; an input given up on is not
                         # waited for until it returns (a dead one: its stop still comes
                         # stale_timeout of simulated time after its last message)
warn_period: 2.0         # [s] throttle period of repeated warnings (and of the stopped
                         # status line's age while the stop lasts)
markers_stale_timeout: 2.0  # [s] simulated; the ArUco id list (one per 10 Hz camera frame,
                         # empty when nothing is read) older than this stops the wheels as
                         # stale_timeout does for /odom and /scan, and past max_stale_time
                         # ends the mission aborted: a dead detector is never not_found
                         # (longer than stale_timeout: a frame's detection may lag)
markers_stale_wall: 2.0  # [s wall] ... and older than this in wall time too: without the
                         # frame lockstep (mission.launch lockstep_frame_topics:=[]) the
                         # simulator is not held for the detector, so at a real-time factor
                         # of 3 a detector 0.4 s behind is 1.2 s behind in simulated time; a
                         # dead one falls behind in both
marker_confirm_frames: 2 # [-] an ArUco id counts once listed in this many of the last
                         # marker_confirm_window frames (1: at its first read, the report's).
                         # A far marker seen near the image's edge (4.3 m, 28 deg off axis,
                         # 2 px per cell) was once decoded as a neighbouring id of the
                         # dictionary (582 as 577) in one frame, which ended room 1 unseen;
                         # a marker in view is listed frame after frame
marker_confirm_window: 5 # [-] ... camera frames (markers_list messages, one per frame)
# Input messages with non-finite or absurd values are refused as missing data, counted
# (refused_inputs in the result) and logged once per warn_period (apf_explorer.inputcheck):
max_abs_position: 1000.0 # [m] an /odom position farther than this from the origin is absurd
max_input_speed: 10.0    # [m/s] an /odom speed above this is absurd (the robot: ~1 m/s)
min_valid_fraction: 0.5  # [-] a scan with fewer non-NaN ranges than this is missing data
                         # (REP 117: NaN = no measurement; +-inf are measurements, so an
                         # all-inf scan of open space is a valid one)
odom_frame: odom         # frame of /odom's pose, of the goals and of the published setpoints
base_frame: robot_footprint  # robot frame; the lidar's pose in it comes from tf
tf_timeout: 10.0         # [s] to find the lidar's pose in tf at start
odom_rate: 0.0           # [Hz sim] /odom as this node asks the odometry for it
                         # (apf_explorer.simrate.request_rates); 0 = every 200 Hz message.
                         # 100 (the loops' rate) costs less, but the controller then tracks
                         # with up to 10 ms older poses (one pair of runs of mission 8: it
                         # read 582 one exploration step earlier, ended in 151.8 s instead
                         # of 164.7 s and skidded more: odometry error 0.093 against 0.063)
tf_rate: 5.0             # [Hz sim] /tf from the odometry (only map -> odom is read here, with
                         # each /map; robot_state_publisher's wheels come whole; 0 = all)
seed: 0                  # random escapes (numpy generator seed)
result_file: ""          # JSON result written at the end; "" = none (launch arg)

# -- goals: the only map knowledge (original-world.md) ----------------------------------
# The rooms and the base come from the world's own mission file, NAME.mission.yaml beside
# the NAME.world of ~world (apf_explorer.worlds.mission; worlds/rooms.mission.yaml has the
# original three). Set here (or with config:=) they replace the world's, whole:
# rooms: - {name, goal: arrival point [m] in the odom frame (= world at start), direction:
# the way the room extends from it (the report's "y decreased by 1"), max_steps:
# exploration steps at most (the lidar usually ends the room first, see far_side_distance)}
rooms: []                # empty: the world's rooms; else {name, goal: [x, y], direction,
                         # max_steps} each, replacing them
base: []                 # [m] start and end of the mission; [] = the world's base

# -- APF planner (eqs. 17-35) -------------------------------------------------------------
k_a: 1.7                 # attractive gain (report 1.6); cruise speed ~ k_a / k_d = 0.85 m/s
k_r: 0.08                # repulsive gain (report 0.08)
k_d: 2.0                 # [1/s] damping k, eq. 34 (report 2.5)
eta_0: 2.0               # [m] range of influence of the fake obstacles (report 2)
gamma: 2.0               # repulsive exponent, eq. 25 (report 2)
sector_deg: 180.0        # [deg] lidar sector ahead that repels (report 90; the whole scan
                         # keeps door corners beside the robot repelling: leaving room 3,
                         # 0.69 m clearance instead of 0.10 m in the kinematic model)
switch_radius: 1.0       # [m] conic -> paraboloid switch, eq. 21
max_setpoint_speed: 1.0  # [m/s] clamp of the velocity setpoint (anti wind-up); 0 = none
lm_force: 0.05           # eq. 35: |f_t| below this ...
lm_potential: 0.5        # eq. 35: ... while U_t is above this
lm_grace: 1.0            # [s] "not at the start": eq. 35 is ignored this long after a reset
lm_persist: 0.2          # [s] eq. 35 must hold this long (0 = one cycle, as the report)

# -- I/O-linearization controller (eqs. 36-45) -------------------------------------------
b: 0.1                   # [m] point B ahead of the wheel axle (report 0.1)
k1: 0.1                  # [1/s] position gain on y1 (report 0.1)
k2: 0.1                  # [1/s] position gain on y2 (report 0.1)
wheel_radius: 0.0        # [m] radius of both driven wheels; 0 = robot_description's, a value
                         # overrides it (a calibration)
wheel_separation: 0.0    # [m] wheelbase, the distance between the wheels' contact lines; 0 =
                         # robot_description's, a value overrides it (a calibration)
max_wheel_speed: 9.0     # [rad/s] both wheels scaled down together beyond it; 0 = none
max_wheel_accel: 30.0    # [rad/s^2] rate limiter (the report's future-work filter); 0 = off
# Worst case (id 8) in the simulator run in lockstep with these cores, without ROS: with
# both limits 184 s, path 88 m, largest odometry error 0.07 m; without the rate limiter
# 200 s, 94 m, 0.20 m (the turns overshoot); without either 179 s, 87 m, 0.58 m (the
# wheels spin up to 20 rad/s in sharp turns). A slower limiter (12 rad/s^2) lags the
# heading loop of b = 0.1 so much that the robot circles: keep it >= 30 with b = 0.1.

# -- exploration (6.1.5) ----------------------------------------------------------------
arrive_tolerance: 0.3    # [m] a goal is reached within this distance ...
arrive_speed: 0.15       # [m/s] ... at this speed or less
rotate_speed: 1.4        # [rad/s] w of the 360-degree turn, v = 0 (report 0.5)
rotate_angle_deg: 360.0  # [deg] one full turn, measured on the odometry yaw
explore_step: 1.5        # [m] each step moves the goal this far into the room (report 1)
min_step: 0.4            # [m] if less than this is left before the far side: explored
far_side_distance: 1.8   # [m] the robot stops this far from the room's far side (lidar)
far_side_width_deg: 10.0 # [deg] half width of the lidar look-up toward the far side
side_clearance: 1.6      # [m] > 0: zig-zag toward the side walls, stopping this far from
                         # them (lidar), so that side-wall markers come within reading
                         # range; 0 = the report's centre line (in a 4.8 m room its turns
                         # are 2.4 m from both side walls: read only if the camera reads
                         # beyond ~2.3 m; kinematic model at 2.2 m: 5 of 11 spots read
                         # in room 3, with the zig-zag 11 of 11)
max_lateral: 2.0         # [m] largest zig-zag offset from the arrival point's line
explore_leg_timeout: 40.0  # [s] an exploration step taking longer turns where it is

# -- leaving a room ------------------------------------------------------------------------
retrace: true            # go back out the way the robot came in (arrival point, then ...)
retrace_distance: 3.5    # [m] ... the odometry-path point this far before the arrival
pass_tolerance: 0.6      # [m] pass-through waypoints count as reached this close

# -- local minima (6.1.6) ---------------------------------------------------------------
escape_back: 1.0         # [m] the "[" / "]" manoeuvre: back (away from the goal) ...
escape_side: 3.0         # [m] ... sideways ...
escape_forward: 1.0      # [m] ... forward
escape_side_rule: open   # open (side the lidar sees freer) | report (negative y) | random
escape_speed: 0.3        # [m/s] setpoint speed of the manoeuvre's moves
escape_stop_range: 0.4   # [m] a move stops when a lidar range toward its direction is below
escape_stop_width_deg: 45.0  # [deg] half width of "toward its direction"
move_tolerance: 0.15     # [m] a move is complete this close to its end point
move_timeout: 6.0        # [s] beyond its nominal duration a move ends anyway
same_radius: 1.0         # [m] a minimum this close to an earlier one (same goal) repeats it
random_min: 1.0          # [m] random move length on the first repeat: uniform in
random_max: 2.5          # [m]   [random_min, random_max] times the repeat count ...
random_cap: 6.0          # [m]   ... at most this
stall_time: 12.0         # [s] no progress toward the goal for this long = trapped; 0 = off
stall_progress: 0.3      # [m] the progress that counts
max_time: 900.0          # [s] simulated; the mission aborts beyond it

# -- global fallback on the map (issue 14; apf_explorer.navigation.global_planner) --------
# On a local minimum: A* to the goal on the latest /map, its points fed to the APF as
# intermediate attractive goals; off in profile:=report (the report's escapes only).
global_fallback: true    # false = the report's escapes only
oscillation_window: 6.0  # [s] simulated: moved less than oscillation_distance over this
oscillation_distance: 0.3  # [m]   window (goal farther than switch_radius) = a minimum; 0 = off
lookahead: 1.0           # [m] of path ahead of the robot's nearest path point: the APF's goal
release_distance: 1.0    # [m] the plain APF again once this far from the minimum (and this
                         #     far along the path) with a straight line to the goal free
path_deviation: 1.0      # [m] the robot this far from the path: replan
max_replans: 3           # detours on one leg that did not get past, before the escapes
detour_eta_0: 0.8        # [m] range of influence of the fake obstacles while a path is
                         #     followed (the path keeps off the walls; with eta_0 = 2 m the
                         #     summed repulsion of a 1 m gap's sides outweighs k_a and the
                         #     robot stops in front of it); 0 = eta_0
detour_speed: 0.5        # [m/s] clamp of the velocity setpoint while a path is followed (the
                         #     APF's setpoint lags round the path's corners: slower, it cuts
                         #     them less); 0 = max_setpoint_speed
# The same minimum met twice (within same_radius of an earlier one of the leg): the path
# did not get the robot past it; the next detour trusts the path more and avoids the place.
repeat_eta_0: 0.5        # [m] range of influence while following the path from a minimum met
                         #     twice; <= robot_radius, the path's distance from obstacles, so
                         #     that the APF no longer holds the robot in front of a gap the
                         #     path leads through (trap_10, a 1.2 m gap beside room 2's door:
                         #     with 0.8 m it oscillated there, escape after escape); 0 = detour_eta_0
avoid_radius: 0.75       # [m] disc round a minimum met twice, costlier to plan through ...
avoid_cost: 10.0         # [-] ... by this much per metre, per repeat (soft: the path goes round
                         #     it where another way costs less, through it when it is the only
                         #     way); 0 = off
robot_radius: 0.50       # [m] cells nearer than this to an obstacle are not enterable: the
                         #     path uses gaps of 1.0 m and more, those the APF gets through
                         #     (the robot's half width is 0.225 m, its bounding circle 0.31 m;
                         #     at 0.30 paths led through the 0.9 m between cylinder 1 and
                         #     room 1's wall, where the APF stops)
inflation_margin: 0.30   # [m] beyond robot_radius, a band of cost rising toward obstacles
margin_cost: 8.0         # [-] extra cost per metre at the band's inner edge (0 at its outer)
unknown_cost: 1.0        # [-] extra cost per metre through unknown cells (allowed)
occupied_threshold: 50   # [0..100] a /map cell at or above this is an obstacle (the mapping
                         #     node publishes 100 occupied, 0 free, -1 unknown)
start_search_radius: 0.6 # [m] a start inside the lethal band plans from the nearest free cell
goal_search_radius: 1.0  # [m] a goal inside it is moved to the nearest free cell within this

# -- display -------------------------------------------------------------------------------
viz_rate: 5.0            # [Hz] simulated; /navigation/markers (force arrow, goal, minima)
force_arrow_scale: 0.5   # [m per m/s^2] length of the force arrow
path_spacing: 0.1        # [m] between the poses of /navigation/odom_path
path_every: 5            # /navigation/odom_path is published every path_every-th markers update

# -- profiles ------------------------------------------------------------------------------
profiles:
  report:                # the original's numbers (technical report 6.1.4, 6.1.5, 6.2.2, 6.1.6)
    k_a: 1.6
    k_r: 0.08
    k_d: 2.5
    sector_deg: 90.0
    max_setpoint_speed: 0.0
    b: 0.1
    k1: 0.1
    k2: 0.1
    max_wheel_accel: 0.0
    rotate_speed: 0.5
    explore_step: 1.0
    side_clearance: 0.0
    escape_side_rule: report
    global_fallback: false   # issue 14's fallback and its new minimum tests are not the report's
    marker_confirm_frames: 1 # every id at its first read, as the original
    oscillation_window: 0.0
    # kept from the default profile (no report counterpart; they only add safety):
    # max_wheel_speed (a motor limit; id 8 with it: 361 s, 0 contacts, odometry error
    # 0.08 m; without it 381 s, 0.43 m), retrace, stall_time, lm_grace, lm_persist,
    # the stale-input stop.
