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

Input refused as missing data (issue 15, :mod:`apf_explorer.inputcheck`): a scan with
inconsistent header fields or fewer than ``~min_valid_fraction`` non-NaN ranges (REP 117:
+-inf are readings, NaN is none), and a non-finite odometry pose at a scan's stamp;
counted (``refusals``) and warned about once per ``~warn_period``.

Simulated time jumping back (/gazebo/reset_simulation): the tf buffer is cleared, the
map is cleared and the correction returns to the identity - the odometry restarts at
its initial pose, so a new run starts with a new map (the laser mounting found on the
first scan is kept: robot_state_publisher's latched static tf is not sent again).
"""
import array
import math
import struct
import threading

import numpy as np
import rospy
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import MapMetaData, OccupancyGrid
from nav_msgs.srv import GetMap, GetMapResponse
from std_msgs.msg import Float64
from tf2_msgs.msg import TFMessage

from apf_explorer import inputcheck, params
from apf_explorer.errors import run_main
from apf_explorer.interfaces import Interface, publishes, serves, subscribes
from apf_explorer.mapping.grid import OccupancyGrid as Grid
from apf_explorer.simrate import request_rates, synchronous_publisher
from apf_explorer import rawmsg
from apf_explorer.mapping.matcher import Mapper, ScanMatcher
from apf_explorer.geometry import quaternion_yaw
from apf_explorer.paramschema import FrameId, Param, Schema
from apf_explorer.tfcache import RawTfListener, TfCache, TfLookupError

PROG = 'slam_gmapping'
PLANAR_TOLERANCE = 0.001    # |laser z . base z| must be 1 within this (as slam_gmapping)
TF_CACHE_TIME = 30.0        # [s] history of every dynamic tf edge (the tf2 buffer's was 30 s)



#: the initial extent's bounds [m]
_EXTENT = dict(minimum=-1e4, maximum=1e4)

SCHEMA = Schema('slam_gmapping', 'config/mapping.yaml', [
    Param('base_frame', 'robot_footprint', FrameId, '',
          "the robot's base frame (the odometry's child frame)"),
    Param('odom_frame', 'odom', FrameId, '', "the odometry frame"),
    Param('map_frame', 'map', FrameId, '', "the frame the map is in; tf map -> odom is ours"),
    Param('transform_publish_period', 0.05, float, 's', "tf map -> odom period, stamped one "
          "period ahead (0 = off)", minimum=0.0),
    Param('map_update_interval', 2.0, float, 's sim', "between /map publications", above=0),
    Param('tf_timeout', 0.5, float, 's sim', "wait for tf odom -> base at a scan's stamp",
          minimum=0.0),
    Param('tf_rate', 40.0, float, 'Hz sim', "/tf as this node asks the odometry for it "
          "(apf_explorer.simrate.request_rates; 0 = all 200 Hz)", minimum=0.0),
    Param('warn_period', 5.0, float, 's', "throttle of repeated warnings", above=0),
    Param('min_valid_fraction', 0.5, float, '-', "a scan with fewer non-NaN ranges than "
          "this is missing data", minimum=0.0, maximum=1.0),
    Param('delta', 0.05, float, 'm', "cell size", minimum=0.005, maximum=1.0),
    Param('xmin', -12.0, float, 'm', "initial extent in the map frame: lowest x", **_EXTENT),
    Param('ymin', -12.0, float, 'm', "initial extent: lowest y", **_EXTENT),
    Param('xmax', 12.0, float, 'm', "initial extent: highest x", **_EXTENT),
    Param('ymax', 12.0, float, 'm', "initial extent: highest y", **_EXTENT),
    Param('max_map_size', 100.0, float, 'm', "the map never grows wider or taller than "
          "this", above=0),
    Param('occ_thresh', 0.25, float, '-', "a cell with hits / (hits + misses) above this is "
          "occupied", minimum=0.0, maximum=0.99),
    Param('maxRange', 0.0, float, 'm', "readings above it count as \"no return\"; 0 = first "
          "scan's range_max - 0.01 (gmapping's default)", minimum=0.0),
    Param('maxUrange', 20.0, float, 'm', "beams are used up to here: longer ones clear cells "
          "up to it and mark nothing; 0 = maxRange", minimum=0.0),
    Param('linearUpdate', 1.0, float, 'm', "travelled since the last processed scan",
          minimum=0.0),
    Param('angularUpdate', 0.5, float, 'rad', "turned since the last processed scan",
          minimum=0.0),
    Param('temporalUpdate', -1.0, float, 's', "time since the last processed scan; "
          "negative = off (gmapping)"),
    Param('particles', 1, int, '-', "one scan-matched hypothesis; no particle filter (only 1 "
          "accepted)", choices=(1,)),
    Param('scan_matching', True, bool, '', "false = map from odometry alone"),
    Param('sigma', 0.05, float, 'm', "end-point error of the score exp(-d^2 / (2 sigma^2))",
          above=0),
    Param('lstep', 0.05, float, 'm', "first translation step of the hill climbing", above=0),
    Param('astep', 0.05, float, 'rad', "first rotation step", above=0),
    Param('iterations', 5, int, '-', "step halvings before the climb stops", minimum=0,
          maximum=20),
    Param('coarse_levels', 1, int, '-', "coarser climbs first, sigma and steps doubled per "
          "level", minimum=0, maximum=5),
    Param('search_linear', 0.2, float, 'm', "half width of the correlative search around "
          "the prediction before the climb (0 = climb from the prediction, as gmapping)",
          minimum=0.0, maximum=2.0),
    Param('search_angular', 0.1, float, 'rad', "half width of the search in heading",
          minimum=0.0, maximum=1.0),
    Param('lskip', 1, int, '-', "use every (lskip + 1)-th beam in the matcher", minimum=0),
    Param('minimumScore', 0.3, float, '-', "mean per-beam score (0 .. 1) below which the "
          "match is refused and the odometry pose used", minimum=0.0, maximum=1.0),
    Param('max_correction_linear', 0.5, float, 'm', "a match this far from the odometry "
          "prediction is refused", above=0),
    Param('max_correction_angular', 0.6, float, 'rad', "same for the heading", above=0),
], doc="Occupancy grid and map -> odom from scans and odometry, slam_gmapping's interface, "
       "report chapter 7 (`apf_explorer.mapping.node`).")


def read_params(get_param):
    """Read and check every private parameter (:data:`SCHEMA`) with
    ``get_param(name, default)``.

    Returns a dict keyed by the names without '~'; raises ParamError (one line naming
    the parameter and what is accepted). Needs no ROS master with a plain function.
    """
    p = SCHEMA.read(get_param)
    if len({p['base_frame'], p['odom_frame'], p['map_frame']}) != 3:
        raise params.ParamError("parameters ~base_frame, ~odom_frame, ~map_frame (%r, %r, %r): "
                                "expected three different frames"
                                % (p['base_frame'], p['odom_frame'], p['map_frame']))
    if not (p['xmax'] > p['xmin'] and p['ymax'] > p['ymin']):
        raise params.ParamError("parameters ~xmin/~xmax/~ymin/~ymax (%g, %g, %g, %g): expected "
                                "xmax > xmin and ymax > ymin"
                                % (p['xmin'], p['xmax'], p['ymin'], p['ymax']))
    if max(p['xmax'] - p['xmin'], p['ymax'] - p['ymin']) > p['max_map_size']:
        raise params.ParamError("parameter ~max_map_size=%g: expected at least the initial "
                                "extent (%g x %g m)" % (p['max_map_size'], p['xmax'] - p['xmin'],
                                                        p['ymax'] - p['ymin']))
    if (p['max_map_size'] / p['delta']) ** 2 > 4.0e7:
        raise params.ParamError("parameters ~max_map_size=%g, ~delta=%g: expected at most "
                                "4e7 cells (max_map_size / delta <= 6324)"
                                % (p['max_map_size'], p['delta']))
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


class RawOccupancyGrid(OccupancyGrid):
    """nav_msgs/OccupancyGrid whose ``data`` is the cells' int8 bytes, written as they
    are (genpy packs an int8[] item by item from a Python sequence). The bytes on the
    wire are OccupancyGrid's; subscribers deserialise it as usual."""

    __slots__ = ()

    def serialize(self, buff):
        data = self.data
        self.data = b""
        try:
            OccupancyGrid.serialize(self, buff)   # ends with the array's length, 0
        finally:
            self.data = data
        buff.seek(buff.tell() - 4)
        buff.write(struct.pack("<I", len(data)))
        buff.write(data)

    def as_message(self):
        """A plain OccupancyGrid of the same content (for the GetMap response, whose
        genpy code packs the map's fields itself)."""
        msg = OccupancyGrid(header=self.header, info=self.info)
        msg.data = array.array('b', self.data)
        return msg


def _rotation_matrix(q):
    x, y, z, w = q
    n = x * x + y * y + z * z + w * w
    s = 2.0 / n if n > 0 else 0.0
    return np.array([
        [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
        [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
        [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)]])


def laser_geometry(transform, angle_min, angle_increment, count):
    """(origin (2,), dirs (count x 2)) of the beams in the base frame, from the tf
    base -> laser: a geometry_msgs/Transform or ((x, y, z), (qx, qy, qz, qw)) as
    tfcache.TfCache gives. Raises ValueError if not planar."""
    if hasattr(transform, "rotation"):
        r, t = transform.rotation, transform.translation
        transform = ((t.x, t.y, t.z), (r.x, r.y, r.z, r.w))
    translation, rotation = transform
    rot = _rotation_matrix(rotation)
    if abs(abs(rot[2, 2]) - 1.0) > PLANAR_TOLERANCE:
        raise ValueError("the laser is not mounted planar (its z axis in the base frame is "
                         "(%.3f, %.3f, %.3f); it must be +-z)" % tuple(rot[:, 2]))
    angles = angle_min + angle_increment * np.arange(count)
    local = np.column_stack((np.cos(angles), np.sin(angles), np.zeros(count)))
    dirs = (local @ rot.T)[:, :2]
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    return np.array(translation[:2], dtype=np.float64), dirs


_TF_IN = "`{odom_frame:v}` -> `{base_frame:v}` at each scan's stamp, the laser's mounting (read raw)"
INTERFACE = Interface('slam_gmapping', [
    subscribes('scan', 'sensor_msgs/LaserScan', "the lidar (only the processed scans are "
               "read whole)"),
    subscribes('/tf', 'tf2_msgs/TFMessage', _TF_IN + "; asks the odometry for {tf_rate}"),
    subscribes('/tf_static', 'tf2_msgs/TFMessage', _TF_IN),
    publishes('/tf', 'tf2_msgs/TFMessage', "`{map_frame:v}` -> `{odom_frame:v}`, the "
              "scan matching's correction, stamped one period ahead",
              rate='every {transform_publish_period}'),
    publishes('map', 'nav_msgs/OccupancyGrid', "the occupancy grid (latched)",
              rate='every {map_update_interval} while it changes'),
    publishes('map_metadata', 'nav_msgs/MapMetaData', "its size, resolution and origin "
              "(latched)", rate='with each map'),
    publishes('~entropy', 'std_msgs/Float64', "the Gaussian entropy of the matched pose "
              "(gmapping's `~entropy`; mapping/matcher.py)", rate='every matched scan'),
    serves('dynamic_map', 'nav_msgs/GetMap', "the last published map (slam_gmapping's "
           "service)"),
])


@SCHEMA.document
class SlamGmapping(object):
    """slam_gmapping's interface over a single-hypothesis scan-matching mapper (the
    beam rules in grid.py, the matcher in matcher.py)."""

    def __init__(self, get_param=None):
        cfg = read_params(get_param or rospy.get_param)
        self.cfg = cfg
        self.mapper = None            # made on the first scan (ranges come from it)
        self.grid = None
        self.warn_period = cfg['warn_period']
        self._lock = threading.Lock()  # correction, map message, reset
        self.refusals = inputcheck.Refusals()   # refused scans and poses, counted
        self._correction = (0.0, 0.0, 0.0)
        self._map_msg = None
        self._last_map_stamp = None
        self._last_scan_stamp = None
        self._published_version = None
        self._laser = {}               # (frame, n, angle_min, increment) -> (origin, dirs)
        self._laser_tf = {}            # laser frame -> (translation, rotation) base -> laser

        self._tf_tick = threading.Event()
        self._tf_next = None            # [s sim] when the next map -> odom is due
        # tf as a consumer: /tf and /tf_static read raw into a small buffer (tfcache.py)
        self.tf_cache = TfCache(cache_time=TF_CACHE_TIME)
        if cfg['tf_rate'] > 0:        # the odometry's 200 Hz tf at the scans' rate
            request_rates({'/tf': cfg['tf_rate']})
        self.tf_listener = RawTfListener(self.tf_cache, 'slam_gmapping', self._tf_due,
                                         self.warn_period)
        # map -> odom on /tf from the publishing thread (simrate.synchronous_publisher, as
        # the odometry's tf): a subscriber that asked for fewer (the navigation: 5 Hz, it
        # reads map -> odom with each map) gets that rate; tf2_ros's broadcaster would
        # hand every message to a thread per subscriber and send all of them
        self._tf_pub = synchronous_publisher('/tf', TFMessage)
        self.map_pub = rospy.Publisher('map', OccupancyGrid, queue_size=1, latch=True)
        self.meta_pub = rospy.Publisher('map_metadata', MapMetaData, queue_size=1, latch=True)
        self.entropy_pub = rospy.Publisher('~entropy', Float64, queue_size=1)
        self.service = rospy.Service('dynamic_map', GetMap, self._on_dynamic_map)
        # raw: most scans are not processed, so only their header is ever read
        self.scan_sub = rospy.Subscriber('scan', rospy.AnyMsg, self._on_scan_raw, queue_size=1,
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
        """tf map -> odom every transform_publish_period [s sim], stamped one period ahead.

        The thread sleeps on an event that the /tf and scan callbacks set once simulated
        time reaches the next publication (they run anyway), with a wall-clock timeout
        of one period in case no message arrives; a rospy.Rate on simulated time would
        wake it on every /clock message instead."""
        period = self.cfg['transform_publish_period']
        delay = rospy.Duration.from_sec(period)
        last = None
        while not rospy.is_shutdown():
            self._tf_tick.wait(period)
            self._tf_tick.clear()
            try:
                now = rospy.Time.now()
            except rospy.ROSInterruptException:
                break
            if last is not None and now < last:
                last = None                      # simulated time jumped back
            if last is None or (now - last).to_sec() >= period - 1e-9:
                tf = self._transform_msg(now + delay)
                self._tf_pub.publish(TFMessage(transforms=[tf]))
                last = now
                self._tf_next = now.to_sec() + period
            elif self._tf_next is None:
                self._tf_next = last.to_sec() + period

    def _tf_due(self):
        """Wake the map -> odom thread if its next publication is due (from callbacks)."""
        due = self._tf_next
        if due is not None and rospy.get_time() >= due:
            self._tf_next = None
            self._tf_tick.set()

    # -- map ---------------------------------------------------------------------------
    def _on_dynamic_map(self, _request):
        with self._lock:
            msg = self._map_msg
        if msg is None:
            raise rospy.ServiceException("no map yet (no scan processed)")
        return GetMapResponse(map=msg.as_message())

    def build_map_msg(self, stamp):
        """nav_msgs/OccupancyGrid of the current grid, stamped ``stamp``."""
        g = self.grid
        msg = RawOccupancyGrid()
        msg.header.stamp = stamp
        msg.header.frame_id = self.cfg['map_frame']
        info = msg.info
        info.map_load_time = stamp
        info.resolution = g.resolution
        info.width, info.height = g.width, g.height
        info.origin.position.x, info.origin.position.y = g.origin_x, g.origin_y
        info.origin.orientation.w = 1.0
        msg.data = g.occupancy().tobytes()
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
        """Clear map, correction and tf history (simulated time jumped back)."""
        with self._lock:
            self._correction = (0.0, 0.0, 0.0)
            self._map_msg = None
            self._last_map_stamp = None
            self._last_scan_stamp = None
            self._published_version = None
            if self.mapper is not None:
                self.mapper.reset()
        self.tf_cache.clear()
        rospy.loginfo("slam_gmapping: %s: map cleared, map -> %s back to identity", reason,
                      self.cfg['odom_frame'])

    def _geometry(self, scan):
        """(origin, dirs) of the beams of ``scan`` (rawmsg.LaserScanFields) in the base
        frame; the laser's tf is looked up once per frame."""
        frame = scan.frame_id.lstrip("/")
        key = (frame, len(scan.ranges), scan.angle_min, scan.angle_increment)
        if key in self._laser:
            return self._laser[key]
        if frame not in self._laser_tf:
            self._laser_tf[frame] = self.tf_cache.wait_lookup(
                self.cfg['base_frame'], frame, None, max(self.cfg['tf_timeout'], 1.0),
                clock=rospy.get_time, is_shutdown=rospy.is_shutdown)
        geometry = laser_geometry(self._laser_tf[frame], scan.angle_min, scan.angle_increment,
                                  len(scan.ranges))
        self._laser[key] = geometry
        t = self._laser_tf[frame][0]
        rospy.loginfo("slam_gmapping: laser %s at (%.3f, %.3f, %.3f) in %s, %d beams",
                      frame, t[0], t[1], t[2], self.cfg['base_frame'], len(scan.ranges))
        return geometry

    def _make_mapper(self, scan):
        self.mapper = build_mapper(self.cfg, scan.range_max)
        self.grid = self.mapper.grid
        rospy.loginfo("slam_gmapping: maxRange %.2f m, maxUrange %.2f m",
                      self.mapper.max_range, self.mapper.max_urange)

    def odom_pose_at(self, stamp_ns):
        """(x, y, yaw) of the base in the odometry frame at stamp_ns [ns], waiting up to
        ~tf_timeout [s sim] for it. Raises tfcache.TfLookupError."""
        translation, rotation = self.tf_cache.wait_lookup(
            self.cfg['odom_frame'], self.cfg['base_frame'], stamp_ns, self.cfg['tf_timeout'],
            clock=rospy.get_time, is_shutdown=rospy.is_shutdown)
        return translation[0], translation[1], quaternion_yaw(rotation)

    def _on_scan_raw(self, msg):
        try:
            self.on_scan_bytes(msg._buff)
        except rawmsg.RawMessageError as err:
            self._refuse('scan', "malformed: %s" % err)

    def _refuse(self, name, problem):
        """A scan (or the pose for it) refused: counted, a warning once per warn_period."""
        line = self.refusals.refuse(name, problem)
        rospy.logwarn_throttle(self.warn_period, "slam_gmapping: " + line)

    def _scan_problem(self, scan):
        return inputcheck.scan_problem(scan.ranges, scan.angle_min, scan.angle_increment,
                                       scan.range_min, scan.range_max,
                                       self.cfg['min_valid_fraction'])

    def on_scan_bytes(self, buf):
        """One serialised sensor_msgs/LaserScan: its header is read, the odometry pose
        at its stamp looked up; the ranges are read only if the mapper processes it."""
        secs, nsecs, _, _ = rawmsg.read_header(buf)
        stamp = rospy.Time(secs, nsecs)
        if self._last_scan_stamp is not None and stamp < self._last_scan_stamp:
            self.reset("simulated time moved backwards (%.3f s -> %.3f s)"
                       % (self._last_scan_stamp.to_sec(), stamp.to_sec()))
        self._last_scan_stamp = stamp
        try:
            odom_pose = self.odom_pose_at(secs * 1000000000 + nsecs)
        except TfLookupError as err:
            if rospy.is_shutdown():
                return
            rospy.logwarn_throttle(self.warn_period, "slam_gmapping: failed to compute the "
                                   "odometry pose at the scan's stamp %.3f (%s)"
                                   % (stamp.to_sec(), err))
            return
        if not all(math.isfinite(v) for v in odom_pose):
            self._refuse('odometry pose (tf)', "non-finite pose %r at the scan's stamp"
                         % (tuple(odom_pose),))
            return
        scan = None
        if self.mapper is None:
            scan = rawmsg.read_scan(buf)
            problem = self._scan_problem(scan)
            if problem is not None:
                self._refuse('scan', problem)
                return
            self._make_mapper(scan)
        t_scan = stamp.to_sec()
        if self.mapper.due(t_scan, odom_pose):
            if scan is None:
                scan = rawmsg.read_scan(buf)
                problem = self._scan_problem(scan)
                if problem is not None:      # missing data: the next scan is due instead
                    self._refuse('scan', problem)
                    scan = None
            if scan is not None:
                self._process(scan, t_scan, odom_pose)
        self._maybe_publish_map(stamp)

    def _process(self, scan, t_scan, odom_pose):
        try:
            origin, dirs = self._geometry(scan)
        except ValueError as err:
            rospy.logerr_throttle(self.warn_period, "slam_gmapping: %s" % err)
            return
        except TfLookupError as err:
            if rospy.is_shutdown():
                return
            rospy.logwarn_throttle(self.warn_period, "slam_gmapping: no tf %s -> %s yet (%s)"
                                   % (self.cfg['base_frame'], scan.frame_id, err))
            return
        update = self.mapper.process(t_scan, odom_pose, scan.ranges, scan.range_min,
                                     scan.range_max, origin, dirs)
        with self._lock:
            self._correction = self.mapper.correction
        match = update.match
        if match is not None and not match.accepted:
            rospy.logwarn_throttle(self.warn_period, "slam_gmapping: scan matching failed, "
                                   "using odometry (%s)" % match.reason)
        if match is not None and match.accepted and math.isfinite(update.entropy):
            self.entropy_pub.publish(Float64(update.entropy))

    def _maybe_publish_map(self, stamp):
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
    from apf_explorer import rosguard
    rosguard.install()      # before init_node: see apf_explorer.rosguard
    rospy.init_node(PROG)
    node = SlamGmapping()
    rospy.on_shutdown(lambda: rospy.loginfo(node.shutdown_summary()))
    rospy.spin()
    return 0


def main():
    """Entry point of nodes/slam_gmapping: bad parameters -> one line on stderr, exit 2."""
    run_main(_main, PROG)
