# SPDX-License-Identifier: Apache-2.0
"""The wall-clock reference starts once, however many of the plant's states reach it.

The trajectory starts its reference on the plant's first state and drops that subscription.
But states the executor had already queued can still reach the callback: in one benchmark run
(case 3, 2026-12-23) it started the reference over and over, rclpy warned of eight timers and
more on the node's clock, the trajectory published 20 times its points, and the loop's states
came to the controller 0.2-0.4 s old until the law faulted. Here the callback is handed two
states, as such an executor does.
"""
import pytest
from sensor_msgs.msg import JointState

from ros_harness import node_in_process

pytestmark = pytest.mark.ros


def test_a_second_state_after_the_start_does_not_start_the_reference_again():
    from friction_servo_ros.nodes.trajectory_node import TrajectoryNode
    with node_in_process(TrajectoryNode, "-p", "wait_for_subscribers:=0",
                         "-p", "start_delay:=0.0") as trajectory:
        before = len(list(trajectory.timers))
        trajectory.on_first_state(JointState())
        started, points = trajectory.start_ns, trajectory.health.counts["points_published"]
        assert len(list(trajectory.timers)) == before + 1 and points > 0
        trajectory.on_first_state(JointState())
        assert len(list(trajectory.timers)) == before + 1, "the reference started twice"
        assert trajectory.start_ns == started
        assert trajectory.health.counts["points_published"] == points
