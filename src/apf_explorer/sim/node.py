"""ROS node of the simulator: Gazebo's topics and services on top of sim.engine.Simulation.

Publishes (names relative, resolved in the root namespace by launch/sim.launch):
  clock (rosgraph_msgs/Clock) at ~clock_rate, and the same time on sim/coarse_clock at
  ~coarse_clock_rate for the nodes that need less (mission.launch remaps their /clock to
  it) and on sim/fine_clock at ~fine_clock_rate for the 200 Hz odometry; diff_wheels/vel (std_msgs/Float32MultiArray
  [left, right] rad/s); joint_states; scan (hokuyo frame); imu; camera/rgb/image_raw,
  camera/rgb/camera_info, camera/depth/image_raw (only while someone subscribes);
  ground_truth/odom (p3d-like; twist in the child frame as REP 105); sim/contacts
  (std_msgs/UInt32, running count); sim/real_time_factor (std_msgs/Float64, per simulated
  second); sim/world_markers (visualization_msgs/MarkerArray, latched).
Subscribes: left_wheel_velocity_controller/command, right_wheel_velocity_controller/command
  (std_msgs/Float64, rad/s; non-finite ones dropped; a wheel with no finite command for
  ~command_timeout seconds of simulated time is set to 0, as diff_drive_controller's
  cmd_vel_timeout: sim/command.py); cmd_vel (geometry_msgs/Twist: linear.x [m/s] and
  angular.z [rad/s] become both wheels' commands with the URDF's nominal wheel radius and
  separation, robot_description's read once at start-up (robotgeometry.robot_geometry;
  ~robot_xacro's when there is none), sim/cmd_vel.py; a Twist with a non-finite field is
  dropped; under the same timeout; the latest message of cmd_vel and the wheel topics is
  what a wheel gets).
Services: gazebo/reset_simulation (robot to the spawn pose, time back to 0),
  gazebo/reset_world (robot to the spawn pose, time goes on), gazebo/pause_physics,
  gazebo/unpause_physics (std_srvs/Empty); gazebo/set_model_state
  (apf_explorer/SetModelState, gazebo_msgs' fields: the robot put at a planar pose, at
  rest, time going on; what it refuses: sim/placement.py).
Fault injection (off unless apf_explorer.faults' fault_injector runs): subscribes
  faults/schedule (std_msgs/String, latched JSON) and applies its scan_loss, lidar_noise,
  imu_drift and wheel_slip windows in simulated time (sim/faults.py).

Parameters (private, values in config/sim.yaml and config/controllers.yaml): the list
in SimNode's docstring, generated from SCHEMA; each is checked at start and a bad one is
a one-line error.
"""
import math
import os
import struct
import threading
import time

from geometry_msgs.msg import Point, Twist
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
import rospy
from sensor_msgs.msg import CameraInfo, Image, Imu, JointState, LaserScan
from std_msgs.msg import ColorRGBA, Float32MultiArray, Float64, Header, String, UInt32
from std_srvs.srv import Empty, EmptyResponse
from visualization_msgs.msg import Marker, MarkerArray

from apf_explorer import params as P
from apf_explorer.errors import UserError, run_main
from apf_explorer.faults.schedule import Schedule, ScheduleError
from apf_explorer.interfaces import Interface, publishes, serves, subscribes
from apf_explorer.package import package_path
from apf_explorer.robotgeometry import robot_geometry, urdf_geometry
from apf_explorer.sim import faults as sim_faults
from apf_explorer.sim.cmd_vel import twist_problem
from apf_explorer.sim.command import CommandTimeout
from apf_explorer.paramschema import FrameId, Param, Schema
from apf_explorer.sim.config import ENGINE_PARAMS, sim_config
from apf_explorer.sim.lockstep import Lockstep, header_stamp
from apf_explorer.sim.placement import PlacementError, planar_pose
from apf_explorer.sim.sensors import quat_to_matrix
from apf_explorer.simrate import request_rates, set_sim_time, synchronous_publisher
from apf_explorer.viz.world_markers import marker_primitives
from apf_explorer.worlds.sdf_reader import load_world


# the clock topics, by the name of their rate parameter (without "_rate")
CLOCKS = {"clock": "clock", "coarse_clock": "sim/coarse_clock", "fine_clock": "sim/fine_clock"}


class Periodic:
    """Fires every ``period`` seconds of simulated time, phase-locked to t = 0."""

    def __init__(self, rate):
        self.period = 1.0 / rate
        self.next = 0.0

    def due(self, t):
        if t + 1e-9 < self.next:
            return False
        self.next += self.period
        if self.next <= t:          # fell behind (e.g. after a pause): skip, don't burst
            self.next = t + self.period
        return True

    def reset(self):
        self.next = 0.0


#: the publication rates [Hz sim]: parameter -> (default, what is published at it)
RATES = {
    'clock_rate': (100.0, "/clock publication: the rate of the loops that wake on it"),
    'coarse_clock_rate': (20.0, "sim/coarse_clock: the same time for the nodes that need "
                                "no more"),
    'fine_clock_rate': (200.0, "sim/fine_clock: the same for the 200 Hz odometry"),
    'encoder_rate': (200.0, "/diff_wheels/vel"),
    'joint_states_rate': (50.0, "/joint_states"),
    'ground_truth_rate': (100.0, "/ground_truth/odom"),
    'imu_rate': (150.0, "/imu"),
    'scan_rate': (40.0, "/scan"),
    'camera_rate': (10.0, "/camera/* (rendered only while someone subscribes)"),
    'contacts_rate': (10.0, "/sim/contacts"),
}
_CLOCK_RATES = ('clock_rate', 'coarse_clock_rate', 'fine_clock_rate')
#: the true geometry's parameters -> the xacro argument each sets (when > 0)
TRUE_GEOMETRY = {'true_wheel_separation': 'wheel_separation',
                 'true_left_wheel_radius': 'left_wheel_radius',
                 'true_right_wheel_radius': 'right_wheel_radius'}

