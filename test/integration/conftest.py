"""Fixtures for the integration tests: one private ROS master per pytest session (on a free
port bound to 127.0.0.1) and a rospy node in this process talking to it; sim.launch
started on it (:func:`start_sim`). Under pytest-xdist (make test-integration: two
workers, ``--dist loadfile``: a file's tests on one worker, its module fixtures once)
each worker is a session with its own master.

The files are collected longest first (:data:`FILE_SECONDS`), so that the two workers
start the whole missions at once and end together instead of one running the longest
file alone at the end."""
import os

import pytest

from apf_explorer.testing.rosenv import RosEnv


#: seconds each file took in one run of the suite (00ac4ae, one worker, --durations=0;
#: test_mission without its mission for 8):
#: only their order matters; a file not listed goes last
FILE_SECONDS = {
    "test_campaign.py": 156, "test_mission.py": 111, "test_bad_input.py": 101,
    "test_faults.py": 65, "test_hygiene.py": 64, "test_trap_fallback.py": 44,
    "test_odometry.py": 40, "test_aruco.py": 39, "test_navigation.py": 38,
    "test_rostest.py": 34, "test_user_services.py": 25, "test_mapping.py": 23,
    "test_sim.py": 22, "test_time_jump.py": 19, "test_readme_by_hand.py": 17,
    "test_rviz.py": 17, "test_inputs.py": 15, "test_bench_rtf.py": 30,
    "test_own_world.py": 13, "test_sim_camera_and_errors.py": 13,
    "test_frame_lockstep.py": 18, "test_launch_files.py": 9, "test_lockstep.py": 7,
    "test_generated_worlds.py": 6, "test_receiver.py": 6,
}


def pytest_collection_modifyitems(session, config, items):
    """Longest file first (a stable sort: the tests of a file keep their order)."""
    items.sort(key=lambda item: -FILE_SECONDS.get(os.path.basename(str(item.fspath)), 0))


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
