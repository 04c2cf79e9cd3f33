# SPDX-License-Identifier: Apache-2.0
"""The QoS of the loop's topics: lockstep traffic, the reference, and the newest sample only."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Lockstep traffic must not be dropped: reliable, and deep. The loop itself has one message in
# flight, but a keep-last writer drops the oldest sample when its history is full, acknowledged
# or not, so a recorder or monitor that falls behind loses messages beyond the depth: 5000 is
# a second of slack at the RBF case's 5 kHz (at 1000, a fifth of one, a test observer on a
# loaded machine lost some of that case's controller states; at 50, it did at 1 kHz).
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
# The reference is published ahead of time, so a subscriber that joins late (a controller that
# starts after the trajectory, or is restarted) must still get what was sent: transient local,
# and deep enough to hold the whole lookahead (at least one point per message).
REFERENCE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Without lockstep only the newest sample matters: a backlog would be a delay in the loop.
LATEST_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
# The loop's own readers on the wall clock (the controller's of the state, the plant's of the
# command) take the newest sample without the reliable protocol: a reliable reader holds back
# every sample behind a lost one until the writer repairs the gap, and after a 40 ms stall of
# the controller its states came 10-12 ms old for dozens of cycles so. The writers stay
# reliable, so a recorder or a viewer that asks for reliable delivery still matches them.
NEWEST_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE)
# The wall-clock reference, latched for a transient-local subscriber that matches late (a
# recorder, a viewer); the controller subscribes volatile, so any reference publisher matches.
LATEST_LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
