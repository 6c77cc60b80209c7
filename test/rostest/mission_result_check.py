#!/usr/bin/env python3
"""rostest node: wait for the navigation's /mission/result (latched JSON, schema
apf_explorer.navigation.result) and check its outcome, room and simulated duration.

Params: ~outcome (found), ~room (""; any), ~max_sim_time [s simulated] (150).
The wall-clock bound is the <test> element's time-limit.
"""
import json
import unittest

import rospy
import rostest
from std_msgs.msg import String


class MissionResult(unittest.TestCase):
    def test_mission_result(self):
        outcome = rospy.get_param('~outcome', 'found')
        room = rospy.get_param('~room', '')
        max_sim_time = float(rospy.get_param('~max_sim_time', 150.0))
        msg = rospy.wait_for_message('/mission/result', String)
        result = json.loads(msg.data)
        self.assertEqual(result['outcome'], outcome, result)
        if room:
            self.assertEqual(result['found_in_room'], room, result)
        self.assertLess(result['sim_time_s'], max_sim_time, result)


if __name__ == '__main__':
    from apf_explorer import rosguard
    rosguard.install()      # before init_node: see apf_explorer.rosguard
    rospy.init_node('mission_result_check')
    rostest.rosrun('apf_explorer', 'mission_result_check', MissionResult)