SCHEMA = Schema('sim', ('config/sim.yaml', 'config/controllers.yaml'), [
    Param('world', '', str, '', "SDF .world file to load; \"\" = worlds/rooms.world "
          "(launch arg)", in_yaml=False),
    Param('robot_xacro', '', str, '', "robot description xacro; \"\" = "
          "urdf/robot.urdf.xacro"),
    Param('gui', False, bool, '', "PyBullet window (needs a display)"),
    Param('real_time_factor', 1.0, float, '', "pacing: 1 real time, 0 as fast as possible, "
          "2 twice as fast", minimum=0.0),
    Param('world_frame', 'map', FrameId, '', "frame of /sim/world_markers and ground "
          "truth"),
    Param('base_frame', 'robot_footprint', FrameId, '', "child frame of the ground truth"),
    Param('synchronous_publishing', True, bool, '', "send clock, sensors and ground truth "
          "from the simulator's loop (rospy queue_size None) instead of one hand-over "
          "thread per subscriber"),
    Param('command_timeout', 0.5, float, 's sim', "a wheel whose last finite command (its "
          "wheel topic or cmd_vel, whichever came last) is older than this is set to 0",
          minimum=0.0),
    Param('lockstep_topics', [], list, '', "hold simulated time while one of these topics' "
          "header stamps lags by more than the slack; empty: free running"),
    Param('lockstep_frame_topics', [], list, '', "lockstep topics published once per camera "
          "frame (a vision node's frame-processed stamp; not also in lockstep_topics): their "
          "slack is one camera period more, so time is held the slack past the frame the "
          "node is working on, and its one-frame queue drops none"),
    Param('lockstep_slack', 0.02, float, 's sim', "how far the simulator may run ahead of "
          "each topic", above=0),
    Param('lockstep_timeout', 2.0, float, 's wall', "a topic silent this long is ignored "
          "until it returns", above=0),
    Param('startup_timeout', 20.0, float, 's wall', "with lockstep topics, time starts "
          "once their publishers are connected to the simulator and every subscriber of "
          "its topics is connected, or after this long (0: at once)", minimum=0.0),
    Param('lockstep_rate', 100.0, float, 'Hz sim', "the rate asked of those topics' "
          "publishers", minimum=0.0),
] + [Param(name, default, float, 'Hz sim' if name in _CLOCK_RATES else 'Hz', doc, above=0)
     for name, (default, doc) in RATES.items()] + [
    Param('camera_process', False, bool, '', "true: render in a second process (the other "
          "core) while the simulation runs on; false: in the simulator's loop at the tick"),
    Param('camera_latency', 0.005, float, 's sim', "with camera_process: a frame is "
          "published exactly this long after its stamp", minimum=0.0),
    Param('true_wheel_separation', 0.0, float, 'm', "true wheelbase; 0 = nominal",
          minimum=0.0, maximum=1.0),
    Param('true_left_wheel_radius', 0.0, float, 'm', "true left wheel radius; 0 = nominal",
          minimum=0.0, maximum=1.0),
    Param('true_right_wheel_radius', 0.0, float, 'm', "true right wheel radius; 0 = "
          "nominal", minimum=0.0, maximum=1.0),
] + [p.grouped('engine') for p in ENGINE_PARAMS],
    doc="The simulator, standing in for Gazebo and its plugins (`apf_explorer.sim.node`); "
        "the engine's parameters are `apf_explorer.sim.config.ENGINE_PARAMS`.")

