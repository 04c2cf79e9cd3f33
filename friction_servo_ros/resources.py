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


def read_description(source: str) -> str:
    """Return the URDF text of ``source``: a path, a ``package://`` or ``file://`` URI.

    ``package://pkg/rest`` resolves through the ament index, as robot_state_publisher's launch
    files and every viewer do; this package's own files are found without one too (the .venv).
    """
    from .core.rigid_body import RobotDescriptionError  # Pinocchio, only where a robot is read
    if source.startswith("package://"):
        package, _, rest = source[len("package://"):].partition("/")
        path = _package_file(package, rest)
    else:
        path = Path(source[len("file://"):] if source.startswith("file://") else source)
    try:
        return path.read_text()
    except OSError as error:
        raise RobotDescriptionError(f"cannot read the robot description {source}: "
                                    f"{error.strerror}") from None


def _package_file(package: str, rest: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    from .core.rigid_body import RobotDescriptionError
    try:
        return Path(get_package_share_directory(package)) / rest
    except (PackageNotFoundError, OSError):     # OSError: no AMENT_PREFIX_PATH at all
        if package == PACKAGE:
            for base in share_candidates():
                if (base / rest).is_file():
                    return base / rest
        raise RobotDescriptionError(f"package://{package}/{rest}: no package {package!r} on "
                                    "the ament index (AMENT_PREFIX_PATH)") from None
