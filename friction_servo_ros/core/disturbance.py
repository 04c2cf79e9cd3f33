# SPDX-License-Identifier: Apache-2.0
"""The bounded disturbance d(t) of (1) and the measurement noise of the axis, both seeded.

Random signals are drawn on a fixed time grid of their own, so a run gives the same numbers
whatever the control rate or the number of plant sub-steps.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NOISE_GRID = 1e-4   # s: sample period of the disturbance noise before it is held


class _HeldNoise:
    """Gaussian noise on a grid, low-passed by a pole at ``bandwidth`` Hz, held between points."""

    def __init__(self, std: float, bandwidth: float, seed: int):
        pole = float(np.exp(-2.0 * np.pi * bandwidth * NOISE_GRID)) if bandwidth > 0 else 0.0
        # Input scaled so that the filtered output keeps the standard deviation std.
        self._b, self._a = [std * np.sqrt(1.0 - pole ** 2)], [1.0, -pole]
        self._state = np.zeros(1)      # the first-order filter's state, at rest
        self._rng = np.random.default_rng(seed)
        self._values = np.zeros(0)

    def __call__(self, t):
        # Snapped so that a time on the grid, however it was computed, picks its own point.
        k = np.floor(np.asarray(t, dtype=float) / NOISE_GRID + 1e-6).astype(np.int64)
        needed = int(np.max(k, initial=0)) + 1
        if needed > self._values.size:
            # Extend in large blocks; the filter state carries over, so values never change.
            count = max(needed - self._values.size, self._values.size, 1024)
            # Imported here: scipy.signal is most of a node's start-up (0.9 of 1.4 s here), and
            # only band-limited noise needs it.
            from scipy.signal import lfilter
            block, self._state = lfilter(self._b, self._a, self._rng.standard_normal(count),
                                         zi=self._state)
            self._values = np.concatenate([self._values, block])
        return self._values[k]


@dataclass(frozen=True)
class Disturbance:
    """d(t) = constant + amplitude sin(2 pi f t) + band-limited noise, clipped to abs(d) <= bound.

    ``bound`` is b_d of (1); zero means no clipping. Theorem 1 asks k2 >= b_d.
    """

    constant: float = 0.0
    amplitude: float = 0.0
    frequency: float = 1.0
    noise_std: float = 0.0
    noise_bandwidth: float = 50.0
    seed: int = 0
    bound: float = 0.0

    def __post_init__(self):
        if self.noise_std < 0 or self.bound < 0 or self.noise_bandwidth < 0:
            raise ValueError("disturbance noise_std, noise_bandwidth and bound must be >= 0")

    @property
    def is_zero(self) -> bool:
        return self.constant == 0.0 and self.amplitude == 0.0 and self.noise_std == 0.0

    def signal(self):
        """Return d as a function of time (float or array); stateful only in its cached noise."""
        noise = (
            _HeldNoise(self.noise_std, self.noise_bandwidth, self.seed) if self.noise_std else None
        )
        two_pi_f = 2.0 * np.pi * self.frequency

        def d(t):
            t = np.asarray(t, dtype=float)
            value = self.constant + self.amplitude * np.sin(two_pi_f * t)
            if noise is not None:
                value = value + noise(t)
            return np.clip(value, -self.bound, self.bound) if self.bound > 0 else value + 0.0 * t

        return d


@dataclass(frozen=True)
class MeasurementNoise:
    """White Gaussian noise on measured position and velocity (what section 4.1 warns of)."""

    position_std: float = 0.0
    velocity_std: float = 0.0
    seed: int = 1

    def __post_init__(self):
        if self.position_std < 0 or self.velocity_std < 0:
            raise ValueError("measurement noise standard deviations must be >= 0")

    def source(self):
        """Return a seeded ``draw(shape)``: noise of ``shape + (2,)``, [..., 0] x and [..., 1] x'.

        One draw of (K, B) gives the same numbers as K draws of (B,), so the offline loop and a
        node that draws once per cycle see the same noise.
        """
        rng = np.random.default_rng(self.seed)
        scale = np.array([self.position_std, self.velocity_std])
        return lambda shape: rng.standard_normal(tuple(shape) + (2,)) * scale
