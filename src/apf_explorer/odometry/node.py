"""The ``odometry`` node: wheel encoders (+ IMU yaw) -> /odom and tf odom -> base frame.

Technical report chapter 4: a periodic task (200 Hz in simulated time) that maps the
wheel speeds of ``diff_wheels/vel`` to (v, w) with eqs. (1)-(2), integrates them with
second-order Runge-Kutta, eqs. (8)-(10), from the initial pose (11)-(13), taking the
yaw from ``imu`` (the report's final design) or from the encoders alone (passive
odometry). The maths lives in :mod:`apf_explorer.odometry.integrator`; this module only
does ROS I/O, timing and parameter checking.

Topics (relative names; the launch file runs the node in the root namespace):

- subscribes ``diff_wheels/vel`` (std_msgs/Float32MultiArray, [left, right] rad/s),
  ``imu`` (sensor_msgs/Imu, only its orientation is used);
- publishes ``odom`` (nav_msgs/Odometry; REP 105: pose in ``~odom_frame``, twist in
  ``~base_frame``) and the tf ``~odom_frame -> ~base_frame``, same stamp, every cycle.
- serves ``~reset_pose`` (apf_explorer/ResetPose: x [m], y [m], yaw [rad]): the estimate
  put at that pose in ``~odom_frame``, as told after the robot was moved (the
  simulator's gazebo/set_model_state or gazebo/reset_world): as a real robot's odometry,
  it does not follow a teleport by itself. A non-finite pose is refused.
- fault injection (apf_explorer.faults, off unless its fault_injector runs): subscribes
  ``faults/schedule`` (std_msgs/String, latched JSON); during its ``odom_loss`` windows
  (simulated time) the node integrates as usual but publishes neither odom nor the tf.
"""
import math
import os
import threading

import rospy
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from apf_explorer import inputcheck, params, rawmsg
from apf_explorer.errors import run_main
from apf_explorer.faults.schedule import ODOMETRY_KINDS, Schedule, ScheduleError
from apf_explorer.geometry import quaternion_yaw, wrap_angle
from apf_explorer.interfaces import Interface, publishes, serves, subscribes
from apf_explorer.simrate import SimTicker, TimeJumpedBack, synchronous_publisher
from apf_explorer.odometry.integrator import YAW_SOURCES, OdometryIntegrator
from apf_explorer.odometry.umbmark import FACTOR_MAX, FACTOR_MIN, load_calibration_yaml
from apf_explorer.paramschema import FrameId, Param, Schema
from apf_explorer.robotgeometry import WHEEL_RADIUS, WHEEL_SEPARATION, robot_geometry

PROG = 'odometry'

# Keyword arguments of OdometryIntegrator that come straight from parameters.
_INTEGRATOR_KEYS = (
    'wheel_radius', 'wheel_separation', 'wheelbase_factor', 'left_radius_factor',
    'right_radius_factor', 'initial_x', 'initial_y', 'initial_yaw', 'yaw_source',
    'cov_initial_xy', 'cov_initial_yaw', 'cov_k_distance', 'cov_k_angle',
    'cov_imu_yaw_rate', 'twist_var_v', 'twist_var_w')



