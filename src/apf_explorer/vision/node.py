"""The ``aruco_marker_publisher`` node: aruco_ros's ``marker_publisher`` on OpenCV.

Technical report chapter 5: the robot learns which room it found from the id of the
ArUco marker its camera sees. Debian ships no aruco_ros, so this node keeps its interface
(node name, private topics, ``markers_list`` semantics) on top of
:mod:`apf_explorer.vision.detector` (OpenCV's ArucoDetector and solvePnP IPPE_SQUARE),
which holds all the logic; this module only does ROS I/O, parameters and tf2.

Topics (relative names; launch/aruco.launch remaps ``image`` and ``camera_info`` from
/camera/rgb/image_raw and /camera/rgb/camera_info, as the original did):

- subscribes ``image`` (sensor_msgs/Image, queue 1: rgb8, bgr8, rgba8, bgra8, mono8, 8UC1,
  8UC3, 8UC4, mono16, 16UC1), ``camera_info`` (sensor_msgs/CameraInfo);
- publishes, in its private namespace, for every processed image:
  ``~markers_list`` (std_msgs/UInt32MultiArray): the ids seen, sorted, empty ``data``
  when none is seen;
  ``~markers`` (visualization_msgs/MarkerArray): per detection a TEXT_VIEW_FACING label
  'ArUco <id>' (``ns`` 'aruco_label', 0.3 m in front of the face) then one CUBE marker,
  ``id`` = the ArUco id, ``ns`` 'aruco', ``text`` the id, ``pose`` the marker centre (OpenCV
  marker axes: x right, y up, z out of the printed face) in the camera frame or in
  ``~reference_frame``, scale = marker_size x marker_size x 1 mm, header stamp = the
  image's; only when at least one marker with a pose is seen (aruco_ros sends its own
  aruco_msgs/MarkerArray, which Debian lacks; this type keeps id and pose together and
  shows in rviz);
  ``~result`` (rgb8): the image with outlines, ids and axes, only built while subscribed;
  ``~debug`` (mono8): the first adaptive-threshold image, only built while subscribed;
- publishes ``~processed`` (std_msgs/Header, not in aruco_ros): the header of every image
  received, once its results are out (also for an image skipped or not searched): the
  simulator's per-frame lockstep waits for it (sim ``lockstep_frame_topics``), so the
  node is handed every frame however loaded the machine is.

Like aruco_ros, an image is not processed at all while no output has a subscriber.
"""
import threading
import time

import numpy as np
import rospy
import tf2_ros
from geometry_msgs.msg import Vector3
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import ColorRGBA, Header, UInt32MultiArray
from visualization_msgs.msg import Marker, MarkerArray

from apf_explorer import params
from apf_explorer.errors import run_main
from apf_explorer.interfaces import Interface, publishes, subscribes
from apf_explorer.paramschema import OptionalFrameId, Param, Schema
from apf_explorer.simrate import synchronous_publisher
from apf_explorer.vision.detector import (DEFAULT_DICTIONARY, DETECTOR_PARAMS,
                                          DetectorConfigError, ImageError, Intrinsics,
                                          MarkerDetector, UnsupportedEncoding, compose, decode_image, dictionary_names,
                                          encode_image, set_opencv_threads)

PROG = 'aruco_marker_publisher'


SCHEMA = Schema('aruco_marker_publisher', 'config/aruco.yaml', [
    Param('dictionary', DEFAULT_DICTIONARY, str, '', "OpenCV predefined dictionary (any "
          "name of cv2.aruco's DICT_*)"),
    Param('marker_size', 0.09, float, 'm', "printed side, black border included", above=0),
    Param('image_is_rectified', True, bool, '', "true: intrinsics from camera_info P, no "
          "distortion (else K and D)"),
    Param('camera_frame', '', OptionalFrameId, '', "frame of the poses; \"\" = the image's "
          "header.frame_id"),
    Param('reference_frame', '', OptionalFrameId, '', "\"\" = poses in the camera frame; "
          "else transformed with tf2 (a frame whose transform is not available gets no "
          "~markers message)"),
    Param('transform_timeout', 0.1, float, 's', "simulated; wait this long for the tf at "
          "the image stamp", minimum=0.0, maximum=10.0),
    Param('marker_lifetime', 0.5, float, 's', "lifetime of the ~markers rviz markers (0 = "
          "forever)", minimum=0.0),
    Param('warn_period', 5.0, float, 's', "throttle period of repeated warnings (wall-clock "
          "while waiting for camera_info, simulated otherwise)", above=0),
    Param('stats_period', 60.0, float, 's', "simulated; period of the latency / CPU log "
          "line (0 = at exit only)", minimum=0.0),
    Param('opencv_threads', 1, int, '-', "threads of OpenCV's parallel loops "
          "(cv2.setNumThreads; 0 = one per core)", minimum=0, maximum=64),
] + [p.grouped('detector') for p in DETECTOR_PARAMS],
    doc="ArUco marker publisher, aruco_ros's interface, report chapter 5 "
        "(`apf_explorer.vision.node`); the detector settings are cv2.aruco's "
        "DetectorParameters (`apf_explorer.vision.detector.DETECTOR_PARAMS`).")


