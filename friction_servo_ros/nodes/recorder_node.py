"""``recorder_node``: records the run's topics into a rosbag2-compatible MCAP bag directory.

Subscribes with ``raw=True``, so each message is stored as the exact CDR bytes that arrived,
stamped with the receive time (log time). A topic's type comes from the ROS graph once it has a
publisher; its publishers' QoS are stored as ``offered_qos_profiles``. The file is flushed every
``flush_period``; SIGINT (or SIGTERM) makes it take what is still queued, then close the bag
(footer and metadata.yaml); a SIGKILL leaves a file
readable up to its last flushed chunk. An unwritable output or a full disk ends the node with
status 2 and the reason.
"""
from __future__ import annotations

import importlib
import sys

import yaml
from rclpy.clock import Clock
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from .. import parameters as P
from ..recording.bag import BagError, BagWriter
from .common import ParameterGate, run

# Deep enough that a burst never overflows while the recorder writes.
RECORD_QOS = QoSProfile(depth=100000, reliability=ReliabilityPolicy.RELIABLE)
# Topics whose publishers keep history for late joiners (the reference is sent ahead of time).
LATCHED_QOS = QoSProfile(depth=100000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
LATCHED = {"/reference", "/rosout"}
DISCOVERY_PERIOD = 0.2      # s of wall time between looks for topics not yet subscribed
DRAIN_IDLE = 0.3            # s without a message after SIGINT before the bag is closed
KNOWN_TYPES = {
    "/joint_states": "sensor_msgs/msg/JointState", "/friction": "sensor_msgs/msg/JointState",
    "/command": "sensor_msgs/msg/JointState", "/controller_state": "sensor_msgs/msg/JointState",
    "/reference": "trajectory_msgs/msg/JointTrajectory", "/clock": "rosgraph_msgs/msg/Clock",
    "/parameter_events": "rcl_interfaces/msg/ParameterEvent", "/rosout": "rcl_interfaces/msg/Log",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}


def message_class(type_name: str):
    package, _, name = type_name.partition("/msg/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def qos_yaml(infos) -> str:
    """The publishers' QoS as rosbag2 writes ``offered_qos_profiles``."""
    def duration(d):
        return {"sec": d.nanoseconds // 1_000_000_000, "nsec": d.nanoseconds % 1_000_000_000}
    return yaml.safe_dump([{
        "history": int(q.history), "depth": int(q.depth), "reliability": int(q.reliability),
        "durability": int(q.durability), "deadline": duration(q.deadline),
        "lifespan": duration(q.lifespan), "liveliness": int(q.liveliness),
        "liveliness_lease_duration": duration(q.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)}
        for q in (info.qos_profile for info in infos)], sort_keys=False)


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
        self.subscriptions_by_topic, self.types, self.matched = {}, {}, set()
        self.timers_to_stop = [self.create_timer(DISCOVERY_PERIOD, self.discover, clock=self.wall),
                               self.create_timer(v["flush_period"], self.flush, clock=self.wall)]
        self.discover()
        self.get_logger().info(f"recording to {v['output']}: {', '.join(self.subscriptions_by_topic)}"
                               + (f"; waiting for {', '.join(self.pending)}" if self.pending else ""))

    def discover(self) -> None:
        """Subscribe to every pending topic whose type is known (the run's own topics are known
        from the start, so nothing published early is missed) or now seen on the graph; say
        once per topic when a publisher is matched (experiment waits for that)."""
        for topic, subscription in self.subscriptions_by_topic.items():
            if topic not in self.matched and subscription.get_publisher_count() > 0:
                self.matched.add(topic)
                self.get_logger().info(f"matched {topic}")
        graph = dict(self.get_topic_names_and_types())
        for topic in list(self.pending):
            type_name = KNOWN_TYPES.get(topic) or (graph.get(topic) or [None])[0]
            if type_name is None:
                continue
            self.pending.remove(topic)
            try:
                cls = message_class(type_name)
            except (ImportError, AttributeError) as error:
                self.get_logger().error(f"cannot record {topic} ({type_name}): {error}")
                continue
            self.types[topic] = type_name
            self.subscriptions_by_topic[topic] = self.create_subscription(
                cls, topic, lambda data, t=topic: self.on_message(t, data),
                LATCHED_QOS if topic in LATCHED else RECORD_QOS, raw=True)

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
        """The bag cannot be written: say why, keep what is on disk, end with status 2."""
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
