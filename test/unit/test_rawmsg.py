"""apf_explorer.rawmsg reads the same values as genpy's deserialisation, and refuses
truncated messages with its own error."""
import io

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu
from std_msgs.msg import Float32MultiArray, MultiArrayDimension

from apf_explorer import rawmsg


def _bytes(msg):
    b = io.BytesIO()
    msg.serialize(b)
    return b.getvalue()


def _odometry():
    m = Odometry()
    m.header.stamp.secs, m.header.stamp.nsecs = 12, 345000000
    m.header.frame_id = "odom"
    m.child_frame_id = "robot_footprint"
    p = m.pose.pose
    p.position.x, p.position.y, p.position.z = 1.5, -2.25, 0.125
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = 0.0, 0.1, 0.2, 0.97
    m.pose.covariance = [float(i) for i in range(36)]
    t = m.twist.twist
    t.linear.x, t.linear.y, t.linear.z = 0.4, -0.05, 0.0
    t.angular.x, t.angular.y, t.angular.z = 0.0, 0.01, -0.3
    m.twist.covariance = [-float(i) for i in range(36)]
    return m


def test_odometry_fields_match_genpy():
    m = _odometry()
    out = rawmsg.read_odometry(_bytes(m))
    assert out.stamp == pytest.approx(12.345)
    assert out.frame_id == "odom"
    assert out.position == (1.5, -2.25, 0.125)
    assert out.orientation == (0.0, 0.1, 0.2, 0.97)
    assert out.linear == (0.4, -0.05, 0.0)
    assert out.angular == (0.0, 0.01, -0.3)
    assert rawmsg.stamp_of(_bytes(m)) == pytest.approx(12.345)
    no_twist = rawmsg.read_odometry(_bytes(m), twist=False)
    assert no_twist.position == out.position and no_twist.linear is None


def test_imu_orientation_matches_genpy():
    m = Imu()
    m.header.stamp.secs, m.header.stamp.nsecs = 3, 500000000
    m.header.frame_id = "imu"
    m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = 0.1, 0.2, 0.3, 0.9
    m.angular_velocity.z = 5.0
    stamp, q = rawmsg.read_imu_orientation(_bytes(m))
    assert stamp == pytest.approx(3.5)
    assert q == (0.1, 0.2, 0.3, 0.9)


@pytest.mark.parametrize("dims", [0, 2])
def test_float32_array_skips_any_layout(dims):
    m = Float32MultiArray(data=[1.5, -2.0, 3.25])
    m.layout.dim = [MultiArrayDimension(label="wheel%d" % i, size=3, stride=3)
                    for i in range(dims)]
    data = rawmsg.read_float32_array(_bytes(m))
    assert data.dtype == np.float32
    assert data.tolist() == [1.5, -2.0, 3.25]


def _imu_bytes():
    m = Imu()
    m.header.frame_id = "imu"
    return _bytes(m)


@pytest.mark.parametrize("reader,full,cuts", [
    (rawmsg.read_odometry, _bytes(_odometry()), (0, 3, 10, 40, 100, 400)),
    (rawmsg.stamp_of, _bytes(_odometry()), (0, 3, 10, 15)),
    (rawmsg.read_imu_orientation, _imu_bytes(), (0, 3, 10, 19, 40)),   # header 19 bytes
    (rawmsg.read_float32_array, _bytes(Float32MultiArray(data=[1.0, 2.0])), (0, 3, 10, -1)),
], ids=["odometry", "stamp", "imu", "float32_array"])
def test_truncated_messages_are_refused(reader, full, cuts):
    for cut in cuts:
        with pytest.raises(rawmsg.RawMessageError):
            reader(full[:cut])
