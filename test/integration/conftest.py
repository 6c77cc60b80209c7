"""Fixtures for the integration tests: one private ROS master per pytest session (on a free
port bound to 127.0.0.1) and a rospy node in this process talking to it; sim.launch
started on it (:func:`start_sim`)."""
import os

import pytest

from apf_explorer.testing.rosenv import RosEnv


@pytest.fixture(scope="session")
def ros_env(tmp_path_factory):
    env = RosEnv(log_dir=str(tmp_path_factory.mktemp("ros")))
    env.start()
    import rospy
    from apf_explorer import rosguard
    rosguard.install()      # before init_node: see apf_explorer.rosguard
    rospy.init_node("apf_integration_test", anonymous=True, disable_signals=True)
    yield env
    rospy.signal_shutdown("tests done")
    env.stop()


@pytest.fixture(scope="session")
def data_dir():
    return os.path.join(os.path.dirname(__file__), "data")


@pytest.fixture(scope="session")
def start_sim(ros_env):
    """``start_sim(name, real_time_factor="0", **launch_args) -> (launch, WheelCommander)``:
    sim.launch on the session's master, as fast as possible unless told otherwise, once
    simulated time runs and the wheel command topics are connected; its log is
    ``<name>.log``. The caller terminates the launch (``ros_env.terminate``)."""
    import rospy
    from apf_explorer.testing.probe import WheelCommander, wait_until

    def start(name, real_time_factor="0", **args):
        launch = ros_env.launch("sim.launch", log_name=name + ".log",
                                real_time_factor=real_time_factor, **args)
        wheels = WheelCommander()
        wait_until(lambda: launch.poll() is not None
                   or (rospy.get_time() > 0.2 and wheels.connected()),
                   120.0, "sim.launch to start (log %s)" % launch.log_path)
        assert launch.poll() is None, open(launch.log_path).read()[-3000:]
        return launch, wheels
    return start
