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
    """The effort command in the node's ``command_format``, for the node's joints.

    That is a stamped JointState of those joints, or a Float64MultiArray over
    ``command_joints`` (ros2_control's group effort controller) with each joint's force at its
    entry and 0 at the others.
    """

    def __init__(self, node, values: dict, qos):
        self.joints = P.joint_names(values)
        self.order = P.joint_order(values, "command_joints")
        self.multi_array = values["command_format"] == "float64_multi_array"
        self.frame = values["frame_id"]
        # where each command_joints entry takes its force from: a joint's index, or none (0)
        self._entries = [self.joints.index(j) if j in self.joints else -1 for j in self.order]
        self.publisher = node.create_publisher(
            Float64MultiArray if self.multi_array else JointState, values["topics.command"], qos
        )

    def message(self, u, stamp):
        """Return the command of the forces ``u``, one per joint in joint order."""
        u = [float(f) for f in u]
        if self.multi_array:
            return Float64MultiArray(data=[u[i] if i >= 0 else 0.0 for i in self._entries])
        command = JointState(name=self.joints, effort=u)
        command.header.stamp, command.header.frame_id = stamp, self.frame
        return command


class JointIndex:
    """Where the node's joints are in the messages it takes, looked up once per name list.

    A robot's joint_states carries the same names in the same order in every message; its
    indices are found once, not per joint per cycle.
    """

    def __init__(self, joints: list[str]):
        self.joints = joints
        self._names: list[str] | None = None
        self._indices: list[int] | None = None

    def __call__(self, names) -> list[int] | None:
        """Return each joint's index in ``names``, or None when one of them is missing."""
        names = list(names)
        if names != self._names:
            self._names = names
            self._indices = ([names.index(j) for j in self.joints]
                             if all(j in names for j in self.joints) else None)
        return self._indices

    def missing(self, names) -> str:
        """Return the joints not in ``names``, quoted, for the warning of a dropped message."""
        return ", ".join(repr(j) for j in self.joints if j not in names)


def joint_states(node, msg):
    """Return (x, x') of ``node``'s joints in a JointState, each a tuple in joint order.

    None if the message is dropped; ``node.health`` then counts why (a joint missing, no
    position or velocity, NaN or Inf).
    """
    indices = node.joint_index(msg.name)
    if indices is None:
        return node.health.count("dropped_wrong_joint", "state without joint "
                                 f"{node.joint_index.missing(msg.name)} dropped")
    last = max(indices)
    if len(msg.position) <= last or len(msg.velocity) <= last:
        return node.health.count("dropped_empty", "state without position or velocity dropped")
    x = tuple(msg.position[i] for i in indices)
    v = tuple(msg.velocity[i] for i in indices)
    if not (finite(x) and finite(v)):
        return node.health.count("dropped_nan", "state with NaN or Inf dropped")
    return x, v
