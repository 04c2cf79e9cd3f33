# SPDX-License-Identifier: Apache-2.0
"""The installed package as ``ros2 run`` sees it, and the ``study`` executable it finds there.

Both installs count: the pip ``.venv`` (a ROS-style prefix that is also this Python's) and a
colcon workspace's ``install/friction_servo_ros`` on top of a ROS install.
"""
import json
import os
from pathlib import Path
import subprocess
import sys

from ament_index_python.packages import get_package_prefix, get_package_share_directory
import pytest

from ros_harness import ENV, PACKAGE, PREFIX, ament_prefix_path, command, executable

pytestmark = [pytest.mark.ros, pytest.mark.install]

EXECUTABLES = ["study", "servo_loop", "identify"]
NODES = ["plant_node", "trajectory_node", "controller_node", "recorder_node", "replay_node",
         "servo_loop", "force_source_node"]
# pip puts entry points in <prefix>/bin (and the wheel adds the lib/ launchers); colcon puts
# them in lib/friction_servo_ros/ only.
PIP_PREFIX = PREFIX == Path(sys.prefix)


def test_ament_index_finds_the_package_its_share_files_and_the_ros_underlay():
    share = Path(get_package_share_directory(PACKAGE))
    assert share == PREFIX / "share" / PACKAGE
    assert (share / "package.xml").is_file()
    assert {p.name for p in (share / "config").glob("*.yaml")} >= {
        "study.yaml",
        "nn.yaml",
        "pid.yaml",
    }
    assert (share / "launch" / "closed_loop.launch.py").is_file()
    # The ROS install the package runs on stays on the path.
    assert (Path(get_package_prefix("rclpy")) / "share" / "rclpy" / "package.xml").is_file()


def test_the_ament_prefix_path_is_prepended_to_never_replaced(tmp_path):
    venv, workspace = tmp_path / "venv", tmp_path / "install"
    marker = venv / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
    marker.parent.mkdir(parents=True)
    marker.touch()
    underlay = os.pathsep.join(["/opt/ros/kilted", "/ws/install/other"])
    # a pip prefix that holds the package goes in front, once
    assert (
        ament_prefix_path({"AMENT_PREFIX_PATH": underlay}, str(venv))
        == f"{venv}{os.pathsep}{underlay}"
    )
    assert ament_prefix_path({}, str(venv)) == str(venv)
    twice = ament_prefix_path({"AMENT_PREFIX_PATH": f"{venv}{os.pathsep}{underlay}"}, str(venv))
    assert twice == f"{venv}{os.pathsep}{underlay}"
    # colcon's Python prefix holds no package: the workspace's path stays as it is
    workspace.mkdir()
    assert ament_prefix_path({"AMENT_PREFIX_PATH": underlay}, str(workspace)) == underlay


@pytest.mark.parametrize("name", EXECUTABLES)
def test_executables_run_from_where_ros2_run_looks(name):
    paths = [executable(name)] + ([PREFIX / "bin" / name] if PIP_PREFIX else [])
    for path in paths:
        done = subprocess.run([str(path), "--help"], capture_output=True, text=True, env=ENV,
                              cwd="/", timeout=120)
        assert done.returncode == 0 and "usage" in done.stdout, done.stderr


@pytest.mark.parametrize("node", NODES)
def test_node_executables_are_where_ros2_run_looks(node):
    assert executable(node).parent == PREFIX / "lib" / PACKAGE
    if PIP_PREFIX:
        assert os.access(PREFIX / "bin" / node, os.X_OK)


def test_the_launch_file_is_installed_and_names_the_executables():
    launch = Path(get_package_share_directory(PACKAGE)) / "launch" / "closed_loop.launch.py"
    text = launch.read_text()
    compile(text, str(launch), "exec")
    assert all(f'executable="{node}"' in text for node in ("plant_node", "trajectory_node",
                                                           "controller_node", "servo_loop"))


def test_study_offline_json_from_the_ros2_run_path():
    done = subprocess.run([str(executable("study")), "--offline", "--json"], capture_output=True,
                          text=True, env=ENV, cwd="/", timeout=600)
    assert done.returncode == 0, done.stderr
    records = json.loads(done.stdout)
    keys = {"case", "k1", "gamma", "rms_e", "rms_e_last1s", "max_abs_e_last1s", "max_abs_u",
            "theta_final", "diverged"}
    assert all(keys <= set(r) for r in records)
    assert [r["case"] for r in records] == ["pid"] * 6 + ["case1", "case2", "case3", "case4", "nn",
                                                          "nn_normalized"]
    assert not any(r["diverged"] for r in records)
    pid = [r["rms_e"] for r in records if r["case"] == "pid"]
    assert pid == sorted(pid, reverse=True)         # section 4.1: higher k1, smaller error
    last = {r["case"]: r["rms_e_last1s"] for r in records}
    # section 4.2: the richer regressors (with higher gains) track far better
    assert last["case3"] < last["case1"] / 10 and last["case4"] <= last["case3"]


def test_study_table_and_clear_errors():
    table = command("study", "--offline", "--cases", "case1", "--duration", "1", timeout=120)
    assert table.returncode == 0 and "RMS e last 1 s" in table.stdout and "case1" in table.stdout
    unknown = command("study", "--offline", "--cases", "case7", timeout=120)
    assert unknown.returncode == 2 and "unknown cases ['case7']" in unknown.stderr
