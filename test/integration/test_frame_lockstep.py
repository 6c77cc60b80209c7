"""Integration: the simulator's per-frame lockstep (sim ``lockstep_frame_topics``).

A vision node slower than the simulator (here this test, 0.4 s of wall time per frame,
while the simulator runs as fast as it can) is handed every camera frame when its
frame-processed stamp is a frame lockstep topic: consecutive stamps one camera period
apart, and simulated time never more than the slack (and two ticks) past the frame it
is working on: while it works, its latest stamp is the frame before, a camera period and
the slack behind the hold.
The same node without the frame lockstep loses frames (the control: the test can fail).
"""
import threading
import time

import rospy
from sensor_msgs.msg import Image
from std_msgs.msg import Header

from apf_explorer.testing.probe import wait_until

TOPIC = "/slow_vision/processed"
PERIOD = 0.1            # [s sim] the camera's 10 Hz (config/sim.yaml)
SLACK = 0.02            # [s sim] lockstep_slack (config/sim.yaml)
TICK = 0.005            # [s sim] the finest clock's period: the hold is checked at its ticks
WORK = 0.4              # [s wall] the slow node's time per frame
FRAMES = 12


class SlowVision:
    """Takes camera frames one at a time (queue 1, as the ArUco node), WORK seconds
    each, then publishes the frame's header on TOPIC."""

    def __init__(self):
        self.stamps, self.done_times = [], []
        self._lock = threading.Lock()
        self.pub = rospy.Publisher(TOPIC, Header, queue_size=10)
        self.sub = None

    def start(self):
        self.sub = rospy.Subscriber("/camera/rgb/image_raw", Image, self._on_image,
                                    queue_size=1, buff_size=1 << 24, tcp_nodelay=True)

    def _on_image(self, msg):
        time.sleep(WORK)
        with self._lock:
            self.stamps.append(msg.header.stamp.to_sec())
            self.done_times.append(rospy.get_time())
        self.pub.publish(msg.header)

    def stop(self):
        if self.sub is not None:
            self.sub.unregister()
        self.pub.unregister()

    def frames(self):
        with self._lock:
            return list(self.stamps), list(self.done_times)


def run(ros_env, start_sim, data_dir, name, frame_topics):
    node = SlowVision()          # advertised and subscribed first: the simulator starts
    node.start()                 # time once both are connected
    sim = None
    try:
        sim, _ = start_sim(name, world="%s/tiny.world" % data_dir,
                           lockstep_frame_topics=frame_topics)
        wait_until(lambda: sim.poll() is not None or len(node.frames()[0]) >= FRAMES,
                   120.0, "%d frames (log %s)" % (FRAMES, sim.log_path))
        assert sim.poll() is None, open(sim.log_path).read()[-3000:]
        return node.frames()
    finally:
        node.stop()
        if sim is not None:
            ros_env.terminate(sim)


def test_a_slow_vision_node_is_handed_every_frame(ros_env, start_sim, data_dir):
    stamps, done = run(ros_env, start_sim, data_dir, "frame_lockstep", "[%s]" % TOPIC)
    steps = [round((b - a) / PERIOD, 3) for a, b in zip(stamps, stamps[1:])]
    assert steps and all(s == 1.0 for s in steps), steps
    # as the node finishes a frame (0.4 s of wall time: seconds of simulated time for a
    # free simulator), simulated time is held at most the slack and two ticks past the
    # frame's stamp: the node's latest stamp is the frame before, a period behind it,
    # and the simulator, checking at its ticks, publishes a tick's clock before it waits
    # for the tick before it to be within the slack
    ahead = [d - s for s, d in zip(stamps[1:], done[1:])]
    assert max(ahead) <= SLACK + 2 * TICK + 1e-6, ahead


def test_without_the_frame_lockstep_the_slow_node_loses_frames(ros_env, start_sim, data_dir):
    stamps, _ = run(ros_env, start_sim, data_dir, "frame_free", "[]")
    steps = [round((b - a) / PERIOD, 3) for a, b in zip(stamps, stamps[1:])]
    assert any(s > 1.0 for s in steps[1:]), steps
