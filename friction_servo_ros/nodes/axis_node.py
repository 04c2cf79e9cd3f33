# SPDX-License-Identifier: Apache-2.0
"""The base of the loop's nodes: their parameters, and what the common part fixes for the run."""
from __future__ import annotations

from rclpy.node import Node

from .. import parameters as P
from .messages import period_ns
from .node_parameters import ParameterGate


class AxisNode(Node):
    """A node of the loop (plant, trajectory, controller), with its parameters declared.

    They are declared from its table (which starts with P.COMMON), and the common part fixes
    what holds for the whole run. A subclass that is also a LifecycleNode (the controller) gets
    its lifecycle interface.
    """

    def __init__(self, name: str, table, build, build_now: bool = True):
        super().__init__(name)
        self.params = ParameterGate(self, table, build, build_now)
        v = self.params.values
        self.joint, self.frame, self.lockstep = v["joint_name"], v["frame_id"], v["lockstep"]
        self.joints = P.joint_names(v)   # joint_name alone, or a group's joints
        self.period_ns = period_ns(v["rate"])
        self.period = self.period_ns / 1e9
        self.exit_status = None       # set to end the run (see run())
