"""The ``slam_gmapping`` node: laser scans + odometry tf -> occupancy grid and tf map -> odom.

Technical report chapter 7: the original ran ROS's slam_gmapping, which "relates each
scan data to the odometry transform frame", "requires the tf between robot's base frame
(robot_footprint) and the odometry frame (odom) and provides a tf between the map and
the odometry frames". This node keeps slam_gmapping's interface (node name, topics,
service, tf, parameter names and meanings) on top of the rospy-free core:
:class:`apf_explorer.mapping.grid.OccupancyGrid` (the map, ray tracing) and
:class:`apf_explorer.mapping.matcher.Mapper` (update policy, scan matching against the
map built so far, the map -> odom correction). The chapter has no numbered equations.

Interface (relative names; launch/mapping.launch runs it in the root namespace):

- subscribes ``scan`` (sensor_msgs/LaserScan); tf ``~odom_frame -> ~base_frame`` at
  each scan's stamp and ``~base_frame -> <scan frame>`` (looked up once; the laser must
  be mounted planar, upside down is fine);
- publishes ``map`` (nav_msgs/OccupancyGrid, latched) and ``map_metadata``
  (nav_msgs/MapMetaData, latched) after the first processed scan and then, while the
  map changes, every ``~map_update_interval`` (checked on every scan, so the last
  changes are published also after the robot stopped); ``~entropy`` (std_msgs/Float64, the Gaussian entropy of the
  matched pose, see matcher.py) after every matched scan;
- serves ``dynamic_map`` (nav_msgs/GetMap): the last published map;
- broadcasts tf ``~map_frame -> ~odom_frame`` every ``~transform_publish_period``,
  stamped one period ahead (as slam_gmapping does), the identity until the first scan.

Simulated time jumping back (/gazebo/reset_simulation): the tf buffer is cleared, the
map is cleared and the correction returns to the identity - the odometry restarts at
its initial pose, so a new run starts with a new map (the laser mounting found on the
first scan is kept: robot_state_publisher's latched static tf is not sent again).
"""
import array
import math
import threading

import numpy as np
import rospy
import tf2_ros
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import MapMetaData, OccupancyGrid
from nav_msgs.srv import GetMap, GetMapResponse
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float64

from apf_explorer import params
from apf_explorer.errors import run_main
from apf_explorer.mapping.grid import OccupancyGrid as Grid
from apf_explorer.mapping.matcher import Mapper, ScanMatcher

PROG = 'slam_gmapping'
PLANAR_TOLERANCE = 0.001    # |laser z . base z| must be 1 within this (as slam_gmapping)