def read_params(get_param):
    """Read and check every private parameter (:data:`SCHEMA`) with
    ``get_param(name, default)``.

    Returns (node settings dict, detector settings dict), keys without '~'. Raises
    apf_explorer.params.ParamError (a UserError) with one line naming the culprit. Needs
    no ROS master when ``get_param`` is a plain function.
    """
    values = SCHEMA.read(get_param)
    params.check_value('~dictionary', values.dictionary, str, choices=dictionary_names())
    det = values.group('detector')
    return {k: v for k, v in values.items() if k not in det}, det


class Stats:
    """Per processed frame, in simulated time: latency (image stamp -> markers_list
    publication) and the part of it before the callback started (transport from the
    camera); thread CPU time of the callback. Means and maxima since the last reset."""

    def __init__(self):
        self.reset()

    def reset(self):
        self.frames = self.with_markers = 0
        self.latency_sum = self.latency_max = 0.0
        self.arrival_sum = self.arrival_max = 0.0
        self.cpu_sum = self.cpu_max = 0.0

    def add(self, latency, arrival, cpu, seen):
        self.frames += 1
        self.with_markers += bool(seen)
        self.latency_sum += latency
        self.latency_max = max(self.latency_max, latency)
        self.arrival_sum += arrival
        self.arrival_max = max(self.arrival_max, arrival)
        self.cpu_sum += cpu
        self.cpu_max = max(self.cpu_max, cpu)

    def line(self):
        n = max(self.frames, 1)
        return ("%d frames (%d with markers): latency mean %.1f ms, max %.1f ms (simulated; "
                "of which before the callback mean %.1f ms, max %.1f ms); cpu mean %.1f ms, "
                "max %.1f ms per frame"
                % (self.frames, self.with_markers, 1e3 * self.latency_sum / n,
                   1e3 * self.latency_max, 1e3 * self.arrival_sum / n, 1e3 * self.arrival_max,
                   1e3 * self.cpu_sum / n, 1e3 * self.cpu_max))


_TF = "transforms the poses to `reference_frame` (tf2_ros.TransformListener)"
INTERFACE = Interface('aruco_marker_publisher', [
    subscribes('image', 'sensor_msgs/Image', "the camera image (rgb8, bgr8, rgba8, bgra8, "
               "mono8, 8UC1, 8UC3, 8UC4, mono16, 16UC1); not processed at all while no "
               "output has a subscriber"),
    subscribes('camera_info', 'sensor_msgs/CameraInfo', "the intrinsics (P, or K and D)"),
    subscribes('/tf', 'tf2_msgs/TFMessage', _TF, when='`reference_frame` set'),
    subscribes('/tf_static', 'tf2_msgs/TFMessage', _TF, when='`reference_frame` set'),
    publishes('~markers_list', 'std_msgs/UInt32MultiArray', "the ids seen, sorted; empty "
              "when none (aruco_ros's semantics; the navigation watches it for staleness)",
              rate='every processed frame'),
    publishes('~processed', 'std_msgs/Header', "the header of every image received, once its "
              "results are out (also a skipped one): the simulator's per-frame lockstep "
              "(`lockstep_frame_topics`) waits for it", rate='every frame received'),
    publishes('~markers', 'visualization_msgs/MarkerArray', "per detection a label 'ArUco "
              "<id>' (0.3 m in front of the face) and a green cube at the marker's pose, "
              "in the camera frame or `reference_frame`", rate='frames with a marker'),
    publishes('~result', 'sensor_msgs/Image', "the image with outlines, ids and axes (rgb8); "
              "drawn only while subscribed", rate='every processed frame'),
    publishes('~debug', 'sensor_msgs/Image', "the first adaptive-threshold image (mono8); "
              "only while subscribed", rate='every processed frame'),
])


