# SPDX-License-Identifier: Apache-2.0
"""The force a drive applies between commands, free of ROS.

Each command acts from its arrival on and is held until the next (a zero-order hold); while
none comes, the held one fades with a time constant, as a drive's command ramps down when its
controller goes silent. The plant node's wall clock advances the axis over the stretches this
gives; its lockstep clock holds one command per period and fades it while coasting.

The loop's delay. A command computed from the state at t_k reaches a real axis some time d
later. In sim time the rule is: the command for t_k acts from t_k + d on, the one before it
until then. With d = n T + f (n whole periods, 0 <= f < T), over [t_k, t_k+1) the command of
sample k - n - 1 acts until t_k + f and that of sample k - n from then on; a command from
before the first sample is 0 (the axis is not yet powered). The offline loop and the lockstep
plant take their commands by this one rule (``CommandDelay``), so they stay equal bit for bit
at any delay.
"""
from __future__ import annotations

from collections import deque
import math
from typing import NamedTuple


class CommandDelay(NamedTuple):
    """A loop delay as the plant applies it: whole periods, and where in a period it switches.

    ``switch`` counts sub-steps from the start of the period (a fraction of one included) at
    which the command of ``periods`` samples ago takes over from the one before it.
    """

    periods: int
    switch: float

    @classmethod
    def of(cls, delay: float, period_ns: int, substeps: int) -> CommandDelay:
        """Return the delay of ``delay`` s for a period of ``period_ns`` in ``substeps`` steps.

        Counted in whole nanoseconds, as the stamps are; a switch within a nanosecond of a
        sub-step's boundary is on it, so that a delay on the sub-step grid splits none.
        """
        if not (math.isfinite(delay) and delay >= 0):
            raise ValueError(f"command_delay must be finite and >= 0, got {delay}")
        delay_ns = round(delay * 1e9)
        periods, rest_ns = divmod(delay_ns, period_ns)
        substep_ns = period_ns / substeps
        switch = rest_ns / substep_ns
        if abs(switch - round(switch)) * substep_ns < 1.0:
            switch = float(round(switch))
        return cls(periods, switch)



class DelayLine:
    """The commands sent, as many as a delay needs, and what acts over each period."""

    def __init__(self, delay: CommandDelay, zero):
        self.delay = delay
        # u_(k-n-1) ... u_k once u_k is in; a command from before the first sample is ``zero``
        self.recent = deque([zero] * (delay.periods + 2), maxlen=delay.periods + 2)

    def send(self, u):
        """Take the command of this period's sample; return (earlier, u) in force over it."""
        self.recent.append(u)
        return self.recent[0], self.recent[1]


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
