# fault_injector node (~params of /fault_injector), apf_explorer.faults.node. Off by
# default: mission.launch starts the node only with faults:=/abs/path/schedule.yaml.
#
# A schedule file is a list of entries (top level or under 'faults:'), times in simulated
# seconds; see apf_explorer/faults/schedule.py for every kind and option:
#   faults:
#     - {kind: scan_loss, start: 20.0, duration: 3.0}        # /scan silent for 3 s
#     - {kind: odom_loss, start: 40.0, duration: 3.0}        # /odom and its tf silent
#     - {kind: lidar_noise, start: 0.0, duration: 300.0, sd: 0.05}    # [m]
#     - {kind: imu_drift, start: 10.0, duration: 60.0, rate: 0.002}   # [rad/s]
#     - {kind: wheel_slip, start: 30.0, duration: 1.0, wheel: left, friction: 0.05}
#     - {kind: kill_node, start: 50.0, node: /odometry, signal: KILL}
#     - {kind: reset_simulation, start: 60.0}                # time jumps back to 0
schedule: ''               # path of the schedule YAML (the launch arg sets it; required)
rate: 100.0                # [Hz, simulated] events and faults/active are checked this often
service_timeout: 10.0      # [s, wall] wait for gazebo/reset_simulation before giving up
xmlrpc_timeout: 2.0        # [s, wall] wait for a node's getPid answer (kill_node)
