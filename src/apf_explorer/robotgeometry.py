"""The robot's nominal wheel geometry: declared once, read from the URDF.

The odometry and the navigation's controller take the wheel radius and separation as
parameters (``~wheel_radius``, ``~wheel_separation``) so a calibration can change them;
both declare them with :data:`WHEEL_RADIUS` and :data:`WHEEL_SEPARATION`, whose defaults
are the package URDF's (``urdf/robot.urdf.xacro``). :func:`wheel_geometry` reads the
geometry from a URDF (``robot_description``, the simulator's nominal URDF): the
simulator converts ``cmd_vel`` with it, and a unit test holds the two parameters'
defaults and the config files' values against the package URDF's.
"""
from apf_explorer.paramschema import Param
from apf_explorer.sim.cmd_vel import GeometryError, WheelGeometry, wheel_geometry

__all__ = ('WHEEL_RADIUS', 'WHEEL_SEPARATION', 'NOMINAL', 'GeometryError', 'WheelGeometry',
           'wheel_geometry', 'package_geometry')

#: the URDF's (urdf/robot.urdf.xacro, held by test_paramschema)
NOMINAL = WheelGeometry(radius=0.1, separation=0.4)

WHEEL_RADIUS = Param('wheel_radius', NOMINAL.radius, float, 'm',
                     "nominal radius of both driven wheels (the URDF's)", above=0)
WHEEL_SEPARATION = Param('wheel_separation', NOMINAL.separation, float, 'm',
                         "nominal wheelbase, the distance between the wheels' contact "
                         "lines (the URDF's)", above=0)


def package_geometry(xacro_path=None):
    """The geometry of the package's URDF (rendered by xacro)."""
    import os
    from apf_explorer.package import package_path
    from apf_explorer.sim.robot import render_xacro
    path = xacro_path or os.path.join(package_path(), 'urdf', 'robot.urdf.xacro')
    return wheel_geometry(render_xacro(path))
