# SPDX-License-Identifier: Apache-2.0
"""``experiment`` starts its nodes with ``python -m``: they import the command's own package.

Never a ``friction_servo_ros`` that happens to be in the working directory.
"""
import os
from pathlib import Path
import subprocess
import sys

import friction_servo_ros
from friction_servo_ros.commands.experiment import same_package_environment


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