def read_params(get_param):
    """Read and check every private parameter with ``get_param(name, default)``.

    Returns a dict keyed by the names without '~'; raises ParamError (one line naming
    the parameter and what is accepted). Needs no ROS master with a plain function.
    """
    p = {}
    for name, default in (('base_frame', 'robot_footprint'), ('odom_frame', 'odom'),
                          ('map_frame', 'map')):
        p[name] = params.frame_id(get_param, '~' + name, default)
    if len({p['base_frame'], p['odom_frame'], p['map_frame']}) != 3:
        raise params.ParamError("parameters ~base_frame, ~odom_frame, ~map_frame (%r, %r, %r): "
                                "expected three different frames"
                                % (p['base_frame'], p['odom_frame'], p['map_frame']))
    p['transform_publish_period'] = params.checked(get_param, '~transform_publish_period',
                                                   0.05, minimum=0.0)
    p['map_update_interval'] = params.positive(get_param, '~map_update_interval', 2.0)
    p['tf_timeout'] = params.checked(get_param, '~tf_timeout', 0.5, minimum=0.0)
    p['warn_period'] = params.positive(get_param, '~warn_period', 5.0)
    # map geometry
    p['delta'] = params.checked(get_param, '~delta', 0.05, minimum=0.005, maximum=1.0)
    for name, default in (('xmin', -12.0), ('ymin', -12.0), ('xmax', 12.0), ('ymax', 12.0)):
        p[name] = params.checked(get_param, '~' + name, default, minimum=-1e4, maximum=1e4)
    if not (p['xmax'] > p['xmin'] and p['ymax'] > p['ymin']):
        raise params.ParamError("parameters ~xmin/~xmax/~ymin/~ymax (%g, %g, %g, %g): expected "
                                "xmax > xmin and ymax > ymin"
                                % (p['xmin'], p['xmax'], p['ymin'], p['ymax']))
    p['max_map_size'] = params.positive(get_param, '~max_map_size', 100.0)
    if max(p['xmax'] - p['xmin'], p['ymax'] - p['ymin']) > p['max_map_size']:
        raise params.ParamError("parameter ~max_map_size=%g: expected at least the initial "
                                "extent (%g x %g m)" % (p['max_map_size'], p['xmax'] - p['xmin'],
                                                        p['ymax'] - p['ymin']))
    if (p['max_map_size'] / p['delta']) ** 2 > 4.0e7:
        raise params.ParamError("parameters ~max_map_size=%g, ~delta=%g: expected at most "
                                "4e7 cells (max_map_size / delta <= 6324)"
                                % (p['max_map_size'], p['delta']))
    p['occ_thresh'] = params.checked(get_param, '~occ_thresh', 0.25, minimum=0.0, maximum=0.99)
    # ranges (0 = from the first scan, as slam_gmapping)
    p['maxRange'] = params.checked(get_param, '~maxRange', 0.0, minimum=0.0)
    p['maxUrange'] = params.checked(get_param, '~maxUrange', 0.0, minimum=0.0)
    # update policy
    p['linearUpdate'] = params.checked(get_param, '~linearUpdate', 0.2, minimum=0.0)
    p['angularUpdate'] = params.checked(get_param, '~angularUpdate', 0.1, minimum=0.0)
    p['temporalUpdate'] = params.checked(get_param, '~temporalUpdate', -1.0)
    particles = get_param('~particles', 1)
    if isinstance(particles, bool) or not isinstance(particles, int) or particles != 1:
        raise params.ParamError("parameter ~particles=%r: expected 1 (this node keeps a single "
                                "scan-matched hypothesis, no particle filter)" % (particles,))
    p['particles'] = 1
    # scan matcher
    p['scan_matching'] = params.checked(get_param, '~scan_matching', True, bool)
    p['sigma'] = params.positive(get_param, '~sigma', 0.05)
    p['lstep'] = params.positive(get_param, '~lstep', 0.05)
    p['astep'] = params.positive(get_param, '~astep', 0.05)
    p['iterations'] = params.checked(get_param, '~iterations', 5, int, minimum=0, maximum=20)
    p['coarse_levels'] = params.checked(get_param, '~coarse_levels', 1, int, minimum=0,
                                        maximum=5)
    p['search_linear'] = params.checked(get_param, '~search_linear', 0.2, minimum=0.0,
                                        maximum=2.0)
    p['search_angular'] = params.checked(get_param, '~search_angular', 0.1, minimum=0.0,
                                         maximum=1.0)
    p['lskip'] = params.checked(get_param, '~lskip', 0, int, minimum=0)
    p['minimumScore'] = params.checked(get_param, '~minimumScore', 0.3, minimum=0.0,
                                       maximum=1.0)
    p['max_correction_linear'] = params.positive(get_param, '~max_correction_linear', 0.5)
    p['max_correction_angular'] = params.positive(get_param, '~max_correction_angular', 0.6)
    return p


def build_mapper(cfg, range_max):
    """The rospy-free core for the checked parameters ``cfg`` (see read_params) and the
    laser's range_max [m] (for the maxRange / maxUrange defaults): a Mapper with its
    OccupancyGrid and, if ``scan_matching``, its ScanMatcher."""
    grid = Grid(cfg['delta'], cfg['xmin'], cfg['ymin'], cfg['xmax'], cfg['ymax'],
                cfg['occ_thresh'], max_size=cfg['max_map_size'])
    matcher = None
    if cfg['scan_matching']:
        matcher = ScanMatcher(
            sigma=cfg['sigma'], lstep=cfg['lstep'], astep=cfg['astep'],
            iterations=cfg['iterations'], coarse_levels=cfg['coarse_levels'],
            minimum_score=cfg['minimumScore'], max_correction_linear=cfg['max_correction_linear'],
            max_correction_angular=cfg['max_correction_angular'], lskip=cfg['lskip'],
            search_linear=cfg['search_linear'], search_angular=cfg['search_angular'])
    max_range = cfg['maxRange'] or max(range_max - 0.01, 0.01)
    max_urange = cfg['maxUrange'] or max_range
    return Mapper(grid, matcher, cfg['linearUpdate'], cfg['angularUpdate'],
                  cfg['temporalUpdate'], max_range, max_urange)


