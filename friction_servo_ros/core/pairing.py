# SPDX-License-Identifier: Apache-2.0
"""Which state meets which reference: the controller's bookkeeping of stamps, free of ROS.

In lockstep a cycle runs when the state and the reference of one stamp have both arrived, in
whichever order. On the wall clock each state meets the newest reference message's point at or
just before its stamp, carried to the stamp along the point's velocity and acceleration: the
trajectory's timer and the plant's tick are not in phase, and half a period between them is
1.5 mm of e at 3 m/s.
"""
from __future__ import annotations

import bisect

from .trajectory import carried

PENDING_STATES = 1000       # states waiting for their reference; older ones are discarded
# s between a wall-clock state and the reference point carried to it: the second-order step
# is off by jerk dt^3 / 6, 1.3 mm over 40 ms on the paper's sinusoid (0.12 m as it was). A
# point farther away is on another clock (a replayed bag, a source that stamps trajectory
# time) and is used as it is.
MAX_REFERENCE_OFFSET = 0.1
# s before the reference's first point that a state is on the loop's clock, from before the run
# (its delivery late); farther off, on another clock. Within MAX_REFERENCE_OFFSET, a state
# 0.11 s early after a stall of the host at the start was taken for one on another clock in
# one wall-clock run: the law engaged on the first point as it was, met the next state on the
# point carried to it, 0.34 m on, and faulted.
OTHER_CLOCK = 10.0

State = tuple[float, float]                  # (x, x')
Reference = tuple[float, float, float]       # (xd, xd', xd'')


class StampPairing:
    """States and references waiting by stamp (ns) until both of one stamp are in."""

    def __init__(self, limit: int = PENDING_STATES):
        self.states: dict[int, State] = {}
        self.references: dict[int, Reference] = {}
        self.limit = limit

    def add_state(self, stamp: int, state: State) -> None:
        self.states[stamp] = state

    def add_references(self, points) -> None:
        """``points``: (stamp, reference) pairs, in time order."""
        self.references.update(points)

    def take(self, stamp: int, after: int) -> tuple[State, Reference] | None:
        """Return the state and reference of ``stamp``, removing them and everything older.

        They are returned when both are in and ``stamp`` comes later than ``after`` (the last
        cycle); otherwise None. Beyond ``limit`` states without a reference, the oldest is
        dropped.
        """
        if stamp > after and stamp in self.states and stamp in self.references:
            pair = self.states.pop(stamp), self.references.pop(stamp)
            self.forget_before(stamp)
            return pair
        if len(self.states) > self.limit:
            del self.states[min(self.states)]
        return None

    def forget_before(self, stamp: int) -> None:
        """Drop what is older than ``stamp``; both arrive in time order, so from the front."""
        for pending in (self.states, self.references):
            while pending and (oldest := next(iter(pending))) < stamp:
                del pending[oldest]

    def clear_states(self) -> None:
        self.states.clear()


def reference_at(points, stamp: int,
                 max_offset: float = MAX_REFERENCE_OFFSET) -> tuple[Reference, bool]:
    """Return the reference for a state stamped ``stamp`` and whether it was carried to it.

    ``points`` are one message's (stamp, reference) pairs in time order: the last at or before
    ``stamp`` (the first, if all come after) is carried to ``stamp``, unless it lies more than
    ``max_offset`` seconds away, where it is returned as it is.
    """
    i = max(bisect.bisect_right(points, stamp, key=lambda point: point[0]) - 1, 0)
    point_ns, reference = points[i]
    dt = (stamp - point_ns) / 1e9
    if abs(dt) > max_offset:
        return reference, False
    return carried(reference, dt), True


def reference_late(points, stamp: int, last_cycle: int,
                   max_offset: float = MAX_REFERENCE_OFFSET) -> bool:
    """Return whether ``points`` lag the state ``stamp`` on the loop's own clock.

    So they do when their last point is past ``max_offset`` before the state, and not before
    the last state answered (``last_cycle``; negative: none yet) by more. After a stall of the
    machine the plant's state can come before the trajectory's next message: the newest point,
    0.15 s old in one such run, used as it is put the reference that far back, and the law
    faulted on 36 cm of following error. Such a state waits for the reference. Points on
    another clock (a replayed bag) are nowhere near the last state answered.
    """
    offset = round(max_offset * 1e9)
    return last_cycle >= 0 and last_cycle - offset <= points[-1][0] < stamp - offset


def stale(age: float, max_age: float, other_clock: float = OTHER_CLOCK) -> bool:
    """Return whether a state ``age`` s old on arrival is past answering.

    So it is when it is older than ``max_age`` s (0: never). After a stall of the controller
    the plant's states, piled up in its transport, arrive in turn: answered, each gave the
    plant a command for a state tens of ms old, and one CI run's axis went on so until its
    following-error fault. Older than ``other_clock`` (or from the future) a state is on
    another clock, a replayed bag's, and is answered as it is.
    """
    return 0 < max_age < age <= other_clock


def before_the_reference(points, stamp: int, other_clock: float = OTHER_CLOCK) -> bool:
    """Return whether the state ``stamp`` comes before ``points`` begin, on their clock."""
    ahead = points[0][0] - stamp
    return 0 < ahead <= round(other_clock * 1e9)