_EMPTY = 'std_srvs/Empty'
INTERFACE = Interface('sim', [
    publishes('clock', 'rosgraph_msgs/Clock', "simulated time: the rate of the loops that "
              "wake on it (the navigation's planner and controller); every subscriber gets "
              "every tick", rate='{clock_rate}'),
    publishes('sim/coarse_clock', 'rosgraph_msgs/Clock', "the same time for the nodes that "
              "need no more (mission.launch remaps their /clock to it)",
              rate='{coarse_clock_rate}'),
    publishes('sim/fine_clock', 'rosgraph_msgs/Clock', "the same time for the 200 Hz "
              "odometry (odometry.launch `clock_topic`)", rate='{fine_clock_rate}'),
    publishes('diff_wheels/vel', 'std_msgs/Float32MultiArray', "the wheel encoders: "
              "[left, right] [rad/s]", rate='{encoder_rate}'),
    publishes('joint_states', 'sensor_msgs/JointState', "the wheel joints (angle, speed, "
              "torque)", rate='{joint_states_rate}'),
    publishes('scan', 'sensor_msgs/LaserScan', "the lidar, frame `hokuyo`: {lidar_samples:v} "
              "rays over {lidar_angle_min:v}..{lidar_angle_max}, {lidar_range_min:v}.."
              "{lidar_range_max}, noise sd {lidar_noise_sd}; `inf` = no hit",
              rate='{scan_rate}'),
    publishes('imu', 'sensor_msgs/Imu', "frame `imu`: orientation (the odometry's yaw), "
              "angular velocity, linear acceleration as specific force (+9.81 z at rest)",
              rate='{imu_rate}'),
    publishes('camera/rgb/image_raw', 'sensor_msgs/Image', "the camera, rgb8 "
              "{camera_width:v} x {camera_height:v}, hfov {camera_hfov}, frame "
              "`camera_link_optical`; rendered only while someone subscribes",
              rate='{camera_rate}'),
    publishes('camera/rgb/camera_info', 'sensor_msgs/CameraInfo', "its intrinsics "
              "(plumb_bob, no distortion), with each frame", rate='{camera_rate}'),
    publishes('camera/depth/image_raw', 'sensor_msgs/Image', "depth, 32FC1 [m], the same "
              "camera; rendered only while someone subscribes", rate='{camera_rate}'),
    publishes('ground_truth/odom', 'nav_msgs/Odometry', "the true pose (as Gazebo's p3d), "
              "`{world_frame:v}` -> `{base_frame:v}`, twist in the child frame; for analysis and "
              "tests only", rate='{ground_truth_rate}'),
    publishes('sim/contacts', 'std_msgs/UInt32', "running count of contacts between the "
              "robot and anything but the ground", rate='{contacts_rate}'),
    publishes('sim/real_time_factor', 'std_msgs/Float64', "simulated over wall time of the "
              "last simulated second", rate='1 Hz'),
    publishes('sim/world_markers', 'visualization_msgs/MarkerArray', "the world for rviz: "
              "walls, cylinders, the marker plates with their ids", rate='latched, once'),
    subscribes('left_wheel_velocity_controller/command', 'std_msgs/Float64', "the left "
               "wheel's speed command [rad/s] (non-finite: dropped; none for "
               "{command_timeout}: 0)"),
    subscribes('right_wheel_velocity_controller/command', 'std_msgs/Float64', "the right "
               "wheel's, the same way"),
    subscribes('cmd_vel', 'geometry_msgs/Twist', "from you or a teleop tool: linear.x "
               "[m/s] and angular.z [rad/s] become the wheel commands with the URDF's "
               "wheel radius and separation (sim/cmd_vel.py); a Twist with a NaN or inf is "
               "dropped; none for {command_timeout}: the wheels stop; whichever came last of "
               "it and a wheel topic drives a wheel"),
    subscribes('faults/schedule', 'std_msgs/String', "the fault injector's schedule "
               "(latched JSON): its scan_loss, lidar_noise, imu_drift and wheel_slip windows "
               "(sim/faults.py)"),
    subscribes(None, 'any', "lockstep: simulated time waits while one's header stamp lags "
               "by more than `lockstep_slack`", names_from='lockstep_topics'),
    subscribes(None, 'any', "lockstep once per camera frame: simulated time waits while "
               "one's header stamp lags by more than a camera period plus `lockstep_slack`",
               names_from='lockstep_frame_topics'),
    serves('gazebo/reset_simulation', _EMPTY, "robot back to the spawn pose, simulated "
           "time back to 0"),
    serves('gazebo/reset_world', _EMPTY, "robot back to the spawn pose at rest; time goes "
           "on"),
    serves('gazebo/pause_physics', _EMPTY, "stop simulated time"),
    serves('gazebo/unpause_physics', _EMPTY, "restart simulated time"),
    serves('gazebo/set_model_state', 'apf_explorer/SetModelState', "the robot put at a "
           "planar pose, at rest; time goes on; gazebo_msgs/SetModelState's fields "
           "(`msg/ModelState.msg`), refusals in `status_message` (sim/placement.py)"),
], sim_time=False, doc="It keeps its own time (it publishes /clock).")


