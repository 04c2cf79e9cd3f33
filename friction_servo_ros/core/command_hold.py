# SPDX-License-Identifier: Apache-2.0
"""The force a drive applies between commands, free of ROS.

Each command acts from its arrival on and is held until the next (a zero-order hold); while
none comes, the held one fades with a time constant, as a drive's command ramps down when its
controller goes silent. The plant node's wall clock advances the axis over the stretches this
gives; its lockstep clock holds one command per period and fades it while coasting.
"""
from __future__ import annotations

from collections import deque
import math


def decay_factor(period: float, tau: float) -> float:
    """Return what a held command keeps of itself over ``period`` s, fading with ``tau`` s."""
    return math.exp(-period / tau) if tau > 0 else 1.0


class HeldCommand:
    """The command in force (``u``) and those that arrived but are not yet in force."""

    def __init__(self):
        self.u = 0.0
        self.arrivals: deque[tuple[float, float]] = deque()  # (arrival time, command)

    def arrive(self, time: float, u: float) -> None:
        """Queue ``u``, which acts from ``time`` on. Safe from another thread than stretches'."""
        self.arrivals.append((time, u))

    def fade(self, period: float, tau: float) -> None:
        self.u = self.u * decay_factor(period, tau)   # u may be one per joint, held elsewhere

    def stretches(self, start: float, end: float) -> list[tuple[float, float]]:
        """Return the (duration, command) pieces that cover [start, end].

        The command in force runs until the next arrival, then that one: arrivals by ``end``
        are taken, and ``u`` is the command in force at ``end``. An arrival before ``start``
        (it came while the plant was not advancing) is in force from ``start``.
        """
        pieces = []
        while self.arrivals and self.arrivals[0][0] <= end:
            arrival, u = self.arrivals.popleft()
            if arrival > start:
                pieces.append((arrival - start, self.u))
                start = arrival
            self.u = u
        if end > start:
            pieces.append((end - start, self.u))
        return pieces
