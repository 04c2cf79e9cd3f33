# SPDX-License-Identifier: Apache-2.0
"""``recorder_node``: records the run's topics into a rosbag2-compatible MCAP bag directory.

Each message is stored as the exact CDR bytes of a raw subscription, stamped with its receive
time; SIGINT drains what is queued and closes the bag, a SIGKILL leaves it readable up to its
last flushed chunk. Its topics and behaviour: doc/nodes/recorder_node.md.
"""
from __future__ import annotations

import importlib
import sys

from rclpy.clock import Clock
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
import yaml

from .. import parameters as P
from ..recording.bag import BagError, BagWriter
from .node_parameters import ParameterGate
from .spin import run

# Deep enough that a burst never overflows while the recorder writes.
RECORD_QOS = QoSProfile(depth=100000, reliability=ReliabilityPolicy.RELIABLE)
# Topics whose publishers keep history for late joiners (the reference is sent ahead of time).
LATCHED_QOS = QoSProfile(depth=100000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
LATCHED = {"/reference", "/rosout", "/robot_description"}
DISCOVERY_PERIOD = 0.2      # s of wall time between looks for topics not yet subscribed
DRAIN_IDLE = 0.3            # s without a message after SIGINT before the bag is closed
KNOWN_TYPES = {
    "/joint_states": "sensor_msgs/msg/JointState", "/friction": "sensor_msgs/msg/JointState",
    "/command": "sensor_msgs/msg/JointState", "/controller_state": "sensor_msgs/msg/JointState",
    "/reference": "trajectory_msgs/msg/JointTrajectory", "/clock": "rosgraph_msgs/msg/Clock",
    "/parameter_events": "rcl_interfaces/msg/ParameterEvent", "/rosout": "rcl_interfaces/msg/Log",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/robot_description": "std_msgs/msg/String",
}


def message_class(type_name: str):
    package, _, name = type_name.partition("/msg/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def qos_yaml(infos) -> str:
    """Return the publishers' QoS as rosbag2 writes ``offered_qos_profiles``."""
    def duration(d):
        return {"sec": d.nanoseconds // 1_000_000_000, "nsec": d.nanoseconds % 1_000_000_000}
    return yaml.safe_dump([{
        "history": int(q.history), "depth": int(q.depth), "reliability": int(q.reliability),
        "durability": int(q.durability), "deadline": duration(q.deadline),
        "lifespan": duration(q.lifespan), "liveliness": int(q.liveliness),
        "liveliness_lease_duration": duration(q.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)}
        for q in (info.qos_profile for info in infos)], sort_keys=False)


def qos_for(topic: str, offered) -> QoSProfile:
    """Return what to ask of a topic's publishers: the recorder's profile, lowered if need be.

    It is lowered only where a publisher cannot serve it (best effort for a best-effort
    publisher, volatile for a volatile one where the topic is taken transient local), so a
    compatible topic is never subscribed again.
    """
    base = LATCHED_QOS if topic in LATCHED else RECORD_QOS
    reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in offered)
    latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in offered)
    return QoSProfile(depth=base.depth,
                      reliability=base.reliability if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=base.durability if latched or base.durability !=
                      DurabilityPolicy.TRANSIENT_LOCAL else DurabilityPolicy.VOLATILE)


class RecorderNode(Node):
    DRAIN = DRAIN_IDLE        # see run()

    def __init__(self):
        super().__init__("recorder")
        self.params = ParameterGate(self, P.RECORDER, lambda values: values)
        v = self.params.values
        if not v["output"]:
            raise ValueError("output must name the bag directory to write")
        try:
            self.bag = BagWriter(v["output"])
        except BagError as error:
            raise ValueError(str(error)) from error
        self.wall = Clock()
        self.received, self.exit_status = 0, None
        self.pending = [t if t.startswith("/") else f"/{t}" for t in v["topics"]]
        self.roots = tuple(f"{t}/" for t in self.pending)   # and the topics below each
        self.known_types = dict(KNOWN_TYPES)
        for pair in v["types"]:
            topic, sep, type_name = pair.partition("=")
            if not sep or "/msg/" not in type_name:
                raise ValueError(f"types entry {pair!r} is not topic=package/msg/Type")
            self.known_types[topic if topic.startswith("/") else f"/{topic}"] = type_name
        self.subscriptions_by_topic, self.types, self.qos, self.matched = {}, {}, {}, set()
        self.type_clashes = set()
        self.timers_to_stop = [self.create_timer(DISCOVERY_PERIOD, self.discover, clock=self.wall),
                               self.create_timer(v["flush_period"], self.flush, clock=self.wall)]
        self.discover()
        self.get_logger().info(
            f"recording to {v['output']}: {', '.join(self.subscriptions_by_topic)}"
            + (f"; waiting for {', '.join(self.pending)}" if self.pending else "")
        )

    def discover(self) -> None:
        """Subscribe to every pending topic whose type is known or now seen on the graph.

        The run's own topics are known from the start, so nothing published early is missed.
        The recorder says once per topic when a publisher is matched (experiment waits for
        that).

        As ``ros2 bag record`` does, a subscription follows what its publishers offer: the
        type they publish, where they are up before it subscribes (a /command of
        Float64MultiArray, for a group effort controller), and reliability and durability that
        every publisher can serve (a volatile /reference of the wall-clock trajectory is taken
        volatile, not asked for transient local).
        """
        graph = dict(self.get_topic_names_and_types())
        # A group controller's /controller_state/<joint>: below a topic to record, found on
        # the graph as its publishers come up.
        known = {*self.subscriptions_by_topic, *self.pending}
        self.pending += [t for t in graph if t.startswith(self.roots) and t not in known]
        for topic in list(self.subscriptions_by_topic):
            if self.adapt(topic, self.get_publishers_info_by_topic(topic)):
                continue
            if (
                topic not in self.matched
                and self.subscriptions_by_topic[topic].get_publisher_count() > 0
            ):
                self.matched.add(topic)
                self.get_logger().info(f"matched {topic}")
        for topic in list(self.pending):
            offered = self.get_publishers_info_by_topic(topic)
            seen = {i.topic_type for i in offered} or set(graph.get(topic) or [])
            type_name = (seen.pop() if len(seen) == 1 else None) or self.known_types.get(topic)
            # A latched topic keeps its history for a late subscriber, so waiting for its
            # publisher loses nothing and lets the subscription ask for what it offers.
            if type_name is None or (topic in LATCHED and not offered):
                continue
            self.pending.remove(topic)
            self.subscribe(topic, type_name, qos_for(topic, offered))

    def subscribe(self, topic: str, type_name: str, qos: QoSProfile) -> None:
        try:
            cls = message_class(type_name)
        except (ImportError, AttributeError) as error:
            self.get_logger().error(f"cannot record {topic} ({type_name}): {error}")
            return
        self.types[topic], self.qos[topic] = type_name, qos
        self.subscriptions_by_topic[topic] = self.create_subscription(
            cls, topic, lambda data, t=topic: self.on_message(t, data), qos, raw=True)

    def adapt(self, topic: str, offered) -> bool:
        """Subscribe again where the publishers' QoS differs from what is asked; True if so.

        Only before the first message. A publisher of another type cannot be followed (a
        participant holds one type per topic): that is said once, and the topic is not
        recorded; starting the recorder after the publishers avoids it.
        """
        if not offered or topic in self.bag.topics:
            return False
        types = {i.topic_type for i in offered}
        if types != {self.types[topic]}:
            if topic not in self.type_clashes:
                self.type_clashes.add(topic)
                self.get_logger().error(f"cannot record {topic}: its publishers offer "
                                        f"{', '.join(sorted(types))}, it was subscribed as "
                                        f"{self.types[topic]} before they were up")
            return False
        qos, wanted = self.qos[topic], qos_for(topic, offered)
        if wanted.reliability == qos.reliability and wanted.durability == qos.durability:
            return False
        self.get_logger().info(
            f"{topic}: following its publishers: {wanted.reliability.name.lower()}, "
            f"{wanted.durability.name.lower()}"
        )
        self.destroy_subscription(self.subscriptions_by_topic.pop(topic))
        self.subscribe(topic, self.types[topic], wanted)
        return True

    def on_message(self, topic: str, data: bytes) -> None:
        self.received += 1
        if self.exit_status is not None:
            return
        try:
            if topic not in self.bag.topics:   # the channel, with its publishers' QoS
                self.bag.add_topic(topic, self.types[topic],
                                   qos_yaml(self.get_publishers_info_by_topic(topic)))
            self.bag.write(topic, data, self.wall.now().nanoseconds)
        except BagError as error:
            self.fail(error)

    def flush(self) -> None:
        if self.exit_status is None:
            try:
                self.bag.flush()
            except BagError as error:
                self.fail(error)

    def fail(self, error: BagError) -> None:
        """End with status 2 when the bag cannot be written: say why, keep what is on disk."""
        self.get_logger().fatal(f"{error}; the bag holds what was written up to its last chunk")
        self.exit_status = 2

    def stop_timers(self) -> None:
        for timer in self.timers_to_stop:
            timer.cancel()

    def destroy_node(self):
        bag = getattr(self, "bag", None)      # None when the output could not be opened
        if bag is not None and not bag.closed:
            try:
                bag.close()
            except BagError as error:
                if self.exit_status is None:      # else fail() has said why already
                    self.fail(error)
            for topic, entry in bag.topics.items():
                self.get_logger().info(f"{topic}: {entry.count} messages")
        return super().destroy_node()


def main(args=None) -> int:
    return run(RecorderNode, args=args)


if __name__ == "__main__":
    sys.exit(main())