@SCHEMA.document
class SimNode:
    """The simulator node; see the module docstring for its interface."""

    def __init__(self):
        pkg_dir = package_path()
        v = SCHEMA.read(rospy.get_param)
        self.world_path = v.world or os.path.join(pkg_dir, "worlds", "rooms.world")
        self.xacro_path = v.robot_xacro or os.path.join(pkg_dir, "urdf", "robot.urdf.xacro")
        self.gui = v.gui
        self.rtf_target = v.real_time_factor
        self.world_frame = v.world_frame
        self.base_frame = v.base_frame
        cfg = sim_config(v.group('engine'))
        if cfg.lidar_angle_max <= cfg.lidar_angle_min:
            raise P.ParamError("parameters lidar_angle_min/max: expected angle_min < angle_max")
        if cfg.lidar_range_max <= cfg.lidar_range_min:
            raise P.ParamError("parameters lidar_range_min/max: expected range_min < range_max")
        if cfg.camera_far <= cfg.camera_near:
            raise P.ParamError("parameters camera_near/far: expected near < far")
        for name in ('lockstep_topics', 'lockstep_frame_topics'):
            if not all(isinstance(x, str) and x for x in v[name]):
                raise P.ParamError("parameter %s=%r: expected a list of topic names"
                                   % (name, v[name]))
        both = sorted(set(v.lockstep_topics) & set(v.lockstep_frame_topics))
        if both:
            # one slack per topic: a frame topic held to the others' slack would hold
            # time after every frame until lockstep_timeout released it
            raise P.ParamError("parameters lockstep_topics and lockstep_frame_topics both "
                               "list %s: a topic goes in one of them (a once-per-frame "
                               "stamp in lockstep_frame_topics)" % ", ".join(both))
        camera_process = v.camera_process
        self.camera_latency = v.camera_latency
        rates = {name: v[name] for name in RATES}
        geometry = {arg: v[name] for name, arg in TRUE_GEOMETRY.items() if v[name] > 0}
        if not os.path.isfile(self.xacro_path):
            raise UserError("%s: no such robot description (parameter robot_xacro)" % self.xacro_path)

        world = load_world(self.world_path)
        # PyBullet prints a banner to stderr when imported: only once the input is known good
        from apf_explorer.sim.engine import Simulation
        from apf_explorer.sim.robot import render_xacro
        urdf = render_xacro(self.xacro_path, geometry)
        # the simulated robot must have the wheels; cmd_vel is converted with the
        # nominal geometry of robot_description (robot_state_publisher's URDF), as
        # diff_drive_controller reads it (true_wheel_* stay unknown), or of this nominal
        # xacro when the simulator runs alone
        nominal = render_xacro(self.xacro_path) if geometry else urdf
        own = urdf_geometry(nominal, self.xacro_path)
        self.wheel_geometry, origin = robot_geometry(rospy.get_param,
                                                     fallback=(own, self.xacro_path))
        rospy.loginfo("sim: cmd_vel with the %s", origin)
        import xml.etree.ElementTree as ET
        self.robot_name = ET.fromstring(nominal).get("name") or ""
        self.sim = Simulation(cfg, world, urdf, gui=self.gui)
        self.world = world
        self.cfg = cfg
        if self.sim.camera_fallback is not None:
            rospy.loginfo("sim: camera_renderer raycast cannot draw this world (%s): the camera "
                          "uses PyBullet's renderer" % self.sim.camera_fallback)
        self.renderer = None
        if camera_process:
            from apf_explorer.sim.renderer import RenderProcess
            self.renderer = RenderProcess(self.world_path, None, self.sim.camera,
                                          self.sim.camera_renderer,
                                          texture_filter=cfg.texture_filter)
        self._frame_deadline = 0.0       # [s sim] publish the frame in flight by then
        self._frame_stats = [0, 0.0, 0.0]   # frames, sum and max of (publication - stamp) [s sim]
        self.timers = {n[:-5]: Periodic(r) for n, r in rates.items()}
        frame_topics = list(v.lockstep_frame_topics)
        lock_topics = list(v.lockstep_topics) + frame_topics
        # the rate asked of the lockstep topics' publishers (simrate.request_rates; 0 =
        # every message): the lockstep needs a stamp per slack, not every 200 Hz /odom
        self.lockstep_rate = v.lockstep_rate
        # with lockstep topics: time starts once their publishers are connected to the
        # simulator and every subscriber of its topics is connected, or after this long
        self.startup_timeout = v.startup_timeout
        self._frame_topics = frame_topics
        self.lockstep = Lockstep(
            lock_topics, slack=v.lockstep_slack, timeout=v.lockstep_timeout,
            slacks={t: v.lockstep_slack + 1.0 / rates['camera_rate'] for t in frame_topics})
        self.timers["rtf"] = Periodic(1.0)
        # issue 15: a wheel without a finite command for this long [s sim] is set to 0
        self.command_timeout = CommandTimeout(v.command_timeout)
        self._tick_period = min(self.timers[n].period for n in CLOCKS)
        self.synchronous = v.synchronous_publishing
        self._lock = threading.Lock()
        self._requests = []              # (what, argument, threading.Event); what: reset,
                                         # reset_world, place (x, y, yaw), pause, unpause, faults
        self._paused = False
        self._build_messages()
        self._setup_ros()

    # ---- ROS interface ------------------------------------------------------------------
    def _build_messages(self):
        s, c = self.sim, self.cfg
        self.m_clock = Clock()
        self.m_enc = Float32MultiArray(data=[0.0, 0.0])
        self.m_js = JointState(name=["left_wheel_hinge", "right_wheel_hinge"])
        self.m_scan = LaserScan()
        self.m_scan.header.frame_id = "hokuyo"
        self.m_scan.angle_min, self.m_scan.angle_max = c.lidar_angle_min, c.lidar_angle_max
        self.m_scan.angle_increment = s.lidar.angle_increment
        self.m_scan.time_increment = 0.0
        self.m_scan.scan_time = self.timers["scan"].period
        self.m_scan.range_min, self.m_scan.range_max = c.lidar_range_min, c.lidar_range_max
        self.m_imu = Imu()
        self.m_imu.header.frame_id = "imu"
        self.m_imu.orientation_covariance = [1e-6, 0, 0, 0, 1e-6, 0, 0, 0, 1e-6]
        self.m_imu.angular_velocity_covariance = [max(c.imu_gyro_noise_sd ** 2, 1e-8), 0, 0, 0,
                                                  max(c.imu_gyro_noise_sd ** 2, 1e-8), 0, 0, 0,
                                                  max(c.imu_gyro_noise_sd ** 2, 1e-8)]
        acc = max(c.imu_accel_noise_sd ** 2, 1e-6)
        self.m_imu.linear_acceleration_covariance = [acc, 0, 0, 0, acc, 0, 0, 0, acc]
        self.m_gt = Odometry()
        self.m_gt.header.frame_id = self.world_frame
        self.m_gt.child_frame_id = self.base_frame
        cam = s.camera
        self.m_info = CameraInfo(width=cam.width, height=cam.height, distortion_model="plumb_bob",
                                 D=[0.0] * 5, K=cam.K, R=[1, 0, 0, 0, 1, 0, 0, 0, 1], P=cam.P)
        self.m_info.header.frame_id = "camera_link_optical"

    def _setup_ros(self):
        pub = rospy.Publisher
        # The small high-rate topics are sent from this thread (queue_size None): rospy's
        # queued publisher hands every message to a thread per subscriber, and those
        # hand-overs cost more CPU than the sends (400 /clock ticks x 9 subscribers a
        # simulated second). A subscriber's socket buffer holds seconds of these.
        fast = synchronous_publisher if self.synchronous else pub
        # /clock (100 Hz: the navigation's loops, the recorder, rviz, anyone's node) and
        # the same time at the coarse and fine rates: every rospy and roscpp node
        # receives every message of its clock topic, so the nodes that need 20 Hz
        # (ArUco, robot_state_publisher, paths, supervisor) remap their /clock
        # to sim/coarse_clock and the 200 Hz odometry to sim/fine_clock
        self.clocks = [(self.timers[n], fast(topic, Clock, queue_size=10))
                       for n, topic in CLOCKS.items()]
        self.p_enc = fast("diff_wheels/vel", Float32MultiArray, queue_size=10)
        self.p_js = fast("joint_states", JointState, queue_size=10)
        self.p_scan = fast("scan", LaserScan, queue_size=5)
        self.p_imu = fast("imu", Imu, queue_size=10)
        self.p_rgb = pub("camera/rgb/image_raw", Image, queue_size=2)
        self.p_info = pub("camera/rgb/camera_info", CameraInfo, queue_size=2)
        self.p_depth = pub("camera/depth/image_raw", Image, queue_size=2)
        self.p_gt = fast("ground_truth/odom", Odometry, queue_size=10)
        self.p_contacts = fast("sim/contacts", UInt32, queue_size=2)
        self.p_rtf = fast("sim/real_time_factor", Float64, queue_size=2)
        self.p_markers = pub("sim/world_markers", MarkerArray, queue_size=1, latch=True)
        rospy.Subscriber("left_wheel_velocity_controller/command", Float64,
                         self._command_cb, callback_args=0, queue_size=1, tcp_nodelay=True)
        rospy.Subscriber("right_wheel_velocity_controller/command", Float64,
                         self._command_cb, callback_args=1, queue_size=1, tcp_nodelay=True)
        rospy.Subscriber("cmd_vel", Twist, self._cmd_vel_cb, queue_size=1, tcp_nodelay=True)
        rospy.Service("gazebo/reset_simulation", Empty, self._empty_service("reset"))
        rospy.Service("gazebo/reset_world", Empty, self._empty_service("reset_world"))
        from apf_explorer.srv import SetModelState   # generated by catkin (srv/)
        rospy.Service("gazebo/set_model_state", SetModelState, self._set_model_state)
        rospy.Service("gazebo/pause_physics", Empty, self._empty_service("pause"))
        rospy.Service("gazebo/unpause_physics", Empty, self._empty_service("unpause"))
        self.p_markers.publish(self._world_markers())
        rospy.Subscriber("faults/schedule", String, self._faults_cb, queue_size=1)
        if self.lockstep_rate > 0 and self.lockstep.topics:
            request_rates({rospy.resolve_name(t): self.lockstep_rate
                           for t in self.lockstep.topics})
        self._lock_subs = [rospy.Subscriber(topic, rospy.AnyMsg, self._lockstep_cb,
                                            callback_args=topic, queue_size=1,
                                            tcp_nodelay=True)
                           for topic in self.lockstep.topics]

    def _lockstep_cb(self, msg, topic):
        try:
            # a stamp later than the simulator's time was sent before a reset
            self.lockstep.update(topic, header_stamp(msg._buff), now=self.sim.time)
        except struct.error:
            rospy.logwarn_throttle(10.0, "sim: lockstep topic %s has no header" % topic)

    def _faults_cb(self, msg):
        """A fault schedule: its simulator windows apply from the main loop's next step."""
        try:
            faults = sim_faults.SimFaults(Schedule.from_json(msg.data), self.cfg.lidar_noise_sd,
                                          self.cfg.wheel_friction)
        except ScheduleError as err:
            rospy.logerr("sim: ignoring the fault schedule: %s" % err)
            return
        with self._lock:
            self._faults_pending = faults
            self._requests.append(("faults", None, threading.Event()))

    def _command_cb(self, msg, wheel):
        if not self.command_timeout.command(wheel, msg.data, self.sim.time):
            rospy.logwarn_throttle(1.0, "sim: dropped a non-finite %s wheel command (%r)"
                                   % (("left", "right")[wheel], msg.data))
            return
        self.sim.command[wheel] = msg.data

    def _cmd_vel_cb(self, msg):
        lin, ang = msg.linear, msg.angular
        problem = twist_problem((lin.x, lin.y, lin.z), (ang.x, ang.y, ang.z))
        if problem is not None:
            rospy.logwarn_throttle(1.0, "sim: dropped a cmd_vel with %s" % problem)
            return
        left, right = self.wheel_geometry.wheels(lin.x, ang.z)
        now = self.sim.time
        for wheel, value in ((0, left), (1, right)):
            if self.command_timeout.command(wheel, value, now):
                self.sim.command[wheel] = value

    def _set_model_state(self, req):
        from apf_explorer.srv import SetModelStateResponse
        st = req.model_state
        p, q, tw = st.pose.position, st.pose.orientation, st.twist
        try:
            x, y, yaw = planar_pose(st.model_name, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w),
                                    (tw.linear.x, tw.linear.y, tw.linear.z,
                                     tw.angular.x, tw.angular.y, tw.angular.z),
                                    st.reference_frame, self.robot_name, self.world_frame)
        except PlacementError as err:
            rospy.logwarn("sim: set_model_state refused: %s" % err)
            return SetModelStateResponse(success=False, status_message=str(err))
        if not self._request("place", (x, y, yaw)):
            return SetModelStateResponse(success=False, status_message="the simulator did "
                                         "not carry it out within 5 s")
        return SetModelStateResponse(
            success=True, status_message="%s at x %.3f m, y %.3f m, yaw %.3f rad"
            % (self.robot_name, x, y, yaw))

    def _request(self, what, argument=None):
        done = threading.Event()
        with self._lock:
            self._requests.append((what, argument, done))
        return done.wait(5.0)

    def _empty_service(self, what):
        """A std_srvs/Empty handler carrying out request ``what`` in the loop."""
        def handle(_):
            self._request(what)
            return EmptyResponse()
        return handle

    def _world_markers(self):
        out = MarkerArray()
        for i, prim in enumerate(marker_primitives(self.world)):
            m = Marker()
            m.header.frame_id = self.world_frame
            m.ns = prim.get("ns", "world")
            m.id = i
            m.type = {"cube": Marker.CUBE, "cylinder": Marker.CYLINDER,
                      "sphere": Marker.SPHERE}[prim["kind"]]
            m.action = Marker.ADD
            m.pose.position = Point(*prim["position"])
            (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
             m.pose.orientation.w) = prim["quaternion"]
            m.scale.x, m.scale.y, m.scale.z = prim["scale"]
            m.color = ColorRGBA(*prim["rgba"])
            m.frame_locked = False
            out.markers.append(m)
            if prim.get("text"):
                t = Marker()
                t.header.frame_id = self.world_frame
                t.ns = "labels"
                t.id = i
                t.type = Marker.TEXT_VIEW_FACING
                t.pose.position = Point(*prim.get("label_position", (
                    prim["position"][0], prim["position"][1], prim["position"][2] + 0.3)))
                t.pose.orientation.w = 1.0
                t.scale.z = 0.4                     # [m] readable in a whole-world view
                t.color = ColorRGBA(1.0, 0.85, 0.2, 1.0)   # amber on the dark unknown map
                t.text = prim["text"]
                out.markers.append(t)
        return out

    # ---- publication ----------------------------------------------------------------------
    def _publish_due(self, stamp, t):
        s, tm = self.sim, self.timers
        if tm["encoder"].due(t):
            self.m_enc.data = [s.wheel_vel[0], s.wheel_vel[1]]
            self.p_enc.publish(self.m_enc)
        if tm["imu"].due(t):
            q, gyro, force = s.imu_reading()
            m = self.m_imu
            m.header.stamp = stamp
            m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = q
            m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = gyro
            (m.linear_acceleration.x, m.linear_acceleration.y,
             m.linear_acceleration.z) = force
            self.p_imu.publish(m)
        if tm["scan"].due(t) and (s.faults is None or not s.faults.scan_lost(t)):
            self.m_scan.header.stamp = stamp
            self.m_scan.ranges = s.scan()
            self.p_scan.publish(self.m_scan)
        if tm["ground_truth"].due(t):
            self._publish_ground_truth(stamp)
        if tm["joint_states"].due(t):
            m = self.m_js
            m.header.stamp = stamp
            m.position = list(s.wheel_pos)
            m.velocity = list(s.wheel_vel)
            m.effort = [float(s.torques[0]), float(s.torques[1])]
            self.p_js.publish(m)
        if tm["camera"].due(t):
            self._publish_camera(stamp)
        elif self.renderer is not None and self.renderer.pending is not None:
            self._poll_renderer(t)
        if tm["contacts"].due(t):
            self.p_contacts.publish(UInt32(s.contacts))

    def _publish_ground_truth(self, stamp):
        pos, q, lin, ang = self.sim.ground_truth()
        m = self.m_gt
        m.header.stamp = stamp
        p = m.pose.pose
        p.position.x, p.position.y, p.position.z = pos
        p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = q
        # twist in the child frame (REP 105)
        rot = quat_to_matrix(q)
        v = rot.T.dot(lin)
        w = rot.T.dot(ang)
        tw = m.twist.twist
        tw.linear.x, tw.linear.y, tw.linear.z = v
        tw.angular.x, tw.angular.y, tw.angular.z = w
        self.p_gt.publish(m)

    def _publish_camera(self, stamp):
        """At a camera tick: render (in the render process when there is one) and publish."""
        want_rgb = self.p_rgb.get_num_connections() > 0
        want_depth = self.p_depth.get_num_connections() > 0
        if self.renderer is not None:
            frame = self.renderer.collect()     # the previous frame, if still in flight
            if frame is not None:
                self._send_frame(*frame)
            if want_rgb or want_depth:
                # the render process draws while the simulation runs on, for at most
                # camera_latency; then the loop waits for the frame (_poll_renderer)
                self.renderer.request(stamp, *self.sim.camera_pose())
                self._frame_deadline = stamp.to_sec() + self.camera_latency
                if self.camera_latency <= 0.0:
                    self._send_frame(*self.renderer.collect())
                return
        if not (want_rgb or want_depth):
            if self.p_info.get_num_connections() > 0:
                self.m_info.header.stamp = stamp
                self.p_info.publish(self.m_info)
            return
        rgb, depth = self.sim.render()
        self._send_frame(stamp, rgb, depth)

    def _poll_renderer(self, t):
        """Publish the frame in flight once simulated time ``t`` reaches its deadline
        (stamp + camera_latency), waiting for it there if it is not drawn yet: never
        earlier, so that when a frame is published does not depend on the machine."""
        if self.renderer is None or self.renderer.pending is None:
            return
        if t + 1e-9 >= self._frame_deadline:
            self._send_frame(*self.renderer.collect())

    def _send_frame(self, stamp, rgb, depth):
        want_rgb = self.p_rgb.get_num_connections() > 0
        want_depth = self.p_depth.get_num_connections() > 0
        cam = self.sim.camera
        late = self.sim.time - stamp.to_sec()
        st = self._frame_stats
        st[0], st[1], st[2] = st[0] + 1, st[1] + late, max(st[2], late)
        self.m_info.header.stamp = stamp
        self.p_info.publish(self.m_info)
        if want_rgb:
            self.p_rgb.publish(Image(header=self._hdr(stamp), height=cam.height, width=cam.width,
                                     encoding="rgb8", is_bigendian=0, step=3 * cam.width,
                                     data=rgb.tobytes()))
        if want_depth:
            self.p_depth.publish(Image(header=self._hdr(stamp), height=cam.height,
                                       width=cam.width, encoding="32FC1", is_bigendian=0,
                                       step=4 * cam.width, data=depth.tobytes()))

    @staticmethod
    def _hdr(stamp):
        return Header(stamp=stamp, frame_id="camera_link_optical")

    # ---- main loop ------------------------------------------------------------------------
    def _handle_requests(self):
        with self._lock:
            requests, self._requests = self._requests, []
        for what, argument, done in requests:
            if what == "reset":
                if self.renderer is not None:
                    self.renderer.collect()      # a frame of the old time line: drop it
                self.sim.reset()
                self.lockstep.reset()
                self._count_frame_topics()
                for timer in self.timers.values():
                    timer.reset()
                self._pace_origin = None
                rospy.loginfo("sim: simulation reset, time back to 0")
            elif what == "reset_world":
                self.sim.reset_world()
                rospy.loginfo("sim: world reset (robot at the spawn pose), time goes on at "
                              "%.3f s" % self.sim.time)
            elif what == "place":
                self.sim.place(*argument)
                rospy.loginfo("sim: robot put at x %.3f m, y %.3f m, yaw %.3f rad "
                              "(set_model_state)" % argument)
            elif what == "faults":
                faults = sim_faults.install(self.sim, self._faults_pending)
                rospy.loginfo("sim: fault schedule set: %d simulator window(s)"
                              % (faults.count if faults else 0))
            elif what == "pause":
                self._paused = True
            elif what == "unpause":
                self._paused = False
                self._pace_origin = None
            done.set()

    def run(self):
        try:
            self._loop()
        except rospy.ROSException:
            if not rospy.core.is_shutdown_requested():  # publishers close on shutdown
                raise
        finally:
            if self.renderer is not None:
                self.renderer.close()
            self.sim.close()
            if self.lockstep.topics:
                rospy.loginfo("sim: lockstep held simulated time for %.1f s of wall time "
                              "(%s)" % (self.lockstep.waited, self.lockstep.wait_summary()))
            n, total, worst = self._frame_stats
            if n:
                rospy.loginfo("sim: camera (%s%s): %d frames, published %.1f ms (mean), "
                              "%.1f ms (max) of simulated time after their stamps"
                              % (self.sim.camera_renderer, ", render process" if self.renderer
                                 else "", n, 1e3 * total / n, 1e3 * worst))

    def _count_frame_topics(self):
        """The frame lockstep topics with a publisher connected count from now: the
        next frame is waited for even before the node's first result."""
        connected = [topic for topic, sub in zip(self.lockstep.topics, self._lock_subs)
                     if topic in self._frame_topics and sub.get_num_connections()]
        self.lockstep.count_from(connected, self.sim.time)

    def _startup_barrier(self):
        """With lockstep topics, before time starts: wait until each lockstep topic's
        publishers are connected to the simulator and every subscriber the master lists
        for the simulator's topics is connected to it, at most ``startup_timeout`` wall
        seconds. Without it a fast simulator ran seconds of simulated time while the
        nodes were still connecting (the odometry missed the IMU for the first 5 s)."""
        import rosgraph
        master = rosgraph.Master(rospy.get_name())
        me = rospy.get_name()
        pubs = [p for p in vars(self).values() if isinstance(p, rospy.Publisher)]
        pubs += [pub for _, pub in self.clocks]
        deadline = time.monotonic() + self.startup_timeout
        waiting = ["the master"]
        alive, dead = set(), set()
        while not rospy.is_shutdown() and time.monotonic() < deadline:
            try:
                publishers, subscribers, _ = master.getSystemState()
            except Exception:            # noqa: BLE001 - the master is busy or gone
                time.sleep(0.05)
                continue
            publishers, subscribers = dict(publishers), dict(subscribers)
            waiting = []
            for sub in self._lock_subs:
                expected = len([n for n in publishers.get(sub.resolved_name, []) if n != me])
                if expected == 0 or sub.get_num_connections() < expected:
                    waiting.append("a publisher of %s" % sub.resolved_name)
            for pub in pubs:
                wanted = set(subscribers.get(pub.resolved_name, [])) - {me} - dead
                have = {getattr(c, "endpoint_id", None) for c in pub.impl.connections}
                waiting += ["%s on %s" % (n, pub.resolved_name) for n in sorted(wanted - have)]
            if not waiting:
                return True
            # a node killed earlier stays registered with the master: never wait for it
            for name in {w.split(" on ")[0] for w in waiting if " on " in w} - alive - dead:
                (alive if _answers(master, name) else dead).add(name)
            time.sleep(0.05)
        if waiting and not rospy.is_shutdown():
            rospy.logwarn("sim: starting time after %.0f s without: %s" % (
                self.startup_timeout, ", ".join(waiting[:6])))
        return False

    def _loop(self):
        s, tm = self.sim, self.timers
        if self.lockstep.topics and self.startup_timeout > 0:
            started = time.monotonic()
            if self._startup_barrier():
                rospy.loginfo("sim: every node connected after %.1f s: time starts"
                              % (time.monotonic() - started))
            self._count_frame_topics()
        self._pace_origin = None
        rtf_mark = (0.0, time.monotonic())
        # Between two events (a timer's tick, the frame in flight's deadline, a wheel
        # command's timeout) a step only integrates: the loop skips the checks, which
        # at 1 kHz cost more than some of the steps' physics (the same publications at
        # the same times: each check is made again at the first step that reaches it).
        next_event = -math.inf
        while not rospy.is_shutdown():
            if self._requests:
                self._handle_requests()
                rtf_mark = (s.time, time.monotonic())
                next_event = -math.inf
            if self._paused:
                time.sleep(0.01)
                continue
            t = s.time
            if t + 1e-9 >= next_event:
                due = [pub for timer, pub in self.clocks if timer.due(t)]
                stamp = rospy.Time.from_sec(t)
                if due:
                    self.m_clock.clock = stamp
                    for pub in due:
                        pub.publish(self.m_clock)
                    set_sim_time(stamp)     # this node's own clock, without subscribing
                    if self.lockstep.topics:
                        self.lockstep.wait(t - self._tick_period, rospy.is_shutdown)
                    self._pace(t)
                self._publish_due(stamp, t)
                if tm["rtf"].due(t) and t > 0:
                    now = time.monotonic()
                    dt_wall = now - rtf_mark[1]
                    if dt_wall > 0:
                        self.p_rtf.publish(Float64((t - rtf_mark[0]) / dt_wall))
                    rtf_mark = (t, now)
                for wheel in self.command_timeout.apply(t, s.command):
                    rospy.logwarn("sim: no finite %s wheel command for %.2f s (simulated): "
                                  "wheel set to 0 (command_timeout)" % (
                                      ("left", "right")[wheel], self.command_timeout.timeout))
                next_event = self._next_event()
            s.step()

    def _next_event(self):
        """The simulated time [s] of the loop's next event: the earliest timer tick, the
        deadline of a frame in flight, a wheel command's timeout."""
        due = min(timer.next for timer in self.timers.values())
        if self.renderer is not None and self.renderer.pending is not None:
            due = min(due, self._frame_deadline)
        return min(due, self.command_timeout.next_check())

    def _pace(self, t):
        """Sleep so that simulated time runs at ~real_time_factor times wall time."""
        if self.rtf_target <= 0:
            return
        now = time.monotonic()
        if self._pace_origin is None:
            self._pace_origin = (t, now)
            return
        ahead = (t - self._pace_origin[0]) / self.rtf_target - (now - self._pace_origin[1])
        if ahead > 0:
            time.sleep(ahead)
        elif ahead < -0.5:           # far behind (slow machine): do not try to catch up
            self._pace_origin = (t, now)


