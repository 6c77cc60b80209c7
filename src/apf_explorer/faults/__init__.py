"""Fault injection: schedules of sensor losses, noise, wheel slip, node kills and time
jumps (schedule.py, rospy-free) and the fault_injector node that runs them (node.py)."""
