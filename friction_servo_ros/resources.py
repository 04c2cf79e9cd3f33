# SPDX-License-Identifier: Apache-2.0
"""Where the package's data files (config/) are: the source tree, or <prefix>/share installed."""

from __future__ import annotations

import os
from pathlib import Path
import sys

PACKAGE = "friction_servo_ros"


def share_candidates():
    source = Path(__file__).resolve().parents[1]
    yield source                      # a source checkout or an editable install
    yield Path(sys.prefix) / "share" / PACKAGE
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            yield Path(prefix) / "share" / PACKAGE


def config_dir() -> Path:
    """Return the directory with the paper's parameter files and study.yaml."""
    for base in share_candidates():
        if (base / "config" / "study.yaml").is_file():
            return base / "config"
    raise FileNotFoundError(f"no config/study.yaml of {PACKAGE} in the source tree, "
                            f"{sys.prefix}/share/{PACKAGE} or AMENT_PREFIX_PATH")


def config_file(name: str) -> Path:
    """Return a config file by bare name (``nn.yaml``) or as a path."""
    path = Path(name)
    return path if path.is_file() else config_dir() / name