def _answers(master, name, timeout=0.5):
    """Whether node ``name`` registered with ``master`` answers on its XML-RPC URI
    (within ``timeout`` seconds, on this call's connection only)."""
    import xmlrpc.client

    class _Transport(xmlrpc.client.Transport):
        def make_connection(self, host):
            conn = super().make_connection(host)
            conn.timeout = timeout
            return conn

    try:
        uri = master.lookupNode(name)
        xmlrpc.client.ServerProxy(uri, transport=_Transport()).getPid(rospy.get_name())
        return True
    except Exception:  # noqa: BLE001 - refused, timed out, unknown: not a live node
        return False


def main():
    def _main():
        # The simulator is the source of /clock: it must not subscribe to its own /clock
        # (a thread deserialising 400 messages a second); it sets rospy's time itself.
        from apf_explorer import receiver, rosguard
        rosguard.install()      # before init_node: see apf_explorer.rosguard
        receiver.receive_in_one_thread()   # every subscription read by one thread
        rospy.init_node("sim", disable_rostime=True)
        set_sim_time(rospy.Time(0))
        node = SimNode()
        rospy.loginfo("sim: world %s loaded, %d models; stepping at %.0f Hz"
                      % (node.world_path, len(node.world.models), 1.0 / node.cfg.physics_dt))
        node.run()
    run_main(_main, "sim")
