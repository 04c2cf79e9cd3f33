# SPDX-License-Identifier: Apache-2.0
"""Reference trajectories with analytic velocity and acceleration, evaluated at any times t.

Each profile is a callable ``profile(t) -> (xd, xd', xd'')``; t may be a float or an array.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Sinusoid:
    """xd = offset + amplitude sin(2 pi frequency t + phase); section 4 uses 0.5 sin(2 pi t)."""

    amplitude: float = 0.5      # section 4
    frequency: float = 1.0      # Hz, section 4
    offset: float = 0.0
    phase: float = 0.0

    def __call__(self, t):
        w = 2.0 * np.pi * self.frequency
        angle = w * np.asarray(t, dtype=float) + self.phase
        s, c = np.sin(angle), np.cos(angle)
        return (self.offset + self.amplitude * s, self.amplitude * w * c,
                -self.amplitude * w * w * s)


@dataclass(frozen=True)
class Quintic:
    """Rest-to-rest move from ``start`` to ``end`` over ``duration`` s beginning at ``t0``.

    The quintic 10s^3 - 15s^4 + 6s^5 has zero velocity and acceleration at both ends.
    """

    start: float = 0.0
    end: float = 0.5
    t0: float = 0.0
    duration: float = 1.0

    def __post_init__(self):
        if not self.duration > 0:
            raise ValueError(f"quintic duration must be > 0, got {self.duration}")

    def __call__(self, t):
        s = np.clip((np.asarray(t, dtype=float) - self.t0) / self.duration, 0.0, 1.0)
        span = self.end - self.start
        position = self.start + span * s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)
        velocity = span / self.duration * 30.0 * s * s * (1.0 - s) ** 2
        acceleration = span / self.duration ** 2 * 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s)
        return position, velocity, acceleration


@dataclass(frozen=True)
class ConstantVelocitySweep:
    """Velocity held at each of ``velocities``, steps smoothed over ``ramp`` s.

    Holding each velocity long enough to reach steady sliding, and reading the force the axis
    needs there, is how one measures a Stribeck curve. Each level is held ``segment`` s, or
    as long as it takes to cover ``travel`` m where that is longer: friction settles over a
    distance slid (LuGre's bristles over a few G / sigma0), so the slowest levels need the
    longest. The first ramp starts from rest.
    """

    velocities: tuple[float, ...] = (0.01, 0.05, 0.1, 0.2, 0.5)
    segment: float = 1.0
    ramp: float = 0.1
    start: float = 0.0
    travel: float = 0.0

    def __post_init__(self):
        if len(self.velocities) == 0:
            raise ValueError("a sweep needs at least one velocity")
        if not 0 < self.ramp <= self.segment:
            raise ValueError(
                f"need 0 < ramp <= segment, got ramp={self.ramp}, segment={self.segment}"
            )
        if not self.travel >= 0:
            raise ValueError(f"a sweep's travel must be >= 0 m, got {self.travel}")

    @property
    def holds(self) -> np.ndarray:
        """Return the time each level is held, s."""
        speed = np.abs(np.asarray(self.velocities, dtype=float))
        with np.errstate(divide="ignore"):
            return np.maximum(self.segment, np.where(speed > 0, self.travel / speed, 0.0))

    @property
    def duration(self) -> float:
        return float(np.sum(self.holds))

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        levels = np.asarray(self.velocities, dtype=float)
        holds = self.holds
        begins = np.concatenate(([0.0], np.cumsum(holds)[:-1]))
        previous = np.concatenate(([0.0], levels[:-1]))
        step = levels - previous
        # Distance covered by each full segment: the ramp covers the mean of the two levels.
        covered = previous * holds + step * (holds - 0.5 * self.ramp)
        before = np.concatenate(([0.0], np.cumsum(covered)))
        k = np.clip(np.searchsorted(begins, t, side="right") - 1, 0, len(levels) - 1)
        tau = np.clip(t - begins[k], 0.0, None)
        s = np.clip(tau / self.ramp, 0.0, 1.0)
        smooth = s * s * (3.0 - 2.0 * s)
        # Integral of the smoothstep over the ramp, then straight at the new level.
        ramp_area = np.where(s < 1.0, self.ramp * (s ** 3 - 0.5 * s ** 4),
                             0.5 * self.ramp + (tau - self.ramp))
        velocity = previous[k] + step[k] * smooth
        position = self.start + before[k] + previous[k] * tau + step[k] * ramp_area
        acceleration = np.where(s < 1.0, step[k] * 6.0 * s * (1.0 - s) / self.ramp, 0.0)
        return position, velocity, acceleration


def carried(reference, dt: float):
    """Carry the reference point (xd, xd', xd'') ``dt`` s along its own derivatives.

    The second-order Taylor step gives a point sampled some time before (or after) the state it
    is compared with. Over one period of 1 ms on section 4's sinusoid it is off by jerk
    dt^3 / 6, 2e-8 m.
    """
    xd, vd, ad = reference
    return xd + dt * (vd + 0.5 * dt * ad), vd + dt * ad, ad


PROFILES = {"sinusoid": Sinusoid, "quintic": Quintic, "sweep": ConstantVelocitySweep}