def yaw_of(q):
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _rotation_matrix(q):
    x, y, z, w = q.x, q.y, q.z, q.w
    n = x * x + y * y + z * z + w * w
    s = 2.0 / n if n > 0 else 0.0
    return np.array([
        [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
        [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
        [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)]])


def laser_geometry(transform, angle_min, angle_increment, count):
    """(origin (2,), dirs (count x 2)) of the beams in the base frame, from the tf
    base -> laser (geometry_msgs/Transform). Raises ValueError if not planar."""
    rot = _rotation_matrix(transform.rotation)
    if abs(abs(rot[2, 2]) - 1.0) > PLANAR_TOLERANCE:
        raise ValueError("the laser is not mounted planar (its z axis in the base frame is "
                         "(%.3f, %.3f, %.3f); it must be +-z)" % tuple(rot[:, 2]))
    angles = angle_min + angle_increment * np.arange(count)
    local = np.column_stack((np.cos(angles), np.sin(angles), np.zeros(count)))
    dirs = (local @ rot.T)[:, :2]
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    t = transform.translation
    return np.array([t.x, t.y]), dirs


class SlamGmapping(object):
    """slam_gmapping's interface over a single-hypothesis scan-matching mapper.

    Private parameters (defaults; the same list, with units and reasons, in
    config/mapping.yaml):

    - frames ``~base_frame`` robot_footprint, ``~odom_frame`` odom, ``~map_frame`` map;
    - ``~transform_publish_period`` [s] 0.05 (0 = no tf), ``~map_update_interval`` [s]
      2.0, ``~tf_timeout`` [s] 0.5 (wait for the odometry tf at a scan's stamp),
      ``~warn_period`` [s] 5.0;
    - map: ``~delta`` [m] 0.05, ``~xmin`` ``~ymin`` ``~xmax`` ``~ymax`` [m] -12/-12/12/12
      (initial extent; the map grows as gmapping's), ``~max_map_size`` [m] 100,
      ``~occ_thresh`` 0.25;
    - ``~maxRange`` [m] 0 (= first scan's range_max - 0.01), ``~maxUrange`` [m] 0
      (= maxRange); beam rules in grid.py;
    - updates: ``~linearUpdate`` [m] 0.2, ``~angularUpdate`` [rad] 0.1,
      ``~temporalUpdate`` [s] -1 (off); ``~particles`` 1 (only 1 is accepted);
    - matcher: ``~scan_matching`` true, ``~sigma`` [m] 0.05, ``~lstep`` [m] 0.05,
      ``~astep`` [rad] 0.05, ``~iterations`` 5, ``~coarse_levels`` 1, ``~lskip`` 0,
      ``~search_linear`` [m] 0.2, ``~search_angular`` [rad] 0.1,
      ``~minimumScore`` 0.3, ``~max_correction_linear`` [m] 0.5,
      ``~max_correction_angular`` [rad] 0.6.
    """

    def __init__(self, get_param=None):
        cfg = read_params(get_param or rospy.get_param)
        self.cfg = cfg
        self.mapper = None            # made on the first scan (ranges come from it)
        self.grid = None
        self.warn_period = cfg['warn_period']
        self._lock = threading.Lock()  # correction, map message, reset
        self._correction = (0.0, 0.0, 0.0)
        self._map_msg = None
        self._last_map_stamp = None
        self._last_scan_stamp = None
        self._published_version = None
        self._laser = {}               # (frame, n, angle_min, increment) -> (origin, dirs)
        self._laser_tf = {}            # laser frame -> geometry_msgs/Transform (base -> laser)
        self._tf_timeout = rospy.Duration.from_sec(cfg['tf_timeout'])

        self.tf_buffer = tf2_ros.Buffer(cache_time=rospy.Duration(30.0))
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
        self.tf_broadcaster = tf2_ros.TransformBroadcaster()
        self.map_pub = rospy.Publisher('map', OccupancyGrid, queue_size=1, latch=True)
        self.meta_pub = rospy.Publisher('map_metadata', MapMetaData, queue_size=1, latch=True)
        self.entropy_pub = rospy.Publisher('~entropy', Float64, queue_size=1)
        self.service = rospy.Service('dynamic_map', GetMap, self._on_dynamic_map)
        self.scan_sub = rospy.Subscriber('scan', LaserScan, self._on_scan, queue_size=1,
                                         buff_size=2 ** 20)
        self._tf_thread = None
        if cfg['transform_publish_period'] > 0:
            self._tf_thread = threading.Thread(target=self._publish_loop, name='map_to_odom',
                                               daemon=True)
            self._tf_thread.start()
        rospy.loginfo("slam_gmapping: %s -> %s -> laser, map frame %s; %.3f m cells, scan "
                      "matching %s", cfg['odom_frame'], cfg['base_frame'], cfg['map_frame'],
                      cfg['delta'], "on" if cfg['scan_matching'] else "off")

    # -- tf map -> odom ----------------------------------------------------------------
    def correction(self):
        with self._lock:
            return self._correction

    def _transform_msg(self, stamp):
        x, y, th = self.correction()
        msg = TransformStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = self.cfg['map_frame']
        msg.child_frame_id = self.cfg['odom_frame']
        msg.transform.translation.x = x
        msg.transform.translation.y = y
        msg.transform.rotation.z = math.sin(0.5 * th)
        msg.transform.rotation.w = math.cos(0.5 * th)
        return msg

    def _publish_loop(self):
        period = self.cfg['transform_publish_period']
        delay = rospy.Duration.from_sec(period)
        rate = rospy.Rate(1.0 / period)
        last = None
        while not rospy.is_shutdown():
            try:
                now = rospy.Time.now()
                if last is not None and now < last:
                    last = None                      # simulated time jumped back
                if last is None or now > last:       # one transform per stamp (tf2 drops repeats)
                    self.tf_broadcaster.sendTransform(self._transform_msg(now + delay))
                    last = now
                rate.sleep()
            except rospy.ROSTimeMovedBackwardsException:
                rate = rospy.Rate(1.0 / period)
                last = None
            except rospy.ROSInterruptException:
                break

    # -- map ---------------------------------------------------------------------------
    def _on_dynamic_map(self, _request):
        with self._lock:
            msg = self._map_msg
        if msg is None:
            raise rospy.ServiceException("no map yet (no scan processed)")
        return GetMapResponse(map=msg)

    def build_map_msg(self, stamp):
        """nav_msgs/OccupancyGrid of the current grid, stamped ``stamp``."""
        g = self.grid
        msg = OccupancyGrid()
        msg.header.stamp = stamp
        msg.header.frame_id = self.cfg['map_frame']
        info = msg.info
        info.map_load_time = stamp
        info.resolution = g.resolution
        info.width, info.height = g.width, g.height
        info.origin.position.x, info.origin.position.y = g.origin_x, g.origin_y
        info.origin.orientation.w = 1.0
        msg.data = array.array('b', g.occupancy().tobytes())
        return msg

    def publish_map(self, stamp):
        version = self.grid.version
        msg = self.build_map_msg(stamp)
        self._published_version = version
        with self._lock:
            self._map_msg = msg
            self._last_map_stamp = stamp
        self.map_pub.publish(msg)
        self.meta_pub.publish(msg.info)

    # -- scans -------------------------------------------------------------------------
    def reset(self, reason):
        """Clear map, correction and tf buffer (simulated time jumped back)."""
        with self._lock:
            self._correction = (0.0, 0.0, 0.0)
            self._map_msg = None
            self._last_map_stamp = None
            self._last_scan_stamp = None
            self._published_version = None
            if self.mapper is not None:
                self.mapper.reset()
        self.tf_buffer.clear()
        rospy.loginfo("slam_gmapping: %s: map cleared, map -> %s back to identity", reason,
                      self.cfg['odom_frame'])

    def _geometry(self, scan):
        frame = scan.header.frame_id
        key = (frame, len(scan.ranges), scan.angle_min, scan.angle_increment)
        if key in self._laser:
            return self._laser[key]
        if frame not in self._laser_tf:
            tf = self.tf_buffer.lookup_transform(self.cfg['base_frame'], frame, rospy.Time(0),
                                                 rospy.Duration(max(self.cfg['tf_timeout'], 1.0)))
            self._laser_tf[frame] = tf.transform
        geometry = laser_geometry(self._laser_tf[frame], scan.angle_min, scan.angle_increment,
                                  len(scan.ranges))
        self._laser[key] = geometry
        t = self._laser_tf[frame].translation
        rospy.loginfo("slam_gmapping: laser %s at (%.3f, %.3f, %.3f) in %s, %d beams",
                      frame, t.x, t.y, t.z, self.cfg['base_frame'], len(scan.ranges))
        return geometry

    def _make_mapper(self, scan):
        self.mapper = build_mapper(self.cfg, scan.range_max)
        self.grid = self.mapper.grid
        rospy.loginfo("slam_gmapping: maxRange %.2f m, maxUrange %.2f m",
                      self.mapper.max_range, self.mapper.max_urange)

    def _on_scan(self, scan):
        stamp = scan.header.stamp
        if self._last_scan_stamp is not None and stamp < self._last_scan_stamp:
            self.reset("simulated time moved backwards (%.3f s -> %.3f s)"
                       % (self._last_scan_stamp.to_sec(), stamp.to_sec()))
        self._last_scan_stamp = stamp
        try:
            origin, dirs = self._geometry(scan)
        except ValueError as err:
            rospy.logerr_throttle(self.warn_period, "slam_gmapping: %s" % err)
            return
        except (tf2_ros.TransformException, rospy.ROSInterruptException) as err:
            if rospy.is_shutdown():
                return
            rospy.logwarn_throttle(self.warn_period, "slam_gmapping: no tf %s -> %s yet (%s)"
                                   % (self.cfg['base_frame'], scan.header.frame_id, err))
            return
        try:
            tf = self.tf_buffer.lookup_transform(self.cfg['odom_frame'], self.cfg['base_frame'],
                                                 stamp, self._tf_timeout)
        except (tf2_ros.TransformException, rospy.ROSInterruptException) as err:
            if rospy.is_shutdown():
                return
            rospy.logwarn_throttle(self.warn_period, "slam_gmapping: failed to compute the "
                                   "odometry pose at the scan's stamp %.3f (%s)"
                                   % (stamp.to_sec(), err))
            return
        if self.mapper is None:
            self._make_mapper(scan)
        t = tf.transform
        odom_pose = (t.translation.x, t.translation.y, yaw_of(t.rotation))
        ranges = np.asarray(scan.ranges, dtype=np.float64)
        update = self.mapper.add_scan(stamp.to_sec(), odom_pose, ranges, scan.range_min,
                                      scan.range_max, origin, dirs)
        if update.processed:
            with self._lock:
                self._correction = self.mapper.correction
            match = update.match
            if match is not None and not match.accepted:
                rospy.logwarn_throttle(self.warn_period, "slam_gmapping: scan matching failed, "
                                       "using odometry (%s)" % match.reason)
            if match is not None and match.accepted and math.isfinite(update.entropy):
                self.entropy_pub.publish(Float64(update.entropy))
        # a new map every map_update_interval while it changes (also once the robot has
        # stopped, so the last scans reach /map before a map_saver run)
        with self._lock:
            last_map = self._last_map_stamp
        if self.grid.version != self._published_version and (
                last_map is None
                or (stamp - last_map).to_sec() >= self.cfg['map_update_interval']):
            self.publish_map(stamp)

    def shutdown_summary(self):
        m = self.mapper
        if m is None or not m.processed:
            return "slam_gmapping: no scan processed"
        return ("slam_gmapping: %d scans processed, %d matched, mean update %.1f ms (CPU)"
                % (m.processed, m.matched, 1000.0 * m.cpu_time / m.processed))


def _main():
    rospy.init_node(PROG)
    node = SlamGmapping()
    rospy.on_shutdown(lambda: rospy.loginfo(node.shutdown_summary()))
    rospy.spin()
    return 0


def main():
    """Entry point of nodes/slam_gmapping: bad parameters -> one line on stderr, exit 2."""
    run_main(_main, PROG)