SCHEMA = Schema('odometry', 'config/odometry.yaml', [
    Param('rate', 200.0, float, 'Hz', "loop rate in simulated time; Ts is the measured time "
          "between iterations, so a skipped tick is integrated over 2/rate", above=0),
    Param('stale_timeout', 0.2, float, 's', "no encoder (or, with yaw_source imu, IMU) "
          "message for this long in simulated time holds the pose", above=0),
    Param('warn_period', 2.0, float, 's', "throttle period of the repeated warnings", above=0),
    Param('max_wheel_speed', 100.0, float, 'rad/s', "an encoder speed beyond this is absurd: "
          "the message is refused as missing data", above=0),
    Param('quaternion_tolerance', 0.1, float, '-', "an IMU orientation whose norm is farther "
          "than this from 1 (or not finite) is refused as missing data",
          minimum=0.0, maximum=1.0),
    Param('yaw_source', 'imu', str, '', "imu (yaw from the IMU orientation, relative to the "
          "first IMU message, plus initial_yaw) or encoders (passive odometry, eq. 10)",
          choices=YAW_SOURCES),
    WHEEL_RADIUS, WHEEL_SEPARATION,
    Param('wheelbase_factor', 1.0, float, '-', "UMBmark E_b: effective wheelbase = E_b * "
          "wheel_separation", minimum=FACTOR_MIN, maximum=FACTOR_MAX),
    Param('left_radius_factor', 1.0, float, '-', "UMBmark c_L: left wheel radius = c_L * "
          "wheel_radius", minimum=FACTOR_MIN, maximum=FACTOR_MAX),
    Param('right_radius_factor', 1.0, float, '-', "UMBmark c_R: right wheel radius = c_R * "
          "wheel_radius", minimum=FACTOR_MIN, maximum=FACTOR_MAX),
    Param('calibration_file', '', str, '', "YAML written by umbmark.write_calibration_yaml; "
          "when set, its three factors replace the three above"),
    Param('initial_x', 0.0, float, 'm', "initial pose in the odom frame, eq. 11"),
    Param('initial_y', 0.0, float, 'm', "eq. 12"),
    Param('initial_yaw', 0.0, float, 'rad', "eq. 13", minimum=-2.0 * math.pi,
          maximum=2.0 * math.pi),
    Param('odom_frame', 'odom', FrameId, '', "header.frame_id of /odom and the tf parent"),
    Param('base_frame', 'robot_footprint', FrameId, '', "child_frame_id of /odom and the "
          "tf child"),
    Param('cov_initial_xy', 1e-6, float, 'm^2', "initial variance of x and y", minimum=0.0),
    Param('cov_initial_yaw', 1e-6, float, 'rad^2', "initial variance of the yaw",
          minimum=0.0),
    Param('cov_k_distance', 1e-3, float, 'm^2/m', "growth of var_x, var_y per metre driven",
          minimum=0.0),
    Param('cov_k_angle', 2e-3, float, 'rad^2/rad', "growth of var_yaw per radian turned "
          "(yaw_source encoders)", minimum=0.0),
    Param('cov_imu_yaw_rate', 1e-6, float, 'rad^2/s', "growth of var_yaw per second "
          "(yaw_source imu: the IMU's drift)", minimum=0.0),
    Param('twist_var_v', 1e-4, float, '(m/s)^2', "variance of vx and vy, constant",
          minimum=0.0),
    Param('twist_var_w', 1e-3, float, '(rad/s)^2', "variance of wz, constant", minimum=0.0),
], doc="Wheel-encoder (+ IMU yaw) odometry, report chapter 4 "
       "(`apf_explorer.odometry.node`).")


def read_params(get_param):
    """Read and check every private parameter (:data:`SCHEMA`) with
    ``get_param(name, default)``, and the wheel geometry
    (:func:`apf_explorer.robotgeometry.robot_geometry`: ``robot_description``'s unless
    ``~wheel_radius`` / ``~wheel_separation`` override it).

    Returns a dict keyed by the parameter names without '~', ``wheel_radius`` and
    ``wheel_separation`` the geometry used, ``wheel_geometry_origin`` one line saying
    where it came from. Raises
    :class:`apf_explorer.params.ParamError` or
    :class:`apf_explorer.odometry.umbmark.CalibrationError` (both UserErrors) with one
    line naming the culprit. Needs no ROS master when ``get_param`` is a plain function.
    """
    p = SCHEMA.read(get_param)
    geometry, p['wheel_geometry_origin'] = robot_geometry(get_param, p['wheel_radius'],
                                                          p['wheel_separation'])
    p['wheel_radius'], p['wheel_separation'] = geometry.radius, geometry.separation
    p['calibration_file'] = p['calibration_file'].strip()
    if p['odom_frame'] == p['base_frame']:
        raise params.ParamError("parameters ~odom_frame and ~base_frame are both %r: they "
                                "must differ" % p['odom_frame'])
    if p['calibration_file']:
        p.update(load_calibration_yaml(os.path.expanduser(p['calibration_file'])))
    return p


