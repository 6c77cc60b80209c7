"""apf_explorer: APF-planned marker search for a differential-drive robot, on ROS 1 and PyBullet."""

# The generated messages and services (apf_explorer.msg, apf_explorer.srv: msg/, srv/)
# live in the catkin devel space's apf_explorer folder; env.sh puts src/ first on the
# path, so this package lists that folder too (catkin's own generated __init__ does so).
from pkgutil import extend_path as _extend_path
__path__ = _extend_path(__path__, __name__)
del _extend_path

# numpy's OpenBLAS starts a worker thread per core (2 here) that, after every BLAS call,
# spins in sched_yield waiting for the next one: measured with perf, 4.8 % of the
# simulator's CPU went to that thread. The nodes are single-threaded numpy users (their
# arrays are small), so BLAS runs in the calling thread unless the environment says
# otherwise. Read once, when numpy is first imported: the nodes import this package first.
import os as _os
_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
del _os
