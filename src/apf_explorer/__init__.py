"""apf_explorer: APF-planned marker search for a differential-drive robot, on ROS 1 and PyBullet."""

# The generated messages and services (apf_explorer.msg, apf_explorer.srv: msg/, srv/)
# live in the catkin devel space's apf_explorer folder; env.sh puts src/ first on the
# path, so this package lists that folder too (catkin's own generated __init__ does so).
from pkgutil import extend_path as _extend_path
__path__ = _extend_path(__path__, __name__)
del _extend_path
