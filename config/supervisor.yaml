# Mission supervisor (apf_explorer.supervisor, node mission_supervisor), loaded into its
# private namespace by launch/mission.launch; the other parameters are set there.

# issue 15: every node of the mission is watched. Those of this list running once the
# mission has started (simulated time runs and the navigation has published a status)
# are checked; one that dies later ends the mission aborted, naming it (failed_node).
# The navigation node is watched on its own (its result is the mission's).
watch_nodes:              # the nodes watched once the mission has started (global names);
                          # one that dies ends the mission aborted
  [/sim, /odometry, /aruco_marker_publisher, /slam_gmapping, /robot_state_publisher,
   /path_publisher]
node_check_period: 1.0   # [s wall] how often the watched nodes are checked (two small
                         # XML-RPC calls per node: lookupNode at the master, getPid at the
                         # node)

# progress and start-up
progress_period: 0.5     # [s wall] the terminal's progress line is refreshed this often
startup_timeout: 120.0   # [s wall] the mission must have started (simulated time running,
                         # a navigation status) within this long, else it ends aborted
odom_rate: 10.0          # [Hz sim] /odom as asked of the odometry for the distance driven
                         # (apf_explorer.simrate; 0 = every message)
# recording (record, record_images, record_tf, record_full_rate, bag: launch arguments)
record_clock_topic: ""   # the recorder's receive times at this clock's resolution; "" = /clock
analyze: true            # analyse the recorded bag at the end (report.md and figures)
