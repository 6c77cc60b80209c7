#!/usr/bin/env python3
"""A subscriber node for test_receiver.py: every subscription read by
apf_explorer.receiver's one thread. Usage: receiver_node.py OUT_JSON TOPIC... ; Float64
topics, plus /rx_test/latched (std_msgs/String) and /rx_test/boom, whose callback
raises SystemExit. Writes what it received, its threads
and its connections to OUT_JSON every 0.1 s (wall) until shut down."""
import sys
import threading
import time

import rospy
from std_msgs.msg import Float64, String

from apf_explorer import receiver, rosguard
from apf_explorer.jsonio import write_json


def main():
    out, topics = sys.argv[1], sys.argv[2:]
    rosguard.install()
    shared = receiver.receive_in_one_thread()     # before init_node, as the nodes do
    rospy.init_node('apf_receiver_test_node')
    lock = threading.Lock()
    got = {t: [] for t in topics}
    latched = []
    callback_threads = set()

    def on_value(msg, topic):
        with lock:
            got[topic].append(msg.data)
            callback_threads.add(threading.current_thread().name)

    subs = [rospy.Subscriber(t, Float64, on_value, callback_args=t) for t in topics]
    subs.append(rospy.Subscriber('/rx_test/latched', String,
                                 lambda m: latched.append(m.data)))

    def boom(msg):
        raise SystemExit("a callback that rospy's handler lets through: %s" % msg.data)
    subs.append(rospy.Subscriber('/rx_test/boom', String, boom))
    while not rospy.is_shutdown():
        with lock:
            state = {'got': got, 'latched': list(latched),
                     'callback_threads': sorted(callback_threads),
                     'threads': sorted(t.name for t in threading.enumerate()),
                     'adopted': shared.connections,
                     'connections': {s.resolved_name: s.get_num_connections() for s in subs}}
        write_json(out, state)
        time.sleep(0.1)


if __name__ == '__main__':
    main()
