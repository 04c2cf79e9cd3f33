# SPDX-License-Identifier: Apache-2.0
"""What ``experiment`` gives its nodes, before any starts.

They start with ``python -m`` and import the command's own package, never a
``friction_servo_ros`` that happens to be in the working directory; the controller's ``-p``
overrides are read as rcl reads them, and checked with the file.
"""
import os
from pathlib import Path
import subprocess
import sys

import pytest

import friction_servo_ros
from friction_servo_ros import parameters as P
from friction_servo_ros.commands.experiment import (
    check_parameters,
    controller_overrides,
    same_package_environment,
)
from friction_servo_ros.resources import config_file


def test_the_nodes_import_the_experiments_own_package_not_one_in_the_working_directory(tmp_path):
    decoy = tmp_path / "friction_servo_ros"
    decoy.mkdir()
    (decoy / "__init__.py").write_text("raise SystemExit('the decoy in the working directory')\n")
    environ = {**os.environ, "PYTHONPATH": os.pathsep.join(["/elsewhere", str(tmp_path)])}
    environment = same_package_environment(environ)
    done = subprocess.run(
        [sys.executable, "-c", "import friction_servo_ros; print(friction_servo_ros.__file__)"],
        cwd=tmp_path,
        env=environment,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    assert Path(done.stdout.strip()).resolve() == Path(friction_servo_ros.__file__).resolve()
    # what PYTHONPATH held is kept, after the package's own directory
    assert environment["PYTHONPATH"].split(os.pathsep)[1:] == ["/elsewhere", str(tmp_path)]


def test_the_controller_overrides_are_its_own_p_rules_with_or_without_its_name():
    args = ("-p", "k1:=30.0", "-r", "/command:=/axis/command", "--param", "controller:lambda:=5",
            "-p", "plant:mass:=2.0", "-p", "/controller:regressor:=case2", "-p",
            "gamma:=[1.0, 2.0]")
    assert controller_overrides(args) == {"k1": 30.0, "lambda": 5, "regressor": "case2",
                                          "gamma": [1.0, 2.0]}


@pytest.mark.parametrize("rule", ["k1:=-1.0", "controller:k1:=-1.0"])
def test_a_refused_override_is_reported_before_any_node_starts(rule):
    values = P.load_params_file(config_file("case3.yaml"))
    check_parameters(values)
    with pytest.raises(ValueError, match="the controller would refuse its parameters.*k1"):
        check_parameters(values, ("-p", rule))
