"""Where the package's files are: :func:`package_path`, the one way to find them.

``rospkg.RosPack().get_path('apf_explorer')`` finds the package wherever catkin put it
(the source folder in a devel space, ``share/apf_explorer`` in an install space), as
``rosrun`` and ``roslaunch`` do. When ROS_PACKAGE_PATH does not know the package (pytest
run straight from a checkout, no workspace sourced) the source tree this module was
imported from is the answer instead. The path is resolved (symlinks followed), so that
paths below it compare and ``os.path.relpath`` the same way as paths given by the user.
"""
import functools
import os

PACKAGE = "apf_explorer"

# src/apf_explorer/package.py -> the checkout holding package.xml (not used once
# installed: the module then lives in lib/python3/dist-packages, far from package.xml)
_SOURCE_TREE = os.path.dirname(os.path.dirname(os.path.dirname(os.path.realpath(__file__))))


class PackageNotFound(Exception):
    """Neither ROS_PACKAGE_PATH nor the source tree holds the package."""


@functools.lru_cache(maxsize=None)
def package_path():
    """Absolute, resolved path of the package's folder (package.xml, config/, worlds/...)."""
    try:
        import rospkg
    except ImportError:            # no ROS on this machine: the source tree or nothing
        rospkg = None
    if rospkg is not None:
        try:
            return os.path.realpath(rospkg.RosPack().get_path(PACKAGE))
        except rospkg.ResourceNotFound:
            pass
    if os.path.isfile(os.path.join(_SOURCE_TREE, "package.xml")):
        return _SOURCE_TREE
    raise PackageNotFound("%s is not on ROS_PACKAGE_PATH (%r) and %s holds no package.xml"
                          % (PACKAGE, os.environ.get("ROS_PACKAGE_PATH", ""), _SOURCE_TREE))