@SCHEMA.document
class ArucoMarkerPublisher(object):
    """aruco_ros-compatible ArUco marker publisher (see the module docstring for topics).

    Behaviour: until the first valid camera_info, images are still searched and
    ``~markers_list`` published (ids need no intrinsics), but there are no poses and so
    no ``~markers``; a warning naming the camera_info topic repeats every warn_period
    seconds of wall-clock time meanwhile (it does not need /clock). An image with an
    unsupported encoding or inconsistent sizes is skipped with a throttled warning. When
    simulated time jumps back (a simulator reset) the tf2 buffer is cleared. A skipped
    image gives no ``~markers_list`` (missing data: the navigation's staleness watch of
    the list sees it) and is counted (``refused``, in the shutdown summary).
    """

    def __init__(self, get_param=None):
        cfg, det = read_params(get_param or rospy.get_param)
        self.cfg = cfg
        try:
            self.detector = MarkerDetector(cfg['dictionary'], cfg['marker_size'], **det)
        except DetectorConfigError as err:
            raise params.ParamError("parameter %s" % err)
        self.warn_period = cfg['warn_period']
        self._intrinsics = None
        self._info_error = None
        self._info_key = None          # the fields of the last camera_info accepted
        self._info_lock = threading.Lock()
        self._last_stamp = None
        self._skipped_no_info = 0
        self.refused = 0               # images of a wrong encoding or size: no markers_list
        self.stats = Stats()
        self._stats_total = Stats()
        self._stats_next = None

        set_opencv_threads(cfg['opencv_threads'])
        # small messages, once a frame: written from the image callback, no queue thread
        self.pub_list = synchronous_publisher('~markers_list', UInt32MultiArray)
        self.pub_markers = synchronous_publisher('~markers', MarkerArray)
        self.pub_processed = synchronous_publisher('~processed', Header)
        self.pub_result = rospy.Publisher('~result', Image, queue_size=1)
        self.pub_debug = rospy.Publisher('~debug', Image, queue_size=1)
        self._tf_buffer = None
        if cfg['reference_frame']:
            self._tf_buffer = tf2_ros.Buffer(cache_time=rospy.Duration(10.0))
            self._tf_listener = tf2_ros.TransformListener(self._tf_buffer)
        self._info_topic = rospy.resolve_name('camera_info')
        self._image_topic = rospy.resolve_name('image')
        self.sub_info = rospy.Subscriber('camera_info', CameraInfo, self._on_info, queue_size=1)
        # buff_size above one frame, so that queue_size=1 really drops stale frames
        self.sub_image = rospy.Subscriber('image', Image, self._on_image, queue_size=1,
                                          buff_size=1 << 24, tcp_nodelay=True)
        self._stop = threading.Event()
        self._waiter = threading.Thread(target=self._wait_for_info, daemon=True)
        self._waiter.start()
        rospy.on_shutdown(self._shutdown)
        s = self.detector.settings
        rospy.loginfo("%s: %s, marker_size %.3f m, corner refinement %s, threshold windows "
                      "%d..%d step %d, min perimeter rate %.3f; image %s, camera_info %s%s",
                      PROG, cfg['dictionary'], cfg['marker_size'], s['corner_refinement'],
                      s['adaptive_thresh_win_size_min'], s['adaptive_thresh_win_size_max'],
                      s['adaptive_thresh_win_size_step'], s['min_marker_perimeter_rate'],
                      self._image_topic, self._info_topic,
                      ", poses in %s" % cfg['reference_frame'] if cfg['reference_frame'] else "")

    # -- camera_info -----------------------------------------------------------------------
    def _wait_for_info(self):
        """Wall-clock reminder while no valid camera_info has arrived (works without /clock)."""
        while not self._stop.wait(self.warn_period):
            with self._info_lock:
                if self._intrinsics is not None:
                    return
                error, skipped = self._info_error, self._skipped_no_info
            rospy.logwarn("%s: waiting for camera_info on %s%s (%d images searched without "
                          "intrinsics: ids only, no poses)", PROG, self._info_topic,
                          " (last one refused: %s)" % error if error else "", skipped)

    def _on_info(self, msg):
        # the camera repeats the same camera_info with every frame: convert only a new one
        key = (msg.width, msg.height, tuple(msg.K), tuple(msg.D), tuple(msg.P))
        if key == self._info_key:
            return
        try:
            intrinsics = Intrinsics.from_camera_info(msg.K, msg.D, msg.P, msg.width, msg.height,
                                                     self.cfg['image_is_rectified'])
        except ValueError as err:
            with self._info_lock:
                self._info_error = str(err)
            rospy.logwarn_throttle(self.warn_period, "%s: ignoring camera_info on %s: %s"
                                   % (PROG, self._info_topic, err))
            return
        self._info_key = key
        with self._info_lock:
            first = self._intrinsics is None
            self._intrinsics = intrinsics
        if first:
            rospy.loginfo("%s: camera_info received (%d x %d, fx %.1f px)", PROG,
                          intrinsics.width, intrinsics.height, intrinsics.camera_matrix[0, 0])

    # -- images ----------------------------------------------------------------------------
    def _wanted(self):
        return (self.pub_list.get_num_connections() > 0,
                self.pub_markers.get_num_connections() > 0,
                self.pub_result.get_num_connections() > 0,
                self.pub_debug.get_num_connections() > 0)

    def _on_image(self, msg):
        try:
            self._process(msg)
        finally:     # done with this frame: the simulator's lockstep may go on
            self.pub_processed.publish(msg.header)

    def _process(self, msg):
        start_cpu = time.thread_time()
        arrival = rospy.Time.now()
        stamp = msg.header.stamp
        if self._last_stamp is not None and stamp < self._last_stamp:
            self._time_jumped_back(stamp)
        self._last_stamp = stamp
        want_list, want_markers, want_result, want_debug = self._wanted()
        if not (want_list or want_markers or want_result or want_debug):
            return
        try:
            gray, rgb = decode_image(msg.encoding, msg.width, msg.height, msg.step, msg.data,
                                     msg.is_bigendian)
        except UnsupportedEncoding as err:
            self.refused += 1
            rospy.logwarn_throttle(self.warn_period, "%s: skipping image on %s (%d refused so "
                                   "far, no markers_list): %s"
                                   % (PROG, self._image_topic, self.refused, err))
            return
        except ImageError as err:
            self.refused += 1
            rospy.logwarn_throttle(self.warn_period, "%s: skipping malformed image on %s (%d "
                                   "refused so far, no markers_list): %s"
                                   % (PROG, self._image_topic, self.refused, err))
            return
        with self._info_lock:
            intrinsics = self._intrinsics
            if intrinsics is None:
                self._skipped_no_info += 1
        if intrinsics is not None and (intrinsics.width, intrinsics.height) != gray.shape[::-1]:
            rospy.logwarn_throttle(self.warn_period, "%s: image %d x %d but camera_info %d x %d: "
                                   "no poses" % (PROG, gray.shape[1], gray.shape[0],
                                                 intrinsics.width, intrinsics.height))
            intrinsics = None
        try:
            detections = self.detector.detect(gray, intrinsics)
        except Exception as err:  # noqa: BLE001 - cv2.error on an odd image: skip, never crash
            rospy.logwarn_throttle(self.warn_period, "%s: detection failed on an image of %s: "
                                   "%s" % (PROG, self._image_topic, err))
            return
        header = msg.header
        self.pub_list.publish(UInt32MultiArray(data=[d.id for d in detections]))
        latency = (rospy.Time.now() - stamp).to_sec()
        if want_markers and any(d.tvec is not None for d in detections):
            markers = self._marker_array(header, detections)
            if markers is not None:
                self.pub_markers.publish(markers)
        if want_result:
            colour = rgb if rgb is not None else _grey_to_rgb(gray)
            self.pub_result.publish(self._image(header, self.detector.draw(colour, detections,
                                                                           intrinsics)))
        if want_debug:
            self.pub_debug.publish(self._image(header, self.detector.threshold_image(gray)))
        self._account(stamp, latency, (arrival - stamp).to_sec(), time.thread_time() - start_cpu,
                      bool(detections))

    def _time_jumped_back(self, stamp):
        rospy.loginfo("%s: image stamps went back (%.3f s -> %.3f s): simulation reset"
                      % (PROG, self._last_stamp.to_sec(), stamp.to_sec()))
        if self._tf_buffer is not None:
            self._tf_buffer.clear()
        self._stats_next = None

    def _marker_array(self, header, detections):
        frame = self.cfg['camera_frame'] or header.frame_id
        target = self.cfg['reference_frame']
        transform = None
        if target and target != frame:
            try:
                tf = self._tf_buffer.lookup_transform(
                    target, frame, header.stamp, rospy.Duration(self.cfg['transform_timeout']))
            except (tf2_ros.TransformException, rospy.ROSInterruptException) as err:
                # ROSInterruptException: shutdown or time moved back while waiting
                rospy.logwarn_throttle(self.warn_period, "%s: no transform %s -> %s at %.3f s: "
                                       "%s" % (PROG, frame, target, header.stamp.to_sec(), err))
                return None
            t, r = tf.transform.translation, tf.transform.rotation
            transform = ((t.x, t.y, t.z), (r.x, r.y, r.z, r.w))
            frame = target
        out = MarkerArray()
        size = self.detector.marker_size
        for det in detections:
            if det.tvec is None:
                continue
            position, orientation = det.position, det.quaternion
            if transform is not None:
                position, orientation = compose(transform[0], transform[1], position, orientation)
            m = Marker()
            m.header.stamp = header.stamp
            m.header.frame_id = frame
            m.ns = 'aruco'
            m.id = det.id
            m.type = Marker.CUBE
            m.action = Marker.ADD
            (m.pose.position.x, m.pose.position.y, m.pose.position.z) = position
            (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
             m.pose.orientation.w) = orientation
            m.scale = Vector3(size, size, 0.001)
            m.color = ColorRGBA(0.1, 0.9, 0.1, 0.8)
            m.lifetime = rospy.Duration(self.cfg['marker_lifetime'])
            m.text = str(det.id)
            out.markers.append(self._label(m, position, orientation))
            out.markers.append(m)
        return out

    LABEL_OFFSET = 0.3      # [m] the label in front of the printed face, towards the camera
    LABEL_HEIGHT = 0.35     # [m] text height in rviz

    def _label(self, cube, position, orientation):
        """The cube's id as rviz text ('ArUco <id>', ns 'aruco_label', same id, frame,
        stamp and lifetime) just in front of the marker's face: a 9 cm cube alone is a
        dot in a map-sized view."""
        m = Marker()
        m.header = cube.header
        m.ns, m.id, m.type, m.action = 'aruco_label', cube.id, Marker.TEXT_VIEW_FACING, Marker.ADD
        (m.pose.position.x, m.pose.position.y, m.pose.position.z) = compose(
            position, orientation, (0.0, 0.0, self.LABEL_OFFSET), (0.0, 0.0, 0.0, 1.0))[0]
        m.pose.orientation.w = 1.0
        m.scale.z = self.LABEL_HEIGHT
        m.color = ColorRGBA(0.2, 1.0, 0.2, 1.0)
        m.lifetime = cube.lifetime
        m.text = "ArUco %d" % cube.id
        return m

    @staticmethod
    def _image(header, array):
        return Image(header=header, **encode_image(array))

    # -- statistics ------------------------------------------------------------------------
    def _account(self, stamp, latency, arrival, cpu, seen):
        self.stats.add(latency, arrival, cpu, seen)
        self._stats_total.add(latency, arrival, cpu, seen)
        period = self.cfg['stats_period']
        if period <= 0:
            return
        now = stamp.to_sec()
        if self._stats_next is None:
            self._stats_next = now + period
        elif now >= self._stats_next:
            rospy.loginfo("%s: last %.0f s: %s", PROG, period, self.stats.line())
            self.stats.reset()
            self._stats_next = now + period

    def _shutdown(self):
        self._stop.set()
        if self._stats_total.frames:
            rospy.loginfo("%s: total: %s", PROG, self._stats_total.line())
        if self.refused:
            rospy.loginfo("%s: %d images refused (wrong encoding or size)", PROG, self.refused)


def _grey_to_rgb(gray):
    return np.repeat(gray[:, :, None], 3, axis=2)


def _main():
    from apf_explorer import rosguard
    rosguard.install()      # before init_node: see apf_explorer.rosguard
    rospy.init_node(PROG)
    ArucoMarkerPublisher()
    rospy.spin()
    return 0


def main():
    """Entry point of nodes/aruco_marker_publisher: bad parameters -> one line, exit 2."""
    run_main(_main, PROG)
