"""apf_explorer.testing.rosenv without a master: a launch that starts a simulator sets the
test process's simulated time back to 0 first (a wait for "simulated time >= t" right
after starting a new simulator was over at once when the previous module's simulator
had left this process's time beyond t: test_time_jump after test_faults)."""
import rospy

from apf_explorer.testing import rosenv


def test_a_simulator_launch_forgets_the_previous_time_line(monkeypatch):
    spawned = []
    env = rosenv.RosEnv.__new__(rosenv.RosEnv)
    monkeypatch.setattr(env, '_spawn', lambda cmd, log: spawned.append(cmd))
    monkeypatch.setattr(rospy.rostime, 'is_wallclock', lambda: False)
    # rospy's time module as a node on simulated time has it (restored after the test)
    monkeypatch.setattr(rospy.rostime, '_rostime_initialized', True)
    monkeypatch.setattr(rospy.rostime, '_rostime_current', None)
    rospy.rostime._set_rostime(rospy.Time(42))
    env.launch('odometry.launch')              # no simulator: the time stays
    assert rospy.get_time() == 42.0
    for name in rosenv.SIM_LAUNCHES:
        rospy.rostime._set_rostime(rospy.Time(42))
        env.launch(name, real_time_factor='0')
        assert rospy.get_time() == 0.0, name
    assert spawned[-1][:3] == ['roslaunch', 'apf_explorer', 'mission_core.launch']


def test_on_wall_time_nothing_is_set(monkeypatch):
    calls = []
    monkeypatch.setattr(rospy.rostime, 'is_wallclock', lambda: True)
    monkeypatch.setattr(rospy.rostime, '_set_rostime', lambda t: calls.append(t))
    rosenv.forget_sim_time()
    assert calls == []
