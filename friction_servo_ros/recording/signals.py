# SPDX-License-Identifier: Apache-2.0
"""An axis's sampled signals from a bag: the state and the effort commanded for it, by stamp.

What identification reads, and all it reads: ``sensor_msgs/JointState`` on the state topic
(position and velocity of one joint, of however many the message carries) and the command:
the ``effort`` of a JointState, as controller_node and force_source_node publish it by default,
or a ``std_msgs/Float64MultiArray`` as a ros2_control group effort controller takes it (one
value per joint of the group, in ``command_joints`` order). A JointState command is paired with
the state of its stamp; an unstamped array with the state it follows, as the lockstep plant
pairs it (a repeat for a state already answered is left out). Stamps without both are left
out. A bag of any axis that publishes these two works.
"""
from __future__ import annotations

import numpy as np

from ..core.identification import Signals
from .bag import BagError, mcap_file, read_messages


def load_signals(path, joint: str | None = None, state_topic: str = "/joint_states",
                 command_topic: str = "/command", command_joints=None) -> Signals:
    """Signals of ``joint`` (default: the first joint of the first state) from one bag.

    ``command_joints`` is the joint order of a Float64MultiArray command; it may be left out
    when the array holds one value.
    """
    return next(iter(joint_signals(path, None if joint is None else [joint], state_topic,
                                   command_topic, command_joints).values()))


def joint_signals(path, joints=None, state_topic: str = "/joint_states",
                  command_topic: str = "/command", command_joints=None) -> dict[str, Signals]:
    """Signals of each of ``joints`` (default: the first joint of the first state), read at once.

    A robot's bag (one many-joint state and one group command per cycle) gives every joint's.
    """
    states: dict = {}
    commands: dict = {}
    latest = None           # the stamp of the last state, which an unstamped command answers
    indices: dict = {}      # joint -> index in the group command
    for topic, _, msg in read_messages(path, topics=[state_topic, command_topic]):
        if joints is None and topic == state_topic and msg.name:
            joints = [msg.name[0]]
        if joints is None:
            continue
        if topic == command_topic and hasattr(msg, "data"):
            if latest is not None and latest not in commands.get(joints[0], {}):
                for joint in joints:
                    if joint not in indices:
                        indices[joint] = _group_index(path, msg, joint, command_joints)
                    commands.setdefault(joint, {})[latest] = msg.data[indices[joint]]
            continue
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        names = list(msg.name)
        for joint in joints:
            if joint not in names:
                continue
            i = names.index(joint)
            if topic == state_topic and len(msg.position) > i and len(msg.velocity) > i:
                states.setdefault(joint, {})[stamp] = (msg.position[i], msg.velocity[i])
                latest = stamp
            elif topic == command_topic and len(msg.effort) > i:
                commands.setdefault(joint, {})[stamp] = msg.effort[i]
    return {joint: _signals(path, joint, states.get(joint, {}), commands.get(joint, {}),
                            state_topic, command_topic) for joint in joints or [None]}


def _signals(path, joint, states: dict, commands: dict, state_topic, command_topic) -> Signals:
    stamps = sorted(set(states) & set(commands))
    if len(stamps) < 10:
        raise BagError(f"{mcap_file(path)} has {len(stamps)} stamps with both a state on "
                       f"{state_topic} and a command on {command_topic} for joint {joint!r}")
    x, v = np.array([states[s] for s in stamps]).T
    try:
        return Signals(t=np.array(stamps) / 1e9, x=x, v=v,
                       u=np.array([commands[s] for s in stamps]))
    except ValueError as error:
        raise BagError(f"{mcap_file(path)}: {error}") from error


def _group_index(path, msg, joint, command_joints) -> int:
    """Where ``joint``'s effort is in a group command."""
    joints = list(command_joints or ([joint] if len(msg.data) == 1 else []))
    if not joints:
        raise BagError(f"{mcap_file(path)}: the command is a std_msgs/Float64MultiArray of "
                       f"{len(msg.data)} values; give the group's joint order (command_joints)")
    if joint not in joints or len(joints) != len(msg.data):
        raise BagError(f"{mcap_file(path)}: a command of {len(msg.data)} values does not fit the "
                       f"joint order {joints} for joint {joint!r}")
    return joints.index(joint)
