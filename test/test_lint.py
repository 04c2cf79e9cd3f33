# SPDX-License-Identifier: Apache-2.0
"""Lint and types, as the ament_python templates run flake8 and pep257 from the test suite.

ruff applies the rules of ament_flake8 and ament_pep257 (pyproject.toml says which); mypy checks
core/, the algorithms. Where a tool is not installed (a ROS install's rosdep brings neither),
its test is skipped, saying so.
"""
import importlib.util
from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]


def tool(module: str) -> list[str]:
    if importlib.util.find_spec(module) is None:
        pytest.skip(f"{module} is not installed here")
    return [sys.executable, "-m", module]


def test_ruff_finds_nothing():
    done = subprocess.run([*tool("ruff"), "check", "--no-cache", "."], cwd=ROOT,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


def test_mypy_finds_nothing_in_core():
    # incremental: its cache (.mypy_cache) is checked against the sources and rebuilt for what
    # changed, so a warm run takes a second and a cold one what --no-incremental takes
    done = subprocess.run([*tool("mypy")], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
