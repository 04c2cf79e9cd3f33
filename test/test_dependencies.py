# SPDX-License-Identifier: Apache-2.0
"""Every module the package imports is declared, for rosdep (package.xml) and for pip (setup.py).

A ROS user gets the package's dependencies from ``rosdep install``, which reads package.xml, and
from pip for what has no rosdep key; a module imported but declared nowhere is a
ModuleNotFoundError on the first machine that lacks it. The imports are read from the source
(every ``import`` and ``from ... import``, also those inside functions), so a new one fails this
test until it is declared, and a declaration that nothing imports any more fails it too.
"""
import ast
from pathlib import Path
import sys
import xml.etree.ElementTree as ET

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "friction_servo_ros"
# Imported modules that are not ROS packages: (rosdep key or None where rosdistro has none,
# pip requirement). A ROS package's module is the package's name, declared under that name.
NOT_ROS = {
    "numpy": ("python3-numpy", "numpy"),
    "scipy": ("python3-scipy", "scipy"),
    "yaml": ("python3-yaml", "PyYAML"),
    "matplotlib": ("python3-matplotlib", "matplotlib"),
    "mcap": (None, "mcap"),
    "mcap_ros2": (None, "mcap-ros2-support"),
    "numba": (None, "numba"),
    "distributed": (None, "distributed"),
    "pyarrow": (None, "pyarrow"),
    "pinocchio": ("pinocchio", "pin"),
    "pytest": ("python3-pytest", "pytest"),
    "rosbags": (None, "rosbags"),
}
# Declared though no module imports them (rosdep key or pip requirement), and why.
NOT_IMPORTED: dict[str, str] = {
    "python3-pytest-timeout": "a pytest plugin: pytest loads it for pyproject.toml's timeout",
    "pytest-timeout": "the same plugin, from pip",
    "example-robot-data": "robots' URDFs, data the tests read (test/test_other_robots.py)",
}


def imported_modules(paths) -> dict[str, set[str]]:
    """Top-level third-party modules imported by ``paths``: {module: files importing it}."""
    local = {path.stem for path in paths}          # test helpers import one another
    found: dict[str, set[str]] = {}
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            for name in names:
                found.setdefault(name.split(".")[0], set()).add(str(path.relative_to(ROOT)))
    return {module: files for module, files in found.items()
            if module not in sys.stdlib_module_names and module != PACKAGE and module not in local}


def package_xml() -> dict[str, set[str]]:
    """{tag: names} of package.xml's dependency tags."""
    root = ET.parse(ROOT / "package.xml").getroot()
    tags: dict[str, set[str]] = {}
    for element in root:
        if element.tag.endswith("depend"):
            tags.setdefault(element.tag, set()).add(element.text.strip())
    return tags


def setup_requirements() -> tuple[set[str], dict[str, set[str]]]:
    """install_requires and extras_require, read from setup.py's setup() call as written."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    call = next(node for node in ast.walk(tree) if isinstance(node, ast.Call)
                and getattr(node.func, "id", None) == "setup")
    keywords = {k.arg: ast.literal_eval(k.value) for k in call.keywords
                if k.arg in ("install_requires", "extras_require")}
    return set(keywords["install_requires"]), {
        k: set(v) for k, v in keywords["extras_require"].items()
    }


def sources(*folders) -> list[Path]:
    return sorted(p for folder in folders for p in (ROOT / folder).rglob("*.py"))


def undeclared(modules: dict, ros_tags: set[str], pip: set[str]) -> list[str]:
    missing = []
    for module, files in sorted(modules.items()):
        rosdep, requirement = NOT_ROS.get(module, (module, None))
        if rosdep is not None and rosdep not in ros_tags:
            missing.append(f"{module} (imported by {sorted(files)}): no <depend> on {rosdep}")
        if requirement is not None and requirement not in pip:
            missing.append(
                f"{module} (imported by {sorted(files)}): {requirement} not in setup.py"
            )
    return missing


def test_every_module_the_package_imports_is_declared():
    xml = package_xml()
    runtime = xml.get("depend", set()) | xml.get("exec_depend", set())
    install, extras = setup_requirements()
    modules = imported_modules(sources(PACKAGE, "launch"))
    assert {"rclpy", "mcap", "mcap_ros2", "matplotlib", "launch_ros"} <= set(modules)
    assert undeclared(modules, runtime, install | extras["fast"]) == []


def test_every_module_the_tests_import_is_declared():
    xml = package_xml()
    declared = (
        xml.get("depend", set()) | xml.get("exec_depend", set()) | xml.get("test_depend", set())
    )
    install, extras = setup_requirements()
    modules = imported_modules(sources("test"))
    assert {"pytest", "rosbags", "rclpy"} <= set(modules)
    assert undeclared(modules, declared, install | extras["test"]) == []


def test_nothing_is_declared_that_nothing_imports():
    xml = package_xml()
    modules = imported_modules(sources(PACKAGE, "launch", "test"))
    rosdep_keys = {NOT_ROS.get(m, (m, None))[0] for m in modules}
    requirements = {NOT_ROS[m][1] for m in modules if m in NOT_ROS}
    install, extras = setup_requirements()
    stale_xml = set().union(*xml.values()) - rosdep_keys - set(NOT_IMPORTED)
    stale_pip = (install | set().union(*extras.values())) - requirements - set(NOT_IMPORTED)
    assert (stale_xml, stale_pip) == (set(), set())


def test_the_check_sees_imports_inside_functions_and_skips_the_standard_library(tmp_path):
    source = ROOT / "test" / "_probe_imports.py"
    source.write_text("import os\nfrom json import loads\n\ndef late():\n"
                      "    from mcap_ros2.decoder import DecoderFactory\n    import numba.core\n")
    try:
        assert set(imported_modules([source])) == {"mcap_ros2", "numba"}
        assert undeclared(imported_modules([source]), set(), set()) == [
            "mcap_ros2 (imported by ['test/_probe_imports.py']): mcap-ros2-support not in "
            "setup.py",
            "numba (imported by ['test/_probe_imports.py']): numba not in setup.py",
        ]
    finally:
        source.unlink()
