"""Bags written for the unit tests (rosbags, no ROS): :class:`BagBuilder` makes ROS 1
messages with rosbags' Noetic types and writes them in time order; :func:`synthetic_bag`
a mission's ground truth and contact counts."""
import math

import numpy as np


def noetic_typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS1_NOETIC)


class BagBuilder:
    """Builds ROS 1 messages with rosbags' Noetic types and writes them in time order."""

    def __init__(self):
        self.ts = noetic_typestore()
        self.items = []           # (receive time [s], topic, msgtype, message)

    def T(self, name):
        return self.ts.types[name]

    def header(self, t, frame):
        sec = int(math.floor(t + 1e-12))
        nsec = int(round((t - sec) * 1e9))
        if nsec >= 1000000000:
            sec, nsec = sec + 1, nsec - 1000000000
        return self.T("std_msgs/msg/Header")(
            seq=0, stamp=self.T("builtin_interfaces/msg/Time")(sec=sec, nanosec=nsec),
            frame_id=frame)

    def quat(self, yaw):
        return self.T("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                       w=math.cos(yaw / 2))

    def vec(self, x=0.0, y=0.0, z=0.0, kind="geometry_msgs/msg/Vector3"):
        return self.T(kind)(x=x, y=y, z=z)

    def odometry(self, t, x, y, yaw, v, w, frame="odom"):
        G = self.T
        pose = G("geometry_msgs/msg/Pose")(position=self.vec(x, y, 0.0, "geometry_msgs/msg/Point"),
                                          orientation=self.quat(yaw))
        twist = G("geometry_msgs/msg/Twist")(linear=self.vec(v), angular=self.vec(0.0, 0.0, w))
        return G("nav_msgs/msg/Odometry")(
            header=self.header(t, frame), child_frame_id="robot_footprint",
            pose=G("geometry_msgs/msg/PoseWithCovariance")(pose=pose, covariance=np.zeros(36)),
            twist=G("geometry_msgs/msg/TwistWithCovariance")(twist=twist,
                                                              covariance=np.zeros(36)))

    def imu(self, t, yaw, wz):
        return self.T("sensor_msgs/msg/Imu")(
            header=self.header(t, "imu"), orientation=self.quat(yaw),
            orientation_covariance=np.zeros(9), angular_velocity=self.vec(0.01, -0.02, wz),
            angular_velocity_covariance=np.zeros(9), linear_acceleration=self.vec(0, 0, 9.8),
            linear_acceleration_covariance=np.zeros(9))

    def float32_array(self, values):
        G = self.T
        layout = G("std_msgs/msg/MultiArrayLayout")(
            dim=[G("std_msgs/msg/MultiArrayDimension")(label="wheels", size=len(values),
                                                       stride=len(values))],
            data_offset=0)
        return G("std_msgs/msg/Float32MultiArray")(layout=layout,
                                                   data=np.array(values, dtype=np.float32))

    def uint32_array(self, values):
        G = self.T
        return G("std_msgs/msg/UInt32MultiArray")(
            layout=G("std_msgs/msg/MultiArrayLayout")(dim=[], data_offset=0),
            data=np.array(values, dtype=np.uint32))

    def add(self, t_recv, topic, msgtype, msg):
        self.items.append((t_recv, topic, msgtype, msg))

    def write(self, path):
        from rosbags.rosbag1 import Writer
        conns = {}
        with Writer(path) as writer:
            for t, topic, msgtype, msg in sorted(self.items, key=lambda i: i[0]):
                if topic not in conns:
                    conns[topic] = writer.add_connection(topic, msgtype, typestore=self.ts)
                writer.write(conns[topic], int(round(t * 1e9)),
                             self.ts.serialize_ros1(msg, msgtype))
        return path


def synthetic_bag(path, points, contacts):
    """/ground_truth/odom through ``points`` (10 Hz) and /sim/contacts counts (1 Hz)."""
    b = BagBuilder()
    for k, (x, y) in enumerate(points):
        b.add(0.1 * k, '/ground_truth/odom', 'nav_msgs/msg/Odometry',
              b.odometry(0.1 * k, x, y, 0.5, 0.0, 0.0, frame='map'))
    U32 = b.T('std_msgs/msg/UInt32')
    for k, n in enumerate(contacts):
        b.add(float(k), '/sim/contacts', 'std_msgs/msg/UInt32', U32(data=n))
    return b.write(path)
