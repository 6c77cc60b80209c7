"""Integration: apf_explorer.receiver, one thread reading every subscription of a node.

A child node (receiver_node.py) subscribes to three Float64 topics and a latched String
through the shared receiver; this test process publishes to them from the simulator's
kind of publisher (simrate.synchronous_publisher: back to back from one thread).
- every message of every topic arrives, in order, none twice; the latched message sent
  before the child started arrives too; the callbacks all run on the receiver's thread
  and no per-connection receive thread exists (rospy names those after the topic);
- a callback that raises what rospy's callback handler lets through (SystemExit) ends
  its own connection only: the other topics go on arriving;
- a publisher that goes away and comes back (a node restarted, as the simulator is
  in every test) is read again through a new connection, and the old one is forgotten.
"""
import os
import sys
import time

import rospy
from std_msgs.msg import Float64, String

from apf_explorer.jsonio import read_json
from apf_explorer.simrate import synchronous_publisher
from apf_explorer.testing.probe import wait_until

HERE = os.path.dirname(os.path.abspath(__file__))
NODE = os.path.join(HERE, 'receiver_node.py')
TOPICS = ['/rx_test/a', '/rx_test/b', '/rx_test/c']
N = 400                     # messages per topic (200 Hz-like bursts of three)
WAIT = 60.0                 # [s wall] timeouts only (loaded 2-core machine)


def _connected(pubs):
    return all(p.get_num_connections() >= 1 for p in pubs)


def test_one_thread_receives_every_message_in_order_and_follows_a_restarted_publisher(
        ros_env, tmp_path):
    out = str(tmp_path / 'state.json')
    latch = rospy.Publisher('/rx_test/latched', String, queue_size=1, latch=True)
    latch.publish(String('before the subscriber'))
    pubs = [synchronous_publisher(t, Float64) for t in TOPICS]
    child = ros_env.run([sys.executable, NODE, out] + TOPICS, 'receiver_node.log')
    try:
        wait_until(lambda: _connected(pubs) and latch.get_num_connections() >= 1, WAIT,
                   "the child's subscriptions (log %s)" % child.log_path)
        for i in range(N):
            for p in pubs:
                p.publish(Float64(float(i)))
            if i % 20 == 19:
                time.sleep(0.005)         # wall time: bursts, as at a clock tick
        want = [float(i) for i in range(N)]

        def all_in():
            s = read_json(out)
            return s is not None and all(len(s['got'][t]) >= N for t in TOPICS) \
                and s['latched']
        wait_until(all_in, WAIT, "%d messages on each topic (log %s)" % (N, child.log_path))
        s = read_json(out)
        for t in TOPICS:
            assert s['got'][t] == want, t
        assert s['latched'] == ['before the subscriber']
        assert s['callback_threads'] == ['apf_explorer.receiver'], s['callback_threads']
        assert 'apf_explorer.receiver' in s['threads']
        assert not set(s['threads']) & set(TOPICS + ['/rx_test/latched']), s['threads']
        adopted = s['adopted']
        assert adopted >= len(TOPICS) + 1

        # a callback raising what rospy's handler lets through ends its connection only
        boom = rospy.Publisher('/rx_test/boom', String, queue_size=10)
        wait_until(lambda: boom.get_num_connections() >= 1, WAIT, "the child's /rx_test/boom")
        boom.publish(String('boom'))
        wait_until(lambda: read_json(out)['connections']['/rx_test/boom'] == 0, WAIT,
                   "the child to end the connection whose callback raised")
        for p in pubs:
            p.publish(Float64(float(N)))
        wait_until(lambda: all(len(read_json(out)['got'][t]) >= N + 1 for t in TOPICS), WAIT,
                   "messages on the other topics after the callback's error")
        boom.unregister()
        want.append(float(N))
        N1 = N + 1

        # the publisher of /rx_test/a goes away and comes back
        pubs[0].unregister()
        wait_until(lambda: (read_json(out) or s)['connections']['/rx_test/a'] == 0, WAIT,
                   "the child to forget the closed connection")
        again = synchronous_publisher(TOPICS[0], Float64)
        wait_until(lambda: again.get_num_connections() >= 1, WAIT,
                   "the child's new connection to the restarted publisher")
        for i in range(50):
            again.publish(Float64(1000.0 + i))
        wait_until(lambda: len(read_json(out)['got'][TOPICS[0]]) >= N1 + 50, WAIT,
                   "the restarted publisher's messages")
        s = read_json(out)
        assert s['got'][TOPICS[0]][:N1] == want
        assert s['got'][TOPICS[0]][N1:] == [1000.0 + i for i in range(50)]
        assert s['connections']['/rx_test/a'] == 1
        assert s['adopted'] == adopted + 2           # /rx_test/boom's and the new one
        assert child.poll() is None
        again.unregister()
    finally:
        ros_env.terminate(child)
        for p in pubs[1:]:
            p.unregister()
        latch.unregister()
