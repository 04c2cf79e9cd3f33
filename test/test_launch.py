# SPDX-License-Identifier: Apache-2.0
"""``ros2 launch friction_servo_ros closed_loop.launch.py``, run by launch itself.

The launch process is what ``ros2 launch`` runs (a LaunchService over the installed launch file,
with the ``name:=value`` arguments), in its own process group. launch and launch_ros come with a
ROS 2 install; they are not on PyPI, so in the pip ``.venv`` these tests are skipped (the README
says how the launch file was checked there).
"""
from pathlib import Path
import re
import sys

from ament_index_python.packages import get_package_share_directory
import pytest

from ros_harness import CONFIG, PACKAGE, NodeProcess, figures

pytestmark = [pytest.mark.ros, pytest.mark.install]

pytest.importorskip("launch")
pytest.importorskip("launch_ros")

LAUNCH_FILE = Path(get_package_share_directory(PACKAGE)) / "launch" / "closed_loop.launch.py"
# What ros2 launch does with a file and its arguments (ros2launch's launch_a_launch_file).
RUN_LAUNCH = """
import sys
from launch import LaunchService
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
arguments = [tuple(a.split(":=", 1)) for a in sys.argv[2:]]
service = LaunchService(argv=sys.argv[2:])
service.include_launch_description(IncludeLaunchDescription(
    PythonLaunchDescriptionSource(sys.argv[1]), launch_arguments=arguments))
sys.exit(service.run())
"""


def launch(tmp_path, *arguments, timeout=300):
    """(exit status, output) of a launch of the closed loop that must end by itself."""
    process = NodeProcess("launch", log_dir=tmp_path,
                          command=[sys.executable, "-c", RUN_LAUNCH, str(LAUNCH_FILE), *arguments])
    try:
        status = process.wait(timeout=timeout)
    finally:
        process.stop()
    return status, process.output()


@pytest.mark.parametrize("duration", ["2", "2.0"])
def test_a_bounded_run_ends_the_launch(duration, tmp_path):
    status, output = launch(
        tmp_path, f"params_file:={CONFIG / 'case3.yaml'}", f"duration:={duration}"
    )
    assert status == 0, output
    # launch prefixes each line of a node's output with "[<executable>-<n>] "
    unprefixed = "\n".join(re.sub(r"^\[[\w-]+\] ", "", line) for line in output.splitlines())
    assert figures(unprefixed, "plant")["cycles"] == "2000"
    assert re.search(r"the run is over: plant_node-\d+ exited with status 0", output), output


def test_a_bounded_composed_run_ends_the_launch(tmp_path):
    status, output = launch(tmp_path, f"params_file:={CONFIG / 'case3.yaml'}", "duration:=1",
                            "composed:=true")
    assert status == 0, output


def test_a_node_that_fails_fails_the_launch(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("controller:\n  ros__parameters:\n    k1: -1.0\n")
    status, output = launch(tmp_path, f"params_file:={bad}", "duration:=2", timeout=120)
    assert status == 1 and "exited with status 2" in output, output
