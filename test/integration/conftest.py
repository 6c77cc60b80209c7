"""Fixtures for the integration tests: one private ROS master per pytest session (on a free
port bound to 127.0.0.1) and a rospy node in this process talking to it."""
import os

import pytest

from apf_explorer.testing.rosenv import RosEnv


@pytest.fixture(scope="session")
def ros_env(tmp_path_factory):
    env = RosEnv(log_dir=str(tmp_path_factory.mktemp("ros")))
    env.start()
    import rospy
    rospy.init_node("apf_integration_test", anonymous=True, disable_signals=True)
    yield env
    rospy.signal_shutdown("tests done")
    env.stop()


@pytest.fixture(scope="session")
def data_dir():
    return os.path.join(os.path.dirname(__file__), "data")
