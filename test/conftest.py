# SPDX-License-Identifier: Apache-2.0
"""What the tests share: the observer, the default axis identified, the markers' meaning.

Markers are registered in pyproject.toml. ``ros``: the test starts the package's nodes or a
DDS participant (ros_harness); ``make test-fast`` runs the rest, the ROS-free suite.
``slow``: tens of seconds without a node (``make test-fast`` and ``make colcon`` leave these out).
``install``: what differs on a ROS install (the layout, the executables, launch, one recorded
run); ``make colcon`` runs those and the ROS-free suite in a colcon workspace.
``observe(topic, ...)``: the topics the ``observer`` records besides ``controller_state``
(a module sets it for all its tests with ``pytestmark``).
``nominal_identification``: both experiments on the default axis through the core, and the
fits, once for all the tests that read them.
"""
import sys

import pytest

from shared_memory import remove_zombies

TYPES = {
    "controller_state": "sensor_msgs.msg.JointState",
    "joint_states": "sensor_msgs.msg.JointState",
    "/diagnostics": "diagnostic_msgs.msg.DiagnosticArray",
}


def pytest_configure(config):
    """Before any test (and once, not in each xdist worker): Fast DDS's files of dead processes.

    Killed processes of earlier runs on the machine leave them, and later participants meet
    their dead ports (shared_memory.py).
    """
    if not hasattr(config, "workerinput"):
        remove_zombies()


@pytest.fixture(autouse=True)
def no_node_outlives_its_test():
    """Fail a test that leaves one of its nodes running, and stop the node.

    Its own session outlives the test, and the next test of this worker runs in the same
    domain: beside nodes left over from a run killed midway, a plant took commands from the
    old controller as well as its own.
    """
    harness = sys.modules.get("ros_harness")
    before = len(harness.NodeProcess.STARTED) if harness else 0
    yield
    harness = sys.modules.get("ros_harness")
    if harness is None:
        return
    started = harness.NodeProcess.STARTED[before:]
    del harness.NodeProcess.STARTED[before:]
    left = [process for process in started if process.running()]
    for process in left:
        process.stop()
    assert not left, f"the test left running: {', '.join(p.name for p in left)}"


@pytest.fixture
def observer(request):
    """Yield a test-side node that records ``controller_state`` and the ``observe`` topics."""
    from importlib import import_module

    from ros_harness import Observer
    marker = request.node.get_closest_marker("observe")
    obs = Observer()
    for topic in ("controller_state", *(marker.args if marker else ())):
        module, name = TYPES[topic].rsplit(".", 1)
        obs.record(getattr(import_module(module), name), topic)
    yield obs
    obs.close()


@pytest.fixture(scope="session")
def nominal_identification():
    """Return ``identify_offline`` of the default axis: (identification, (static, dynamic))."""
    from friction_servo_ros import identify as I
    return I.identify_offline({})
