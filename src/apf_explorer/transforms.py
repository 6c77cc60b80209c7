"""Old home of the quaternion helpers: re-exports :mod:`apf_explorer.geometry`, the one
geometry module. Import from there in new code."""
from apf_explorer.geometry import (compose, quat_to_matrix, quaternion_from_matrix,  # noqa: F401
                                   quaternion_multiply, quaternion_yaw, rotate)
