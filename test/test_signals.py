# SPDX-License-Identifier: Apache-2.0
"""What identification reads from a bag: a JointState command, or a group effort command.

The ros2_control group effort controller's unstamped Float64MultiArray is paired with the state
it follows.
"""
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from friction_servo_ros.recording.bag import BagError, BagWriter
from friction_servo_ros.recording.signals import load_signals

STATE_JOINTS = ["base", "axis", "wrist"]  # the axis among others, as joint_state_broadcaster
GROUP = ["wrist", "axis", "base"]                  # the effort controller's own order
K = 40
ARRAY = "std_msgs/msg/Float64MultiArray"


def state(k: int) -> JointState:
    msg = JointState(name=STATE_JOINTS, position=[0.0, np.sin(k / 10), 1.0],
                     velocity=[0.0, np.cos(k / 10), 0.0])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
    return msg


def effort(k: int) -> float:
    return 0.5 * k - 3.0


def write_bag(path, command_type: str, command_of) -> None:
    """Write a bag in a lockstep run's order: each state, then its command.

    The plant offers state 5 twice before its command comes, and the controller repeats its
    answer to state 9.
    """
    bag = BagWriter(path)
    bag.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    bag.add_topic("/command", command_type)
    t = 0
    for k in range(K):
        for _ in range(2 if k == 5 else 1):
            t += 1
            bag.write("/joint_states", serialize_message(state(k)), t)
        for _ in range(2 if k == 9 else 1):
            t += 1
            bag.write("/command", serialize_message(command_of(k)), t)
    bag.close()


def group_command(k: int) -> Float64MultiArray:
    return Float64MultiArray(data=[0.0, effort(k), 0.0])


def joint_state_command(k: int) -> JointState:
    msg = JointState(name=["axis"], effort=[effort(k)])
    msg.header = state(k).header
    return msg


def test_a_group_command_is_the_effort_of_the_state_it_follows(tmp_path):
    write_bag(tmp_path / "group", ARRAY, group_command)
    write_bag(tmp_path / "joint_state", "sensor_msgs/msg/JointState", joint_state_command)
    group = load_signals(tmp_path / "group", "axis", command_joints=GROUP)
    stamped = load_signals(tmp_path / "joint_state", "axis")
    np.testing.assert_array_equal(group.u, [effort(k) for k in range(K)])
    np.testing.assert_array_equal(group.x, [np.sin(k / 10) for k in range(K)])
    for signal in "txvu":
        np.testing.assert_array_equal(getattr(group, signal), getattr(stamped, signal))


def test_a_group_command_needs_its_joint_order(tmp_path):
    write_bag(tmp_path / "group", ARRAY, group_command)
    with pytest.raises(
        BagError, match="Float64MultiArray of 3 values; give the group's joint order"
    ):
        load_signals(tmp_path / "group", "axis")
    with pytest.raises(BagError, match="does not fit the joint order"):
        load_signals(tmp_path / "group", "axis", command_joints=["axis", "base"])
    # a group of this joint alone needs no order
    write_bag(tmp_path / "single", ARRAY, lambda k: Float64MultiArray(data=[effort(k)]))
    np.testing.assert_array_equal(load_signals(tmp_path / "single", "axis").u,
                                  [effort(k) for k in range(K)])