def reset_pose_problem(x, y, yaw):
    """None if a reset_pose request (x [m], y [m], yaw [rad]) can be carried out, else one
    line saying why not."""
    bad = ["%s=%r" % (n, v) for n, v in (('x', x), ('y', y), ('yaw', yaw))
           if not math.isfinite(v)]
    return "not finite: %s" % ", ".join(bad) if bad else None


INTERFACE = Interface('odometry', [
    subscribes('diff_wheels/vel', 'std_msgs/Float32MultiArray', "the wheel encoders, "
               "[left, right] [rad/s] (read from the bytes)"),
    subscribes('imu', 'sensor_msgs/Imu', "the yaw source: only the orientation is read",
               when='`yaw_source` imu'),
    subscribes('/clock', 'rosgraph_msgs/Clock', "rospy's own simulated clock (odometry.launch "
               "remaps it to the simulator's 200 Hz /sim/fine_clock): the node's cycles run "
               "as it arrives, one per tick of `{rate}`"),
    subscribes('faults/schedule', 'std_msgs/String', "the fault injector's schedule: no "
               "odom and no tf during its odom_loss windows"),
    publishes('odom', 'nav_msgs/Odometry', "the pose estimate (RK2, report eqs. 8-13): "
              "pose in `{odom_frame:v}`, twist in `{base_frame:v}` (REP 105)", rate='{rate}'),
    publishes('/tf', 'tf2_msgs/TFMessage', "`{odom_frame:v}` -> `{base_frame:v}`, the "
              "stamp of /odom", rate='{rate}'),
    serves('~reset_pose', 'apf_explorer/ResetPose', "the estimate put at (x [m], y [m], "
           "yaw [rad]) in `{odom_frame:v}`, as told after a teleport (it does not follow one by "
           "itself); a non-finite pose is refused"),
])


