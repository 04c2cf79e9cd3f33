"""An axis's sampled signals from a bag: the state and the effort commanded for it, by stamp.

What identification reads, and all it reads: ``sensor_msgs/JointState`` on the state topic
(position and velocity of one joint, of however many the message carries) and the command
(``effort`` of a JointState, as controller_node and force_source_node publish it). A command is
paired with the state of the same stamp, the state it answered; stamps without both are left
out. A bag of any axis that publishes these two works.
"""
from __future__ import annotations

import numpy as np

from ..core.identification import Signals
from .bag import BagError, mcap_file, read_messages


def load_signals(path, joint: str | None = None, state_topic: str = "/joint_states",
                 command_topic: str = "/command") -> Signals:
    """Signals of ``joint`` (default: the first joint of the first state) from one bag."""
    states, commands = {}, {}
    for topic, _, msg in read_messages(path, topics=[state_topic, command_topic]):
        if joint is None and topic == state_topic and msg.name:
            joint = msg.name[0]
        if joint is None or joint not in msg.name:
            continue
        i = list(msg.name).index(joint)
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if topic == state_topic and len(msg.position) > i and len(msg.velocity) > i:
            states[stamp] = (msg.position[i], msg.velocity[i])
        elif topic == command_topic and len(msg.effort) > i:
            commands[stamp] = msg.effort[i]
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
