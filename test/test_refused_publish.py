# SPDX-License-Identifier: Apache-2.0
"""A message the middleware refuses is a lost sample, not the end of the node.

A reliable writer whose history is full of what a slow subscriber has not acknowledged (a
recorder behind on a loaded machine) refuses to publish: "cannot publish data". The controller
raised it out of its state callback and died, mid-run: 6 of 10 wall-clock runs of nn.yaml at
5 kHz ended so (`make bench-wall`). The plant already counted such a message and went on; the
controller, the trajectory and the force source now do the same, through ``Health.send``.
"""
import gc
from types import SimpleNamespace

import numpy as np
import pytest
import rclpy
from rclpy._rclpy_pybind11 import RCLError

pytestmark = pytest.mark.ros

REFUSED = "Failed to publish: cannot publish data, at /project/src/rmw_publish.cpp:68"


class RefusingPublisher:
    """A publisher whose writer is full: every publish raises what rclpy raises then."""

    def __init__(self, topic_name: str):
        self.topic_name = topic_name
        self.refused = 0

    def publish(self, msg) -> None:
        self.refused += 1
        raise RCLError(REFUSED)

    def get_subscription_count(self) -> int:
        return 1        # a listener, so that the controller's state is published


@pytest.fixture
def controller():
    """Yield an active controller node in this process, on the wall clock."""
    from friction_servo_ros.nodes.controller_node import ControllerNode

    import ros_harness  # noqa: F401  (this process's own ROS_DOMAIN_ID, localhost only)
    rclpy.init(args=["controller_node", "--ros-args", "-p", "lockstep:=false",
                     "-p", "u_max:=100.0"])
    try:
        node = ControllerNode()
        node.trigger_configure()
        node.trigger_activate()
        assert node.active
        yield node
        # the wall clock's cycles keep the collector out while active: give it back, as a
        # deactivated controller does, to the other tests of this process
        node.trigger_deactivate()
        node.trigger_cleanup()
        assert gc.isenabled()
        node.destroy_node()
    finally:
        rclpy.shutdown()


def test_a_controller_whose_command_and_state_are_refused_counts_them_and_cycles_on(controller):
    command, state = RefusingPublisher("/command"), RefusingPublisher("/controller_state")
    controller.command_pub.publisher = command
    controller.state_pubs = [state]
    reference = (np.array([0.1]), np.zeros(1), np.zeros(1))
    for k in range(3):
        controller.cycle(k * 1_000_000, (np.zeros(1), np.zeros(1)), reference)
    assert (command.refused, state.refused) == (3, 3)
    assert controller.health.counts["failed_publishes"] == 6
    assert controller.health.counts["cycles"] == 3
    assert not controller.halted


def test_health_send_counts_a_refused_message_and_passes_any_other_error():
    from friction_servo_ros.nodes.health import Health
    warnings = []
    node = SimpleNamespace(
        create_publisher=lambda *_: None, create_timer=lambda *_, **__: None,
        get_logger=lambda: SimpleNamespace(warning=warnings.append))
    health = Health(node)
    assert health.send(RefusingPublisher("/joint_states"), None) is False
    assert health.counts["failed_publishes"] == 1
    assert warnings and "/joint_states: Failed to publish" in warnings[0]
    sent = []
    assert health.send(SimpleNamespace(publish=sent.append, topic_name="/x"), "m") is True
    assert sent == ["m"]

    def broken(msg):
        raise TypeError("not a message")
    with pytest.raises(TypeError):      # a bug is not a lost sample
        health.send(SimpleNamespace(publish=broken, topic_name="/x"), "m")
