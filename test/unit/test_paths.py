"""PathAccumulator keeps a pose per min_step metres or min_turn radians."""
import math

from apf_explorer.viz.paths import PathAccumulator


def yaw_q(yaw):
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def test_decimation_by_distance_and_turn():
    acc = PathAccumulator(min_step=0.0999, min_turn=0.5)
    for i in range(101):                      # 1 m in 1 cm steps
        acc.add(i * 0.01, (i * 0.01, 0.0, 0.0), yaw_q(0.0))
    assert len(acc.poses) == 11
    for k in range(1, 7):                     # turning on the spot, 0.3 rad steps
        acc.add(2 + k, (1.0, 0.0, 0.0), yaw_q(0.3 * k))
    assert len(acc.poses) == 11 + 3


def test_cap_halves_density():
    acc = PathAccumulator(min_step=0.01, max_poses=100)
    for i in range(150):
        acc.add(i, (i * 0.1, 0.0, 0.0), yaw_q(0.0))
    assert len(acc.poses) <= 100
    assert acc.poses[0][1] == 0.0


class _FakePub:
    def __init__(self):
        self.connections = 0

    def get_num_connections(self):
        return self.connections


class _FakeSub:
    def __init__(self, topic, *args, **kwargs):
        self.topic, self.registered = topic, True

    def unregister(self):
        self.registered = False


def test_path_publisher_follows_its_inputs_only_while_a_path_has_a_subscriber():
    import threading
    import types
    from apf_explorer.viz.paths import PathAccumulator, PathPublisher
    node = PathPublisher.__new__(PathPublisher)
    node.rospy = types.SimpleNamespace(Subscriber=_FakeSub, AnyMsg=object)
    node._lock = threading.Lock()
    node._topics = {"odom": "odom", "ground_truth": "ground_truth/odom"}
    node._subs = {}
    node.paths = {n: [PathAccumulator(), _FakePub(), None] for n in node._topics}
    node.sync_subscriptions()
    assert node._subs == {}                          # nobody watches: nothing read
    node.paths["ground_truth"][1].connections = 1
    node.sync_subscriptions()
    assert list(node._subs) == ["ground_truth"]
    sub = node._subs["ground_truth"]
    assert sub.topic == "ground_truth/odom" and sub.registered
    node.paths["ground_truth"][0].add(0.0, (0, 0, 0), (0, 0, 0, 1))
    node.sync_subscriptions()                        # still watched: same subscriber
    assert node._subs["ground_truth"] is sub
    node.paths["ground_truth"][1].connections = 0
    node.sync_subscriptions()
    assert node._subs == {} and not sub.registered
    assert node.paths["ground_truth"][0].poses == []  # the path starts anew next time
