# SPDX-License-Identifier: Apache-2.0
"""``replay_node``: republishes a recorded bag's topics with their recorded timing.

    replay_node --ros-args -p bag:=runs/nn-.../bag [-p speed:=0.5] [-p topics:="[/reference]"]

The exact recorded bytes, at the recorded log times scaled by ``speed``; ``/reference`` alone
drives a live controller and plant. Its behaviour: doc/nodes/replay_node.md.
"""
from __future__ import annotations

import sys
import time

from rclpy.clock import Clock
from rclpy.node import Node

from .. import parameters as P
from ..recording.bag import BagError, read_raw
from .messages import acknowledged
from .node_parameters import ParameterGate
from .qos import LOCKSTEP_QOS, REFERENCE_QOS
from .recorder_node import message_class
from .spin import run

TICK = 0.001    # s of wall time between looks at the schedule


class ReplayNode(Node):
    def __init__(self):
        super().__init__("replay")
        self.params = ParameterGate(self, P.REPLAY, lambda values: values)
        v = self.params.values
        selected = {t if t.startswith("/") else f"/{t}" for t in v["topics"]}
        try:
            self.schedule = [m for m in read_raw(v["bag"]) if m[0] in selected]
        except BagError as error:
            raise ValueError(str(error)) from error
        if not self.schedule:
            raise ValueError(f"nothing to replay from {v['bag']} on {', '.join(sorted(selected))}")
        self.schedule.sort(key=lambda m: m[2])
        self.publishers_by_topic = {}
        for topic, type_name, _, _ in self.schedule:
            if topic not in self.publishers_by_topic:
                self.publishers_by_topic[topic] = self.create_publisher(
                    message_class(type_name), topic,
                    REFERENCE_QOS if topic == "/reference" else LOCKSTEP_QOS)
        self.next = 0
        self.first_log = self.schedule[0][2]
        self.start = None
        self.exit_status = None
        self.create_timer(TICK, self.tick, clock=Clock())
        self.get_logger().info(f"replaying {len(self.schedule)} messages on "
                               f"{', '.join(self.publishers_by_topic)} at {v['speed']:g}x" + (
                                   f", once each has {v['wait_for_subscribers']} subscribers"
                                   if v["wait_for_subscribers"] else ""))

    def tick(self) -> None:
        v = self.params.values
        if self.start is None:
            if any(p.get_subscription_count() < v["wait_for_subscribers"]
                   for p in self.publishers_by_topic.values()):
                return
            self.start = time.monotonic() + v["start_delay"]
        now = (time.monotonic() - self.start) * v["speed"]
        while self.next < len(self.schedule) and \
                (self.schedule[self.next][2] - self.first_log) / 1e9 <= now:
            topic, _, _, data = self.schedule[self.next]
            self.publishers_by_topic[topic].publish(data)
            self.next += 1
        if self.next == len(self.schedule):
            acked = acknowledged(self.publishers_by_topic.values(), v["final_ack_timeout"])
            self.get_logger().info(f"replayed {self.next} messages" + (
                "" if acked else f"; not all acknowledged within {v['final_ack_timeout']:g} s"))
            self.exit_status = 0


def main(args=None) -> int:
    return run(ReplayNode, args=args)


if __name__ == "__main__":
    sys.exit(main())