@SCHEMA.document
class OdometryNode(object):
    """Wheel-encoder (+ IMU yaw) odometry, report chapter 4.

    Behaviour: nothing is published before the first encoder message (and, with the
    IMU as yaw source, the first IMU message). Stale input holds the pose and publishes
    it with zero twist. Malformed or absurd messages (fewer than 2 values, NaN/inf,
    speeds beyond ~max_wheel_speed, a non-finite quaternion or one not of unit norm)
    are dropped as missing data, counted (``refusals``) and warned about once per
    warn_period. If simulated time
    goes backwards (/gazebo/reset_simulation) the state returns to the initial pose,
    the IMU reference is re-taken from the next IMU message and the node goes on.
    """

    def __init__(self, get_param=None):
        cfg = read_params(get_param or rospy.get_param)
        self.cfg = cfg
        self.rate = cfg['rate']
        self.stale_timeout = cfg['stale_timeout']     # [s]; the loop's times are floats
        self.warn_period = cfg['warn_period']
        self.use_imu = cfg['yaw_source'] == 'imu'
        self.integrator = OdometryIntegrator(**{k: cfg[k] for k in _INTEGRATOR_KEYS})

        # Inputs, written by the callbacks and read by the loop under this one lock.
        self._lock = threading.Lock()
        self._wheels = None          # (w_left, w_right) [rad/s], latest valid message
        self._wheels_stamp = None    # [s] simulated time of its arrival
        self._imu_yaw = None         # latest raw IMU yaw [rad]
        self._imu_stamp = None
        self._imu_first_yaw = None   # raw yaw of the first IMU message since (re)start
        self._last_time = None       # [ns] simulated time of the previous loop iteration
        self._pending_pose = None    # (x, y, yaw) of a reset_pose, for the loop to apply
        self.refusals = inputcheck.Refusals()

        # Messages built once and refilled every cycle.
        self._odom = Odometry()
        self._odom.header.frame_id = cfg['odom_frame']
        self._odom.child_frame_id = cfg['base_frame']
        self._pose_cov = self.integrator.pose_covariance()
        self._odom.pose.covariance = self._pose_cov
        self._odom.twist.covariance = self.integrator.twist_covariance()
        self._tf = TransformStamped()
        self._tf.header.frame_id = cfg['odom_frame']
        self._tf.child_frame_id = cfg['base_frame']
        self._tf_list = [self._tf]

        # Sent from the loop's thread (simrate.synchronous_publisher): rospy's queued
        # publishers hand each message to a thread per subscriber, which at 200 Hz cost
        # more CPU than the rest of the node. /tf is tf2's global topic, as
        # tf2_ros.TransformBroadcaster publishes it (this is that, unqueued).
        self._odom_pub = synchronous_publisher('odom', Odometry)
        self._tf_pub = synchronous_publisher('/tf', TFMessage)
        self._tf_msg = TFMessage(transforms=self._tf_list)
        # The inputs (200 and 150 Hz) are read from their bytes (apf_explorer.rawmsg):
        # the node uses two floats of one and the quaternion of the other.
        self._wheels_sub = rospy.Subscriber('diff_wheels/vel', rospy.AnyMsg,
                                            self._on_wheels, queue_size=10,
                                            tcp_nodelay=True)
        self._odom_loss = ()         # odom_loss windows of the fault schedule, if any
        self._faults_sub = rospy.Subscriber('faults/schedule', String, self._on_faults,
                                            queue_size=1)
        self._imu_sub = None
        if self.use_imu:
            self._imu_sub = rospy.Subscriber('imu', rospy.AnyMsg, self._on_imu, queue_size=10,
                                             tcp_nodelay=True)
        from apf_explorer.srv import ResetPose   # generated by catkin (srv/)
        self._reset_pose_srv = rospy.Service('~reset_pose', ResetPose, self._on_reset_pose)
        rospy.loginfo("odometry: %s", cfg['wheel_geometry_origin'])
        rospy.loginfo("odometry: %.0f Hz, yaw from %s, wheel radius %.4f m (L x%.4f, "
                      "R x%.4f), wheelbase %.4f m (x%.4f)%s",
                      self.rate, cfg['yaw_source'], cfg['wheel_radius'],
                      cfg['left_radius_factor'], cfg['right_radius_factor'],
                      cfg['wheel_separation'], cfg['wheelbase_factor'],
                      ", calibration %s" % cfg['calibration_file']
                      if cfg['calibration_file'] else "")

    # -- callbacks -----------------------------------------------------------------
    def _on_wheels(self, raw):
        try:
            data = rawmsg.read_float32_array(raw._buff)
        except rawmsg.RawMessageError:
            data = ()
        problem = ("%d values (need [left, right] rad/s)" % len(data) if len(data) < 2 else
                   inputcheck.wheels_problem(float(data[0]), float(data[1]),
                                             self.cfg['max_wheel_speed']))
        if problem is not None:
            self._refuse('diff_wheels/vel', problem)
            return
        now = rospy.get_time()
        with self._lock:
            self._wheels = (float(data[0]), float(data[1]))
            self._wheels_stamp = now

    def _on_imu(self, raw):
        try:
            _, (qx, qy, qz, qw) = rawmsg.read_imu_orientation(raw._buff)
        except rawmsg.RawMessageError as err:
            self._refuse('imu', "malformed: %s" % err)
            return
        problem = inputcheck.quaternion_problem((qx, qy, qz, qw),
                                                self.cfg['quaternion_tolerance'])
        if problem is not None:
            self._refuse('imu', problem)
            return
        yaw = quaternion_yaw((qx, qy, qz, qw))
        now = rospy.get_time()
        with self._lock:
            self._imu_yaw = yaw
            self._imu_stamp = now
            if self._imu_first_yaw is None:
                self._imu_first_yaw = yaw

    def _on_reset_pose(self, req):
        from apf_explorer.srv import ResetPoseResponse
        problem = reset_pose_problem(req.x, req.y, req.yaw)
        if problem is not None:
            rospy.logwarn("odometry: reset_pose refused: %s" % problem)
            return ResetPoseResponse(success=False, status_message=problem)
        self.set_pose(req.x, req.y, req.yaw)
        return ResetPoseResponse(success=True, status_message="pose set to (%.3f, %.3f, %.3f)"
                                 % (req.x, req.y, wrap_angle(req.yaw)))

    def set_pose(self, x, y, yaw):
        """The estimate put at (x, y, yaw) in the odom frame (the reset_pose service), by
        the loop at its next cycle (it owns the integrator)."""
        with self._lock:
            self._pending_pose = (float(x), float(y), float(yaw))
        rospy.loginfo("odometry: pose set to (%.3f, %.3f, %.3f) (reset_pose)", x, y, yaw)

    def _refuse(self, name, problem):
        with self._lock:
            line = self.refusals.refuse(name, problem)
        rospy.logwarn_throttle(self.warn_period, "odometry: " + line)

    def _on_faults(self, msg):
        try:
            self._odom_loss = tuple(Schedule.from_json(msg.data).of(ODOMETRY_KINDS))
        except ScheduleError as err:
            rospy.logerr("odometry: ignoring the fault schedule: %s" % err)

    # -- loop ----------------------------------------------------------------------
    def reset(self, reason):
        """Back to the initial pose; wait for fresh inputs and a new IMU reference."""
        with self._lock:
            self._wheels = self._wheels_stamp = None
            self._imu_yaw = self._imu_stamp = self._imu_first_yaw = None
            self._last_time = None
            self.integrator.reset()
        rospy.loginfo("odometry: %s: reset to the initial pose (%.3f, %.3f, %.3f)",
                      reason, self.integrator.initial_x, self.integrator.initial_y,
                      self.integrator.initial_yaw)

    def update(self, now):
        """One cycle at time ``now`` (rospy.Time): integrate if possible, then publish.
        The arithmetic is on float seconds (genpy Time and Duration objects at 200 Hz
        were a quarter of the node's interpreter time)."""
        ns = now.secs * 1000000000 + now.nsecs
        t = ns * 1e-9
        with self._lock:
            last = self._last_time
            if last is not None and ns < last:
                jumped = True
            else:
                jumped = False
                self._last_time = ns
                wheels, wheels_stamp = self._wheels, self._wheels_stamp
                imu_yaw, imu_stamp = self._imu_yaw, self._imu_stamp
                imu_first = self._imu_first_yaw
                pose, self._pending_pose = self._pending_pose, None
        if jumped:
            self.reset("simulated time moved backwards (%.3f s -> %.3f s)" % (last * 1e-9, t))
            return False
        if pose is not None:
            self.integrator.set_pose(*pose, raw_imu_yaw=imu_yaw if self.use_imu else None)
        if wheels is None:
            rospy.loginfo_throttle(self.warn_period,
                                   "odometry: waiting for the first diff_wheels/vel message")
            return False
        integ = self.integrator
        if self.use_imu:
            if imu_yaw is None:
                rospy.logwarn_throttle(self.warn_period, "odometry: yaw_source is imu but "
                                       "no imu message has arrived yet: waiting")
                return False
            if integ.imu_reference is None:
                integ.set_imu_reference(imu_first)
        if last is None:
            dt = 0.0
        else:
            dt = (ns - last) / 1e9        # as rospy.Duration.to_sec: the same bits
            if dt <= 0.0:
                return False   # the clock has not moved: nothing new to stamp
        wheels_late = t - wheels_stamp > self.stale_timeout
        stale = wheels_late
        if self.use_imu and t - imu_stamp > self.stale_timeout:
            stale = True
            rospy.logwarn_throttle(self.warn_period, "odometry: no imu message for %.3f s: "
                                   "holding the pose" % (t - imu_stamp))
        if wheels_late:
            rospy.logwarn_throttle(self.warn_period, "odometry: no diff_wheels/vel message "
                                   "for %.3f s: holding the pose" % (t - wheels_stamp))
        if stale:
            integ.hold()
        else:
            integ.step(wheels[0], wheels[1], dt, imu_yaw if self.use_imu else None)
        if self._odom_loss and any(f.active(t) for f in self._odom_loss):
            return True          # a fault window: the output is lost, not the state
        self.publish(now)
        return True

    def publish(self, stamp):
        """Fill the pre-built messages from the integrator and send them, same stamp."""
        integ = self.integrator
        half = 0.5 * integ.yaw
        qz, qw = math.sin(half), math.cos(half)
        odom = self._odom
        odom.header.stamp = stamp
        pose = odom.pose.pose
        pose.position.x = integ.x
        pose.position.y = integ.y
        pose.orientation.z = qz
        pose.orientation.w = qw
        cov = self._pose_cov
        cov[0] = cov[7] = integ.var_xy
        cov[35] = integ.var_yaw
        odom.twist.twist.linear.x = integ.v
        odom.twist.twist.angular.z = integ.w
        tf = self._tf
        tf.header.stamp = stamp
        tf.transform.translation.x = integ.x
        tf.transform.translation.y = integ.y
        tf.transform.rotation.z = qz
        tf.transform.rotation.w = qw
        self._odom_pub.publish(odom)
        self._tf_pub.publish(self._tf_msg)

    def spin(self):
        """Run the periodic loop until shutdown; survive simulated time jumping back.

        One cycle per tick of simulated time (apf_explorer.simrate): after a stall the
        missed ticks are run with their own stamps, so /odom keeps its 200 Hz. Under
        simulated time the cycles run in the thread that receives the clock, right
        after rospy has set its time from it (this node's callback on rospy's own /clock
        subscription, which the launch remaps to the simulator's 200 Hz clock): no other
        thread is woken 200 times a simulated second to run them.
        """
        ticker = SimTicker(self.rate)
        if rospy.get_param('/use_sim_time', False):
            self._ticker = ticker
            self._cycle_lock = threading.Lock()   # one cycle at a time, whichever thread
            self._failure = None
            self._clock_sub = rospy.Subscriber('/clock', Clock, self._on_clock, queue_size=1)
            rospy.spin()
            if self._failure is not None:
                raise self._failure     # the node ends as the loop's error would end it
            return
        while not rospy.is_shutdown():
            try:
                stamps = ticker.wait()
            except TimeJumpedBack as jump:
                self.reset(str(jump))
                continue
            except rospy.ROSInterruptException:
                break
            for stamp in stamps:
                self.update(stamp)

    def _on_clock(self, msg):
        # Called on apf_explorer.receiver's one thread (rospy's own thread per connection
        # if the receiver has ended; two /clock publishers during a simulator's
        # restart): the lock keeps the ticker and the integrator to one cycle at a time,
        # whichever thread runs it. An error
        # in a cycle must end the node, as it did in the loop's own thread, not stay in
        # rospy's callback handler with /odom gone silent: it shuts the node down and
        # spin() raises it.
        with self._cycle_lock:
            if self._failure is not None:
                return
            clock = msg.clock
            try:
                try:
                    stamps = self._ticker.due(clock.secs + 1e-9 * clock.nsecs)
                except TimeJumpedBack as jump:
                    self.reset(str(jump))
                    return
                for stamp in stamps:
                    self.update(stamp)
            except Exception as err:        # noqa: BLE001 -- re-raised by spin()
                self._failure = err
                rospy.logfatal("odometry: cycle failed, shutting down: %r" % (err,))
                rospy.signal_shutdown("odometry cycle failed: %r" % (err,))


def _main():
    from apf_explorer import receiver, rosguard
    rosguard.install()      # before init_node: see apf_explorer.rosguard
    receiver.receive_in_one_thread()   # every subscription read by one thread
    rospy.init_node(PROG)
    node = OdometryNode()
    node.spin()
    return 0


def main():
    """Entry point of nodes/odometry: bad parameters -> one line on stderr, exit 2."""
    run_main(_main, PROG)
