# SPDX-License-Identifier: Apache-2.0
"""Stamps and the loop's messages: times, the effort command, the axis state read and checked."""
from __future__ import annotations

import math

from rclpy.duration import Duration
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from .. import parameters as P


def time_msg(ns: int):
    from builtin_interfaces.msg import Time
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def period_ns(rate: float) -> int:
    """Return the control period in integer nanoseconds: stamps are exact multiples of it."""
    return round(1e9 / rate)


def acknowledged(publishers, seconds: float) -> bool:
    """Wait up to ``seconds`` for the reliable subscribers to acknowledge; whether all did.

    Each publisher's subscribers must acknowledge all it sent: an exiting process takes its
    writers' history with it.
    """
    timeout = Duration(seconds=seconds)
    return all([publisher.wait_for_all_acked(timeout) for publisher in publishers])


def finite(values) -> bool:
    return all(math.isfinite(v) for v in values)


class CommandPublisher:
    """The effort command in the node's ``command_format``.

    That is a stamped JointState of this joint, or a Float64MultiArray over ``command_joints``
    (ros2_control's group effort controller) with the force at this joint's entry and 0 at the
    others.
    """

    def __init__(self, node, values: dict, qos):
        self.joints = P.joint_order(values, "command_joints")
        self.multi_array = values["command_format"] == "float64_multi_array"
        self.joint, self.frame = values["joint_name"], values["frame_id"]
        self.publisher = node.create_publisher(
            Float64MultiArray if self.multi_array else JointState, values["topics.command"], qos
        )

    def message(self, u: float, stamp):
        if self.multi_array:
            return Float64MultiArray(data=[u if j == self.joint else 0.0 for j in self.joints])
        command = JointState(name=[self.joint], effort=[u])
        command.header.stamp, command.header.frame_id = stamp, self.frame
        return command

    def publish(self, message) -> None:
        self.publisher.publish(message)


def axis_state(node, msg) -> tuple[float, float] | None:
    """Return (x, x') of ``node.joint`` in a JointState, or None if the message is dropped.

    ``node.health`` then counts why (no such joint, no position or velocity, NaN or Inf).
    """
    if node.joint not in msg.name:
        return node.health.count(
            "dropped_wrong_joint", f"state without joint '{node.joint}' dropped"
        )
    i = msg.name.index(node.joint)
    if len(msg.position) <= i or len(msg.velocity) <= i:
        return node.health.count("dropped_empty", "state without position or velocity dropped")
    x, v = msg.position[i], msg.velocity[i]
    if not finite([x, v]):
        return node.health.count("dropped_nan", "state with NaN or Inf dropped")
    return x, v
