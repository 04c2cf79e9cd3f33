# SPDX-License-Identifier: Apache-2.0
"""``force_source_node``: an open-loop force u(t) in place of the controller.

Answers each state with u(t_k) of its piecewise-linear profile, stamped t_k, so the lockstep
plant advances as under control: the force input of ``identify``'s dynamic experiment. With
``joints``, each joint has its own profile, all in one command. With a robot description,
the arm's holding torque at the measured state is added, as a torque-controlled arm's own
gravity compensation does. Its topics: doc/nodes/force_source_node.md.
"""
from __future__ import annotations

from functools import partial
import sys

import numpy as np
from sensor_msgs.msg import JointState

from .. import arm
from .. import parameters as P
from .axis_node import AxisNode
from .health import Health
from .messages import CommandPublisher, JointIndex, joint_states, stamp_ns
from .qos import LATEST_QOS, LOCKSTEP_QOS
from .spin import run

DROPS = ("dropped_nan", "dropped_wrong_joint", "dropped_empty", "failed_publishes")


class ForceSourceNode(AxisNode):
    def __init__(self):
        super().__init__("force_source", P.FORCE_SOURCE, partial(P.per_joint, P.force_profile))
        v = self.params.values
        self.profiles = self.params.built       # one per joint
        self.body = arm.body(v) if arm.described(v) else None
        self.health = Health(self, DROPS)
        self.joint_index = JointIndex(self.joints)
        qos = LOCKSTEP_QOS if self.lockstep else LATEST_QOS
        self.command_pub = CommandPublisher(self, v, qos)
        self.create_subscription(JointState, v["topics.state"], self.on_state, qos)
        self.get_logger().info(
            "force source: " + ", ".join(f"{len(p.times)} knots over {p.end:g} s"
                                         for p in self.profiles))

    def on_state(self, msg: JointState) -> None:
        state = joint_states(self, msg)
        if state is None:
            return
        t = stamp_ns(msg.header.stamp) / 1e9
        u = [float(profile(t)) for profile in self.profiles]
        if self.body is not None:
            u = (np.array(u) + self.body.holding_torque(*state, self.period)).tolist()
        self.health.send(self.command_pub.publisher, self.command_pub.message(u, msg.header.stamp))
        self.health.counts["cycles"] += 1


def main(args=None) -> int:
    return run(ForceSourceNode, args=args)


if __name__ == "__main__":
    sys.exit(main())
