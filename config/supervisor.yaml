# Mission supervisor (apf_explorer.supervisor, node mission_supervisor), loaded into its
# private namespace by launch/mission.launch; the other parameters are set there.

# issue 15: every node of the mission is watched. Those of this list running once the
# mission has started (simulated time runs and the navigation has published a status)
# are checked; one that dies later ends the mission aborted, naming it (failed_node).
# The navigation node is watched on its own (its result is the mission's).
watch_nodes: [/sim, /odometry, /aruco_marker_publisher, /slam_gmapping,
              /robot_state_publisher, /path_publisher]
node_check_period: 1.0   # [s wall] how often (two small XML-RPC calls per node: lookupNode
                         # at the master, getPid at the node)
