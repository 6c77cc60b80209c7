"""The robot's wheel geometry: the URDF's, read once at start-up from ``robot_description``.

Every node that needs the wheel radius and separation (the odometry, the navigation's
controller, the simulator's cmd_vel) takes them through :func:`robot_geometry`, once, in
its start-up:

- from the ``robot_description`` parameter, the URDF the launch files load
  (``launch/robot_description.launch``), as diff_drive_controller reads it
  (:func:`apf_explorer.sim.cmd_vel.wheel_geometry`: the wheel joints' separation, the
  wheel links' cylinders);
- a private ``~wheel_radius`` / ``~wheel_separation`` set above 0 (:data:`WHEEL_RADIUS`,
  :data:`WHEEL_SEPARATION`; a calibration: ``_wheel_radius:=0.098`` or the ``config:=``
  overlay) overrides the description's value; the config files leave them at 0;
- without a ``robot_description`` (a node run alone) the package URDF's
  (:func:`package_geometry`, ``urdf/robot.urdf.xacro``), or the caller's own URDF's
  (the simulator's ``~robot_xacro``);
- a ``robot_description`` whose wheels cannot be read is a
  :class:`~apf_explorer.params.ParamError` (one line, naming it and what is wrong).

It returns the geometry and one line saying where it came from, which the node logs.
:data:`NOMINAL` is the package URDF's geometry as numbers, the default of the rospy-free
cores (:class:`~apf_explorer.navigation.controller.IoLinController`,
:class:`~apf_explorer.odometry.integrator.OdometryIntegrator`); a unit test holds it
against the URDF.
"""
import functools

from apf_explorer.params import ParamError, check_value
from apf_explorer.paramschema import Param
from apf_explorer.sim.cmd_vel import GeometryError, WheelGeometry, wheel_geometry

__all__ = ('WHEEL_RADIUS', 'WHEEL_SEPARATION', 'NOMINAL', 'ROBOT_DESCRIPTION',
           'GeometryError', 'WheelGeometry', 'wheel_geometry', 'render_xacro',
           'urdf_geometry', 'package_geometry', 'robot_geometry')

#: the URDF's (urdf/robot.urdf.xacro, held by test_paramschema)
NOMINAL = WheelGeometry(radius=0.1, separation=0.4)

#: the parameter holding the robot's URDF (relative: the node's namespace, as
#: robot_state_publisher reads it)
ROBOT_DESCRIPTION = 'robot_description'

WHEEL_RADIUS = Param('wheel_radius', 0.0, float, 'm',
                     "radius of both driven wheels; 0 = robot_description's, a value "
                     "overrides it (a calibration)", minimum=0.0)
WHEEL_SEPARATION = Param('wheel_separation', 0.0, float, 'm',
                         "wheelbase, the distance between the wheels' contact lines; 0 = "
                         "robot_description's, a value overrides it (a calibration)",
                         minimum=0.0)

_MISSING = object()


def render_xacro(path, mappings=None):
    """URDF text of ``path`` rendered by the pip xacro with ``mappings`` (name -> value)."""
    import xacro  # local: only the nodes that render a URDF need it
    doc = xacro.process_file(path, mappings={k: str(v) for k, v in (mappings or {}).items()})
    return doc.toxml()


@functools.lru_cache(maxsize=4)
def package_geometry(xacro_path=None):
    """The geometry of the package's URDF (rendered by xacro), read once per path."""
    import os
    from apf_explorer.package import package_path
    path = xacro_path or os.path.join(package_path(), 'urdf', 'robot.urdf.xacro')
    return wheel_geometry(render_xacro(path))


def urdf_geometry(urdf_text, name):
    """:func:`wheel_geometry` of ``urdf_text``; what it cannot read is a
    :class:`~apf_explorer.params.ParamError`, one line starting with ``name``."""
    try:
        return wheel_geometry(urdf_text)
    except GeometryError as err:
        raise ParamError("%s: %s" % (name, err))


def _described(get_param, fallback):
    """(WheelGeometry, where it came from) of ``robot_description``, else of the
    fallback."""
    text = get_param(ROBOT_DESCRIPTION, _MISSING)
    if text is not _MISSING:
        text = check_value(ROBOT_DESCRIPTION, text, str)
        if not text.strip():
            raise ParamError("parameter %s is empty: expected the robot's URDF"
                             % ROBOT_DESCRIPTION)
        return urdf_geometry(text, "parameter " + ROBOT_DESCRIPTION), ROBOT_DESCRIPTION
    if fallback is None:
        from apf_explorer.package import package_path
        fallback = (package_geometry(),
                    "the package URDF %s/urdf/robot.urdf.xacro" % package_path())
    geometry, name = fallback
    return geometry, "%s (no %s parameter: a node run alone)" % (name, ROBOT_DESCRIPTION)


def robot_geometry(get_param, wheel_radius=0.0, wheel_separation=0.0, fallback=None):
    """The wheel geometry a node works with, and one line saying where it came from.

    ``get_param(name, default)`` reads ``robot_description`` (rospy.get_param, or a plain
    function in tests); ``wheel_radius`` / ``wheel_separation`` [m] are the node's
    checked ``~wheel_radius`` / ``~wheel_separation`` (:data:`WHEEL_RADIUS`,
    :data:`WHEEL_SEPARATION`): above 0 each overrides the description's value. Without a
    ``robot_description`` parameter: ``fallback`` (a :class:`WheelGeometry`, the name of
    the URDF it is of), else the package URDF's (:func:`package_geometry`). The
    description is not read when both are overridden. Raises
    :class:`~apf_explorer.params.ParamError` (one line) when the description's wheels
    cannot be read.
    """
    given = {'radius': wheel_radius, 'separation': wheel_separation}
    if all(value > 0 for value in given.values()):
        return (WheelGeometry(wheel_radius, wheel_separation),
                "wheel geometry set by ~wheel_radius and ~wheel_separation (the robot "
                "description is not read): radius %g m, separation %g m"
                % (wheel_radius, wheel_separation))
    described, origin = _described(get_param, fallback)
    parts = []
    for key, value in given.items():
        if value > 0:
            parts.append("%s %g m (~wheel_%s set: overrides its %g m)"
                         % (key, value, key, getattr(described, key)))
        else:
            parts.append("%s %g m" % (key, getattr(described, key)))
    geometry = WheelGeometry(wheel_radius if wheel_radius > 0 else described.radius,
                             wheel_separation if wheel_separation > 0
                             else described.separation)
    return geometry, "wheel geometry of %s: %s" % (origin, ", ".join(parts))
