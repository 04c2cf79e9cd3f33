# SPDX-License-Identifier: Apache-2.0
"""The suite's workers keep the tests of one ``xdist_group`` on one worker.

The modules that share runs in a session fixture (the lockstep runs, the identification, the
comparison, the truncated bag) are each one group, so that their runs are made once. pytest
9.2 ignores how pytest-xdist 3.8.0 named the groups (``item._nodeid``), and with those two
every such fixture was made on both workers: 60 s twice for the lockstep runs alone.
"""
import os
import subprocess
import sys

import pytest

pytest.importorskip("xdist")

SUITE = '''
import os
import pytest

pytestmark = pytest.mark.xdist_group("shared")


@pytest.fixture(scope="session")
def runs():
    with open(os.environ["MADE"], "a") as made:
        made.write(os.environ["PYTEST_XDIST_WORKER"] + " ")


@pytest.mark.parametrize("i", range(4))
def test_grouped(i, runs):
    pass


@pytest.mark.parametrize("i", range(8))
def test_free(i):
    pass
'''


def test_a_group_s_session_fixture_is_made_once_on_two_workers(tmp_path):
    (tmp_path / "test_grouped.py").write_text(SUITE)
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-n", "2", "--dist", "loadgroup", "-q",
         "-p", "no:cacheprovider", str(tmp_path)],
        capture_output=True, text=True, cwd=tmp_path, timeout=120,
        env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1", "MADE": str(tmp_path / "made")})
    assert done.returncode == 0, done.stdout + done.stderr
    assert len((tmp_path / "made").read_text().split()) == 1
