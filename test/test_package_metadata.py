# SPDX-License-Identifier: Apache-2.0
"""What a release needs to agree on: the license everywhere, one version, a ROS changelog."""
import re
import subprocess
import xml.etree.ElementTree as ET

from ros_harness import CONFIG

TOP = CONFIG.parent
SPDX = "# SPDX-License-Identifier: Apache-2.0"


def package_xml():
    return ET.parse(TOP / "package.xml").getroot()


def setup_keyword(name: str) -> str:
    return re.search(rf'\n    {name}="([^"]+)"', (TOP / "setup.py").read_text()).group(1)


def test_one_license_declared_everywhere_and_named_in_license():
    assert package_xml().findtext("license") == setup_keyword("license") == "Apache-2.0"
    assert "Apache-2.0" in (TOP / "LICENSE").read_text()


def sources() -> list[str]:
    """Return the package's Python files: git's list in a checkout, else a source copy's.

    A colcon workspace's src/ may be such a copy, without .git.
    """
    if (TOP / ".git").exists():
        return subprocess.run(["git", "ls-files", "*.py"], cwd=TOP, capture_output=True,
                              text=True, check=True).stdout.split()
    return ["setup.py"] + [str(p.relative_to(TOP)) for folder in
                           ("friction_servo_ros", "test", "launch", "doc")
                           for p in sorted((TOP / folder).rglob("*.py"))]


def test_every_python_source_carries_the_spdx_identifier():
    files = sources()
    assert len(files) > 50
    missing = [f for f in files if SPDX not in (TOP / f).read_text().split("\n")[:2]]
    assert not missing, missing


def test_one_version_and_a_changelog_in_the_ros_format():
    version = package_xml().findtext("version")
    assert setup_keyword("version") == version
    text = (TOP / "CHANGELOG.rst").read_text()
    headers = re.findall(r"\n([^\n]+)\n-{3,}\n", text)
    assert headers[0] == "Forthcoming"
    for header in headers[1:]:       # catkin_generate_changelog's "X.Y.Z (YYYY-MM-DD)"
        number, = re.fullmatch(r"(\d+\.\d+\.\d+) \(\d{4}-\d{2}-\d{2}\)", header).groups()
        assert tuple(map(int, number.split("."))) <= tuple(map(int, version.split(".")))
