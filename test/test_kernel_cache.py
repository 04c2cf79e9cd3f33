# SPDX-License-Identifier: Apache-2.0
"""numba's disk cache of a kernel must not outlive a change to a kernel it calls.

numba keys a cached kernel on its own source file and bytecode only: a kernel that calls one of
another module, changed since, would load the old machine code (numba's docs say so), and the
plant or the law would silently run yesterday's arithmetic after an upgrade or an edit in a
colcon workspace. ``kernel`` adds the sources beside the kernel's file to its key.
"""
import os
from pathlib import Path
import subprocess
import sys
import textwrap

import pytest

from friction_servo_ros.core import jit

pytestmark = pytest.mark.skipif(not jit.AVAILABLE, reason="numba is not installed")

SOURCE = Path(__file__).resolve().parents[1]


def run(package: Path) -> str:
    """Call the caller kernel of ``package`` in a fresh interpreter; return what it printed."""
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join([str(package.parent),
                                                                 str(SOURCE)])}
    environment.pop("NUMBA_CACHE_DIR", None)        # the cache beside the sources, as installed
    done = subprocess.run([sys.executable, "-c", "from kernels.caller import twice; "
                           "print(twice(1.0), sum(twice.stats.cache_hits.values()))"],
                          capture_output=True, text=True, env=environment, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


def test_a_cached_kernel_is_compiled_again_when_a_kernel_it_calls_changes(tmp_path):
    package = tmp_path / "kernels"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "caller.py").write_text(textwrap.dedent("""\
        from friction_servo_ros.core.jit import kernel

        from .callee import gain


        @kernel
        def twice(x):
            return 2.0 * gain(x)
        """))
    callee = package / "callee.py"
    callee.write_text("from friction_servo_ros.core.jit import kernel\n\n\n"
                      "@kernel\ndef gain(x):\n    return 3.0 * x\n")
    value, hits = run(package)
    assert (value, hits) == ("6.0", "0")
    value, hits = run(package)
    assert (value, hits) == ("6.0", "1")      # the cache works: loaded, not compiled
    callee.write_text(callee.read_text().replace("3.0 * x", "5.0 * x"))
    assert run(package)[0] == "10.0"
