# SPDX-License-Identifier: Apache-2.0
"""When the wall-clock plant's run starts: once its controller listens, not a viewer.

The plant started when its state topic had ``wait_for_subscribers`` subscriptions. On the wall
clock the trajectory subscribes to it too (it starts the reference on the plant's first
state), as may a viewer or a test's observer: any of them started the axis. In one CI run the
controller, discovered late, then heard its first state a second into the reference, and met
it moving with the axis at rest. Here the plant is ticked by hand while the others come.
"""
import time

import pytest
import rclpy
from sensor_msgs.msg import JointState

from ros_harness import plant_in_process

pytestmark = pytest.mark.ros


def matched(count, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while count() < 1:
        assert time.monotonic() < deadline, "never matched"
        time.sleep(0.01)


def test_the_wall_clock_plant_starts_when_its_controller_listens_not_a_viewer():
    with plant_in_process("-p", "wait_for_subscribers:=1") as plant:
        viewer = rclpy.create_node("viewer")
        viewer.create_subscription(JointState, "joint_states", lambda _: None, 1)
        matched(plant.state_pub.get_subscription_count)
        for _ in range(5):
            plant.clock.tick()
        assert plant.k == 0, "the plant started for a viewer of its state"
        controller = rclpy.create_node("controller")
        controller.create_subscription(JointState, "joint_states", lambda _: None, 1)
        controller.create_publisher(JointState, "command", 1)
        matched(plant.command_sub.get_publisher_count)
        plant.clock.tick()
        assert plant.k == 1
        viewer.destroy_node()
        controller.destroy_node()


def test_without_a_wait_the_wall_clock_plant_starts_at_once():
    with plant_in_process("-p", "wait_for_subscribers:=0") as plant:
        plant.clock.tick()
        assert plant.k == 1
