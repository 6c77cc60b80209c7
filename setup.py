from setuptools import setup
from catkin_pkg.python_setup import generate_distutils_setup

# packages= is not recursive: list every sub-package.
setup(**generate_distutils_setup(
    packages=[
        'apf_explorer',
        'apf_explorer.sim',
        'apf_explorer.odometry',
        'apf_explorer.vision',
        'apf_explorer.navigation',
        'apf_explorer.mapping',
        'apf_explorer.analysis',
        'apf_explorer.bench',
        'apf_explorer.testing',
        'apf_explorer.viz',
        'apf_explorer.faults',
        'apf_explorer.worlds',
        'apf_explorer.campaign',
    ],
    package_dir={'': 'src'},
    # C kernels compiled from these sources at run time (apf_explorer.ckernel): the
    # global planner's A*, the camera's and the lidar's stages (KERNEL_SOURCE beside each)
    # and the loopback bind shim (apf_explorer.loopback, preloaded into ROS processes)
    package_data={'apf_explorer': ['loopback_bind.c'],
                  'apf_explorer.navigation': ['astar_kernel.c'],
                  'apf_explorer.sim': ['raycam_kernel.c', 'raycast2d_kernel.c']},
))
