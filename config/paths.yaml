# Path publisher (apf_explorer.viz.paths, node path_publisher): /paths/odom and
# /paths/ground_truth for rviz, built only while someone subscribes.
rate: 2.0                # [Hz sim] how often the paths are published
min_step: 0.05           # [m] a new pose once the robot has moved this far ...
min_turn: 0.2            # [rad] ... or turned this much
