# SPDX-License-Identifier: Apache-2.0
"""An open-loop force u(t): what an identification experiment applies in place of a controller.

Piecewise linear through knots (times[i], forces[i]) and held at the last force; a knot time
given twice is a step, the second force applying from that time on. Ramps and steps of any
shape are lists of knots, so one profile type serves every force experiment.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ForceProfile:
    times: tuple[float, ...] = (0.0,)
    forces: tuple[float, ...] = (0.0,)

    def __post_init__(self):
        times, forces = np.asarray(self.times, dtype=float), np.asarray(self.forces, dtype=float)
        if times.size == 0 or times.shape != forces.shape:
            raise ValueError(f"a force profile needs as many times as forces, at least one; got "
                             f"{times.size} times and {forces.size} forces")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(forces))):
            raise ValueError("force profile times and forces must be finite")
        if np.any(np.diff(times) < 0) or times[0] < 0:
            raise ValueError("force profile times must start at >= 0 and never decrease")
        if np.any(times[2:] == times[:-2]):
            raise ValueError("a force profile time may appear at most twice (a step)")
        object.__setattr__(self, "times", tuple(times.tolist()))
        object.__setattr__(self, "forces", tuple(forces.tolist()))

    def __call__(self, t):
        """Return u at the times t (an array or a float)."""
        times, forces = np.asarray(self.times), np.asarray(self.forces)
        t = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 1)
        j = np.minimum(i + 1, times.size - 1)
        span = times[j] - times[i]
        s = np.where(
            span > 0, np.clip((t - times[i]) / np.where(span > 0, span, 1.0), 0.0, 1.0), 0.0
        )
        before = t < times[0]
        return np.where(before, forces[0], forces[i] + (forces[j] - forces[i]) * s)

    @property
    def end(self) -> float:
        return self.times[-1]


class ProfileBuilder:
    """Knots appended segment by segment: ``hold``, ``ramp_to`` and ``step_to``."""

    def __init__(self, force: float = 0.0):
        self.times, self.forces = [0.0], [float(force)]

    @property
    def now(self) -> float:
        return self.times[-1]

    def hold(self, duration: float) -> ProfileBuilder:
        return self._knot(self.now + duration, self.forces[-1])

    def ramp_to(self, force: float, duration: float) -> ProfileBuilder:
        return self._knot(self.now + duration, force)

    def step_to(self, force: float) -> ProfileBuilder:
        return self._knot(self.now, force)

    def _knot(self, t: float, force: float) -> ProfileBuilder:
        self.times.append(round(float(t), 9))     # knots on the nanosecond grid of the stamps
        self.forces.append(float(force))
        return self

    def build(self) -> ForceProfile:
        return ForceProfile(tuple(self.times), tuple(self.forces))
