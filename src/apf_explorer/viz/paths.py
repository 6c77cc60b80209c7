"""Paths for rviz: the odometry's and the ground truth's trajectories as nav_msgs/Path.

`PathAccumulator` (rospy-free) keeps a pose every ``min_step`` metres (or ``min_turn``
radians), so a 300 s mission stays a few thousand poses. `PathPublisher` (node
`path_publisher`) publishes `paths/odom` (odom frame) and `paths/ground_truth` (the
simulator's world frame) at ``~rate``, from `odom` and `ground_truth/odom`, which it
follows only while a path has a subscriber (rviz): a path shows the trajectory since
its first subscriber came (rviz started with the mission sees all of it; the
navigation node's own `navigation/odom_path` holds the whole odometry path). The
ground truth is for display only: no planning or control node reads it.
"""
import math
import threading

from apf_explorer.geometry import quaternion_yaw, wrap_angle
from apf_explorer.interfaces import Interface, publishes, subscribes
from apf_explorer.paramschema import Param, Schema


class PathAccumulator:
    """Decimated list of (stamp, x, y, z, qx, qy, qz, qw) poses."""

    def __init__(self, min_step=0.05, min_turn=0.2, max_poses=20000):
        self.min_step, self.min_turn, self.max_poses = min_step, min_turn, max_poses
        self.poses = []
        self._last_yaw = None

    def add(self, stamp, position, orientation):
        x, y, z = position
        qx, qy, qz, qw = orientation
        yaw = quaternion_yaw(orientation)
        if self.poses:
            _, px, py = self.poses[-1][:3]
            turned = abs(wrap_angle(yaw - self._last_yaw))
            if math.hypot(x - px, y - py) < self.min_step and turned < self.min_turn:
                return False
        self.poses.append((stamp, x, y, z, qx, qy, qz, qw))
        self._last_yaw = yaw
        if len(self.poses) > self.max_poses:      # keep the shape, halve the density
            self.poses = self.poses[::2]
        return True

    def clear(self):
        self.poses = []
        self._last_yaw = None


SCHEMA = Schema("path_publisher", "config/paths.yaml", [
    Param("rate", 2.0, float, "Hz sim", "how often the paths are published", above=0),
    Param("min_step", 0.05, float, "m", "a new pose once the robot has moved this far ...",
          above=0),
    Param("min_turn", 0.2, float, "rad", "... or turned this much", above=0),
], doc="Odometry and ground-truth paths for rviz (`apf_explorer.viz.paths`).")


_WATCHED = "only while its path has a subscriber (read from the bytes)"
INTERFACE = Interface('path_publisher', [
    publishes('paths/odom', 'nav_msgs/Path', "latched, the odometry's path (odom frame) "
              "for rviz, since its first subscriber came; only while someone subscribes",
              rate='{rate}', built="'paths/' + each key of `_topics`"),
    publishes('paths/ground_truth', 'nav_msgs/Path', "latched, the ground truth's path "
              "(the simulator's world frame), the same way", rate='{rate}',
              built="'paths/' + each key of `_topics`"),
    subscribes('odom', 'nav_msgs/Odometry', "the odometry, " + _WATCHED,
               built="each value of `_topics`"),
    subscribes('ground_truth/odom', 'nav_msgs/Odometry', "the ground truth, " + _WATCHED,
               built="each value of `_topics`"),
])


@SCHEMA.document
class PathPublisher:
    """Node: odometry and ground-truth paths for rviz."""

    def __init__(self):
        import rospy
        from nav_msgs.msg import Path
        self.rospy = rospy
        cfg = SCHEMA.read(rospy.get_param)
        self.rate, step, turn = cfg.rate, cfg.min_step, cfg.min_turn
        self._lock = threading.Lock()
        self.paths = {}
        self._topics = {"odom": "odom", "ground_truth": "ground_truth/odom"}
        self._subs = {}
        for name in self._topics:
            acc = PathAccumulator(step, turn)
            pub = rospy.Publisher("paths/" + name, Path, queue_size=1, latch=True)
            self.paths[name] = [acc, pub, None]

    def sync_subscriptions(self):
        """Follow a path's input (200 or 100 Hz) only while someone subscribes to the
        path: with nobody watching (a headless run) the node reads nothing. A path
        starts when its first subscriber comes and is dropped when the last one goes.
        The inputs are read from their bytes (apf_explorer.rawmsg)."""
        rospy = self.rospy
        for name, (acc, pub, _) in self.paths.items():
            wanted = pub.get_num_connections() > 0
            sub = self._subs.get(name)
            if wanted and sub is None:
                self._subs[name] = rospy.Subscriber(self._topics[name], rospy.AnyMsg,
                                                    self._on_odom, callback_args=name,
                                                    queue_size=20)
            elif not wanted and sub is not None:
                sub.unregister()
                del self._subs[name]
                with self._lock:
                    acc.clear()

    def _on_odom(self, raw, name):
        from apf_explorer import rawmsg
        try:
            msg = rawmsg.read_odometry(raw._buff, twist=False)
        except rawmsg.RawMessageError:
            return
        acc, _, frame = self.paths[name]
        with self._lock:
            if acc.poses and msg.stamp < acc.poses[-1][0]:
                acc.clear()                      # simulated time went back: a new run
            self.paths[name][2] = msg.frame_id
            acc.add(msg.stamp, msg.position, msg.orientation)

    def publish(self):
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path
        rospy = self.rospy
        for name, (acc, pub, frame) in self.paths.items():
            if frame is None or pub.get_num_connections() == 0:
                continue          # for rviz only: built when someone listens (latched)
            with self._lock:
                poses = list(acc.poses)
            path = Path()
            path.header.frame_id = frame
            path.header.stamp = rospy.Time.now()
            for t, x, y, z, qx, qy, qz, qw in poses:
                ps = PoseStamped()
                ps.header.frame_id = frame
                ps.header.stamp = rospy.Time.from_sec(t)
                ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = x, y, z
                (ps.pose.orientation.x, ps.pose.orientation.y, ps.pose.orientation.z,
                 ps.pose.orientation.w) = qx, qy, qz, qw
                path.poses.append(ps)
            pub.publish(path)

    def spin(self):
        from apf_explorer.simrate import SimTicker, TimeJumpedBack
        ticker = SimTicker(self.rate)
        while not self.rospy.is_shutdown():
            try:
                ticker.wait()
            except TimeJumpedBack:
                continue
            except self.rospy.ROSInterruptException:
                break
            self.sync_subscriptions()
            self.publish()


def main():
    from apf_explorer.errors import run_main

    def _main():
        import rospy
        from apf_explorer import rosguard
        rosguard.install()      # before init_node: see apf_explorer.rosguard
        rospy.init_node("path_publisher")
        PathPublisher().spin()
    run_main(_main, "path_publisher")
