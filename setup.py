# SPDX-License-Identifier: Apache-2.0
"""ament_python package: colcon builds it as any ROS 2 Python package, pip installs it as a wheel.

``ros2 run friction_servo_ros <name>`` runs ``<prefix>/lib/friction_servo_ros/<name>``. colcon
puts the entry points there through setup.cfg; pip ignores setup.cfg and puts them in
``<prefix>/bin``, so a wheel also carries, as data files, one small launcher per executable in
``lib/friction_servo_ros/`` that runs its twin in ``bin/``.
"""
from glob import glob
import os
import stat

from setuptools import setup

PACKAGE = "friction_servo_ros"
EXECUTABLES = {
    "plant_node": "friction_servo_ros.nodes.plant_node:main",
    "trajectory_node": "friction_servo_ros.nodes.trajectory_node:main",
    "controller_node": "friction_servo_ros.nodes.controller_node:main",
    "recorder_node": "friction_servo_ros.nodes.recorder_node:main",
    "replay_node": "friction_servo_ros.nodes.replay_node:main",
    "servo_loop": "friction_servo_ros.nodes.servo_loop:main",
    "force_source_node": "friction_servo_ros.nodes.force_source_node:main",
    "experiment": "friction_servo_ros.commands.experiment:main",
    "analyze": "friction_servo_ros.commands.analyze:main",
    "study": "friction_servo_ros.commands.study:main",
    "identify": "friction_servo_ros.commands.identify:main",
    "robustness": "friction_servo_ros.commands.robustness:main",
}

data_files = [
    ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
    (f"share/{PACKAGE}", ["package.xml"]),
    (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml") + glob("config/*.urdf")
                                       + glob("config/*.json"))),
    (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),
]

cmdclass = {}
try:
    from setuptools.command.bdist_wheel import bdist_wheel
except ImportError:  # older setuptools, as colcon may use: no wheels built there
    bdist_wheel = None

if bdist_wheel is not None:
    class bdist_wheel_with_ros_launchers(bdist_wheel):
        """Add the ``lib/friction_servo_ros/<name>`` launchers that ``ros2 run`` looks for."""

        def run(self):
            folder = os.path.join("build", "ros_launchers")
            os.makedirs(folder, exist_ok=True)
            launchers = []
            for name in EXECUTABLES:
                path = os.path.join(folder, name)
                with open(path, "w") as launcher:
                    launcher.write(
                        "#!/bin/sh\n# ros2 run looks here; pip installed the entry point "
                        "in <prefix>/bin.\n"
                        f'exec "$(dirname "$0")/../../bin/{name}" "$@"\n'
                    )
                os.chmod(path, os.stat(path).st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
                launchers.append(path)
            self.distribution.data_files.append((f"lib/{PACKAGE}", launchers))
            super().run()

    cmdclass["bdist_wheel"] = bdist_wheel_with_ros_launchers

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=[
        PACKAGE,
        f"{PACKAGE}.core",
        f"{PACKAGE}.nodes",
        f"{PACKAGE}.recording",
        f"{PACKAGE}.commands",
    ],
    data_files=data_files,
    python_requires=">=3.10",
    # The third-party modules the package imports (test/test_dependencies.py keeps this true);
    # ROS packages themselves come from the ROS install, as package.xml says. rosdep installs
    # numpy, scipy, PyYAML and matplotlib; mcap and mcap-ros2-support have no rosdep key,
    # nor have dask's distributed scheduler and pyarrow (the robustness study).
    install_requires=[
        "numpy",
        "scipy",
        "PyYAML",
        "matplotlib",
        "mcap",
        "mcap-ros2-support",
        "distributed",
        "pyarrow",
        "pin",
    ],
    extras_require={
        # pip-only: compiled kernels; without numba the same code runs as Python, slower.
        "fast": ["numba"],
        "test": ["pytest", "pytest-timeout", "rosbags", "example-robot-data"],
    },
    zip_safe=False,
    maintainer="friction_servo_ros maintainers",
    maintainer_email="maintainers@users.noreply.frictionservoros.example",
    description="Adaptive friction compensation of a servo axis (Ge, Lee & Ren 2001) on ROS 2",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [f"{name} = {target}" for name, target in EXECUTABLES.items()]
    },
    cmdclass=cmdclass,
)
