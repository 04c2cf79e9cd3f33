# SPDX-License-Identifier: Apache-2.0
"""``trajectory_node``: the reference xd with its velocity and acceleration.

Publishes ``reference`` (trajectory_msgs/JointTrajectory), ``lookahead`` periods ahead of
``/clock`` in lockstep, in stamped batches on the wall clock, starting once the plant's state
has come and every subscriber it waits for has acknowledged the first message (a subscription
matched on one side only would miss the start). With ``joints``, each joint has its own
profile, all in one JointTrajectory. Its topics and behaviour: doc/nodes/trajectory_node.md.
"""
from __future__ import annotations

from functools import partial
import sys
import time

from builtin_interfaces.msg import Duration
import numpy as np
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .. import parameters as P
from ..core.pairing import MAX_REFERENCE_OFFSET
from .axis_node import AxisNode
from .health import Health
from .messages import acknowledged, stamp_ns, time_msg
from .node_parameters import use_sim_time
from .qos import LATEST_LATCHED_QOS, LATEST_QOS, LOCKSTEP_QOS, REFERENCE_QOS
from .spin import run
from .ticker import claim_thread

# Larger messages (some 600 points, 30 kB) were seen never to arrive over this transport.
POINTS_PER_MESSAGE = 100
# s the wall-clock reference starts after its first message is sent, which every subscriber
# acknowledges meanwhile; under the controller's limit for states before the reference begins.
START_LEAD = MAX_REFERENCE_OFFSET / 2


class TrajectoryNode(AxisNode):
    def __init__(self):
        super().__init__("trajectory", P.TRAJECTORY, partial(P.per_joint, P.trajectory))
        v = self.params.values
        self.next_ns = 0              # first stamp not yet published
        self.health = Health(self)
        self.publisher = self.create_publisher(JointTrajectory, v["topics.reference"],
                                               REFERENCE_QOS if self.lockstep
                                               else LATEST_LATCHED_QOS)
        if self.lockstep:
            use_sim_time(self)
            self.create_subscription(Clock, "/clock", self.on_clock, LOCKSTEP_QOS)
            self.keep_ahead(0)
        else:
            self.heard_since = None   # monotonic time wait_for_subscribers was met
            self.start_ns: int | None = None
            self.first_state = self.create_subscription(JointState, v["topics.state"],
                                                        self.on_first_state, LATEST_QOS)

    def on_clock(self, msg: Clock) -> None:
        self.keep_ahead(stamp_ns(msg.clock))

    def keep_ahead(self, now_ns: int) -> None:
        horizon = now_ns + self.params.values["lookahead"] * self.period_ns
        if (
            now_ns + self.period_ns
            < self.next_ns - self.params.values["lookahead"] * self.period_ns
        ):
            self.next_ns = now_ns - now_ns % self.period_ns      # sim time went back: a new run
        while self.next_ns <= horizon:
            count = min((horizon - self.next_ns) // self.period_ns + 1, POINTS_PER_MESSAGE)
            self.publish([self.next_ns + j * self.period_ns for j in range(count)])
            self.next_ns += count * self.period_ns

    def on_first_state(self, msg: JointState) -> None:
        # Until the controller hears the reference (the recorder may be the one that does, and
        # a subscription drops what comes before it has matched the publisher in turn): started
        # earlier, its first cycle would meet the reference already moving and the axis still
        # at rest, an error the adaptive laws' estimates wind up on.
        if self.start_ns is not None:
            # A state the executor took before the subscription went: the reference started
            # over on each such in one run, with a timer each, and flooded the loop.
            return
        now = time.monotonic()
        if self.publisher.get_subscription_count() < self.params.values["wait_for_subscribers"]:
            return
        if self.heard_since is None:
            self.heard_since = now
        if now - self.heard_since < self.params.values["start_delay"]:
            return
        self.destroy_subscription(self.first_state)
        # The controller cycles only on states it holds a reference point for: this thread
        # (the executor's, which runs the timer) is on the loop's path as much as theirs.
        claim_thread(self.params.values["wall_clock.priority"], self.get_logger().warning)
        # The reference starts START_LEAD after its first message, which every subscriber
        # counted acknowledges meanwhile, as a subscription does once it has matched this
        # publisher in turn: the controller then holds the start before the first state it is
        # for. The start is not moved for one that is late (a subscriber that has the first
        # message would see the reference jump back): that one joins the reference running.
        self.start_ns = self.get_clock().now().nanoseconds + round(START_LEAD * 1e9)
        self.on_wall_tick()
        if not acknowledged([self.publisher], START_LEAD):
            self.get_logger().warning(
                f"the reference's first message was not acknowledged by every subscriber within "
                f"{START_LEAD:g} s; it starts regardless")
        self.create_timer(self.params.values["wall_clock.batch"] * self.period_ns / 1e9,
                          self.on_wall_tick)

    def on_wall_tick(self) -> None:
        """Publish the points from the present period on, two batches of them.

        The next message comes a batch later, late at times, and the controller must still hold
        the point of each state.
        """
        now = max(self.get_clock().now().nanoseconds - self.start_ns, 0)    # 0 until it starts
        first = now - now % self.period_ns
        self.publish([first + j * self.period_ns
                      for j in range(2 * self.params.values["wall_clock.batch"])],
                     origin_ns=self.start_ns)

    def publish(self, times: list[int], origin_ns: int = 0) -> None:
        """Publish points at trajectory times ``times`` (ns), stamped ``origin_ns`` + time.

        In lockstep sim time is the trajectory's time; on the wall clock it starts at
        ``start_ns``.
        """
        taken = self.params.take()
        if taken is not None:
            self.get_logger().info(f"reference changed from t = {times[0] / 1e9:.6f} s: "
                                   f"{', '.join(sorted(taken[0]))}")
        # One vectorised evaluation per joint and message, on t = time / 1e9 as the offline
        # loop has it: (3, joints, points), then each point's values over the joints.
        t = np.array(times, dtype=np.int64) / 1e9
        xd, vd, ad = (values.T.tolist() for values in np.stack(
            [[np.broadcast_to(a, len(times)) for a in profile(t)]
             for profile in self.params.built], axis=1))
        points = []
        for t_ns, x, v, a in zip(times, xd, vd, ad):
            offset = t_ns - times[0]
            points.append(
                JointTrajectoryPoint(
                    positions=x,
                    velocities=v,
                    accelerations=a,
                    time_from_start=Duration(
                        sec=offset // 1_000_000_000, nanosec=offset % 1_000_000_000
                    ),
                )
            )
        msg = JointTrajectory(joint_names=self.joints, points=points)
        msg.header.stamp, msg.header.frame_id = time_msg(origin_ns + times[0]), self.frame
        if self.health.send(self.publisher, msg):
            self.health.counts["points_published"] += len(points)


def main(args=None) -> int:
    return run(TrajectoryNode, args=args)


if __name__ == "__main__":
    sys.exit(main())
