# SPDX-License-Identifier: Apache-2.0
"""The line every benchmark prints first: when, on what, at which commit, by which command.

doc/benchmarks.md quotes the benchmarks' output with this line, so that each figure there says
where it comes from and how to measure it again.
"""
from datetime import datetime, timezone
import os
from pathlib import Path
import platform
import subprocess
import sys

TOP = Path(__file__).resolve().parent.parent


def commit() -> str:
    """Return the commit of the tree measured, with ``-dirty`` for uncommitted changes."""
    try:
        return subprocess.run(["git", "describe", "--always", "--dirty", "--abbrev=7"], cwd=TOP,
                              capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"


def header() -> str:
    script = Path(sys.argv[0]).resolve()
    command = " ".join([script.relative_to(TOP).as_posix() if script.is_relative_to(TOP)
                        else sys.argv[0], *sys.argv[1:]])
    return (f"measured {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC on {platform.node()} "
            f"({os.cpu_count()} cores, {platform.machine()}, Python {platform.python_version()})"
            f" at commit {commit()}: python {command}")
