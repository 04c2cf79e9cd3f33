# SPDX-License-Identifier: Apache-2.0
"""The manual builds with rosdoc2, as index.ros.org builds it, without one warning.

``python test/test_docs.py DIR`` (``make docs``) builds it into DIR and prints where the landing
page is; the test builds it into a scratch folder. rosdoc2 runs Sphinx on doc/ (its conf.py:
MyST pages, nitpicky, no intersphinx, so nothing is fetched) and sphinx-apidoc on the package.
"""
import os
from pathlib import Path
import re
import shutil
import subprocess
import sys

import pytest

TOP = Path(__file__).resolve().parent.parent
# one worker for the module: its tests share the manual a module fixture builds
pytestmark = pytest.mark.xdist_group("test_docs")
PROBLEM = re.compile(r"\b(WARNING|ERROR|CRITICAL)\b")


def build(folder: Path) -> tuple[Path, list[str]]:
    """Build into ``folder``; return (the landing page, the log's warning and error lines)."""
    rosdoc2 = shutil.which("rosdoc2", path=str(Path(sys.executable).parent))
    if rosdoc2 is None:
        raise FileNotFoundError("rosdoc2 is not installed beside this Python")
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    # rosdoc2 runs sphinx-apidoc and sphinx-build from PATH; autodoc imports the package as
    # this Python does (on a colcon workspace through PYTHONPATH)
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}:{os.environ.get('PATH', '')}"}
    done = subprocess.run(
        [rosdoc2, "build", "--package-path", str(TOP), "--output-directory", str(folder / "out"),
         "--doc-build-directory", str(folder / "build"),
         "--cross-reference-directory", str(folder / "xref")],
        capture_output=True, text=True, env=env, timeout=600)
    log = done.stdout + done.stderr
    (folder / "rosdoc2.log").write_text(log)
    if done.returncode:
        raise RuntimeError(f"rosdoc2 failed ({done.returncode}):\n{log[-3000:]}")
    return folder / "out" / "friction_servo_ros" / "index.html", [
        line for line in log.splitlines() if PROBLEM.search(line)]


@pytest.fixture(scope="module")
def manual(tmp_path_factory):
    """Build the manual once for the module: (the landing page, the build's problems)."""
    if shutil.which("rosdoc2", path=str(Path(sys.executable).parent)) is None:
        pytest.skip("rosdoc2 is not installed here (requirements.txt pins it for the .venv)")
    return build(tmp_path_factory.mktemp("manual"))


def test_the_manual_builds_without_a_warning(manual):
    index, problems = manual
    assert not problems, "\n".join(problems)
    landing = index.read_text()
    pages = ["install", "tutorial", "nodes", "tuning", "ros2_control", "parameters", "study",
             "identification", "model_based", "robustness", "theory", "testing",
             "development", "benchmarks", "api"]
    for page in pages:
        assert f'href="{page}.html"' in landing, page
        assert (index.parent / f"{page}.html").is_file(), page
    for node in ("controller_node", "plant_node", "trajectory_node", "recorder_node",
                 "replay_node", "force_source_node"):
        assert f'href="nodes/{node}.html"' in landing, node
    parameters = (index.parent / "parameters.html").read_text()
    assert "engage.duration" in parameters and "following_error_limit" in parameters
    api = (index.parent / "friction_servo_ros.core.controller.html").read_text()
    assert "law_step" in api and "ControllerConfig" in api
    assert 'src="_images/main-job-error.png"' in landing and "runs the tests" in landing


def test_the_pages_as_a_reader_sees_them_show_their_figures_and_tables(manual):
    """Rendered at 1280 px in headless Chromium (test/docs_check.py, make docs-check)."""
    from docs_check import CHROMIUM, check
    if CHROMIUM is None:
        pytest.skip("no chromium here (apt-get install chromium); make docs-check needs it")
    shown, problems = check(manual[0])
    assert not problems, "\n".join(problems)
    assert len(shown["parameters.html"]["tables"]) >= 6
    reference = (manual[0].parent / "parameters.html").read_text()
    assert "declared as &lt;joint&gt;.&lt;name&gt;" in reference     # not dropped as a tag


if __name__ == "__main__":
    landing, found = build(Path(sys.argv[1]).resolve())
    print("\n".join(found), file=sys.stderr)
    print(f"manual: {landing}" + (f" ({len(found)} warnings)" if found else ""))
    sys.exit(1 if found else 0)
