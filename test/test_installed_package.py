"""The installed package as ``ros2 run`` sees it, and the ``study`` executable it finds there."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

PREFIX = Path(sys.prefix)
PACKAGE = "friction_servo_ros"
EXECUTABLES = ["study", "servo_loop"]
NODES = ["plant_node", "trajectory_node", "controller_node", "servo_loop"]
ENV = {**os.environ, "AMENT_PREFIX_PATH": str(PREFIX)}


def ros2_run_path(executable):
    """Where ``ros2 run friction_servo_ros <executable>`` looks: <prefix>/lib/<package>/."""
    path = Path(get_package_prefix(PACKAGE)) / "lib" / PACKAGE / executable
    assert path.is_file() and os.access(path, os.X_OK), path
    return path


def test_ament_index_finds_the_package_and_its_share_files(monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(PREFIX))
    assert Path(get_package_prefix(PACKAGE)) == PREFIX
    share = Path(get_package_share_directory(PACKAGE))
    assert (share / "package.xml").is_file()
    assert {p.name for p in (share / "config").glob("*.yaml")} >= {"study.yaml", "nn.yaml", "pid.yaml"}


@pytest.mark.parametrize("executable", EXECUTABLES)
def test_executables_are_where_ros2_run_looks_and_in_bin(executable, monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(PREFIX))
    for path in (ros2_run_path(executable), PREFIX / "bin" / executable):
        done = subprocess.run([str(path), "--help"], capture_output=True, text=True, env=ENV,
                              cwd="/", timeout=120)
        assert done.returncode == 0 and "usage" in done.stdout, done.stderr


@pytest.mark.parametrize("node", NODES)
def test_node_executables_are_where_ros2_run_looks(node, monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(PREFIX))
    ros2_run_path(node)
    assert os.access(PREFIX / "bin" / node, os.X_OK)


def test_the_launch_file_is_installed_and_names_the_executables(monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(PREFIX))
    launch = Path(get_package_share_directory(PACKAGE)) / "launch" / "closed_loop.launch.py"
    text = launch.read_text()
    compile(text, str(launch), "exec")
    assert all(f'executable="{node}"' in text for node in NODES)


def test_study_offline_json_from_the_ros2_run_path(monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(PREFIX))
    done = subprocess.run([str(ros2_run_path("study")), "--offline", "--json"], capture_output=True,
                          text=True, env=ENV, cwd="/", timeout=600)
    assert done.returncode == 0, done.stderr
    records = json.loads(done.stdout)
    keys = {"case", "k1", "gamma", "rms_e", "rms_e_last1s", "max_abs_e_last1s", "max_abs_u",
            "theta_final", "diverged"}
    assert all(keys <= set(r) for r in records)
    assert [r["case"] for r in records] == ["pid"] * 6 + ["case1", "case2", "case3", "case4", "nn"]
    assert not any(r["diverged"] for r in records)
    pid = [r["rms_e"] for r in records if r["case"] == "pid"]
    assert pid == sorted(pid, reverse=True)         # section 4.1: higher k1, smaller error
    last = {r["case"]: r["rms_e_last1s"] for r in records}
    # section 4.2: the richer regressors (with higher gains) track far better
    assert last["case3"] < last["case1"] / 10 and last["case4"] <= last["case3"]


def test_study_table_and_clear_errors():
    table = subprocess.run([str(PREFIX / "bin" / "study"), "--offline", "--cases", "case1",
                            "--duration", "1"], capture_output=True, text=True, timeout=120)
    assert table.returncode == 0 and "RMS e last 1 s" in table.stdout and "case1" in table.stdout
    unknown = subprocess.run([str(PREFIX / "bin" / "study"), "--offline", "--cases", "case7"],
                             capture_output=True, text=True, timeout=120)
    assert unknown.returncode == 2 and "unknown cases ['case7']" in unknown.stderr
