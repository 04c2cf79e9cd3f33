# SPDX-License-Identifier: Apache-2.0
"""Model-based friction compensation with fixed (identified) parameters.

The classic anchors beside the paper's adaptive law; both add a friction estimate F^ to the
same mass feedforward and feedback, u = m x''r + F^ + k1 r + ur + ki integral(r)::

    static_feedforward
        F^ = F(x'ff), the identified static map (any section-2.2 model, or LuGre's
        steady-state curve g(x') sgn(x') + sigma2 x') at the desired or the measured velocity.
    lugre_observer
        Canudas de Wit, Olsson, Astrom & Lischinsky (1995): a copy of the LuGre bristle
        dynamics corrected by the tracking error,
            z^' = x' - sigma0 abs(x') z^ / g(x') + k_o r,
            F^ = sigma0 z^ + sigma1 z^' + sigma2 x'.
        With e = xd - x the correction enters with +k_o r: then z~ = z - z^ obeys
        z~' = -sigma0 abs(x') z~ / g - k_o r, and V = m r^2 / 2 + sigma0 z~^2 / (2 k_o)
        cancels the sigma0 z~ r cross term of m r' = -k1 r + sigma0 z~ + sigma1 z~'.

Discretisation of the observer. Sliding, its rate sigma0 abs(x') / g(x') is about 1e5 1/s, so an
explicit step at 1 kHz is unstable by two orders of magnitude. With x' and r held over the
period, z^' = a - b z^ is linear with constant a = x' + k_o r and b = sigma0 abs(x') / g(x') >= 0,
and its exact solution z^(T) = z^ + (a - b z^) (1 - exp(-bT)) / b is stable for every b. As in
the adaptive law, each sample first advances the observer over the period and then computes u
from the advanced state.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
import math
from typing import NamedTuple

import numpy as np

from .friction import (
    DEFAULT_ZERO_VELOCITY_BAND,
    FV,
    SIGMA0,
    SIGMA1,
    FrictionCoefficients,
    kinetic_friction,
    lugre_sigma0_g,
    model_code,
)
from .jit import kernel

LAWS = ("adaptive", "static_feedforward", "lugre_observer")
ADAPTIVE, STATIC_FEEDFORWARD, LUGRE_OBSERVER = range(len(LAWS))
FEEDFORWARD_VELOCITIES = ("desired", "measured")
# k_o; from neither paper. The sigma1 z^' term feeds sigma1 k_o r back, 316 k_o N s/m on top of
# k1. On the nominal plant at 1 kHz, k_o = 1 leaves 25 % less F - F^ than 0.1 at the same
# tracking error, but starts with 1500 N against 320 N, and its sampled loop is 43 % off the
# continuous one over a run (0.1: within 20 %, as the paper's laws).
DEFAULT_OBSERVER_GAIN = 0.1


class Compensation(NamedTuple):
    """A fixed-model law as the kernels take it (``ModelCompensation.kernel``)."""

    code: int               # the law: ADAPTIVE, STATIC_FEEDFORWARD or LUGRE_OBSERVER
    model: int              # friction model code, friction.MODEL_NAMES
    friction: np.ndarray    # the model's coefficients, FrictionCoefficients.as_array()
    band: float             # zero-velocity band of the model
    measured: bool          # the static feedforward at the measured, not the desired, velocity
    ko: float               # observer gain k_o


@dataclass(frozen=True)
class ModelCompensation:
    """Which fixed-model term the law adds, and the model it uses (the identified axis)."""

    law: str = "adaptive"           # adaptive adds nothing: S^T P^ is the friction estimate
    model: str = "lugre"
    friction: FrictionCoefficients = field(default_factory=FrictionCoefficients)
    velocity: str = "desired"       # x'ff of the static feedforward
    observer_gain: float = DEFAULT_OBSERVER_GAIN
    zero_velocity_band: float = DEFAULT_ZERO_VELOCITY_BAND

    def __post_init__(self):
        if self.law not in LAWS:
            raise ValueError(f"unknown law {self.law!r}; choose one of {', '.join(LAWS)}")
        model_code(self.model)
        if self.velocity not in FEEDFORWARD_VELOCITIES:
            raise ValueError(f"feedforward velocity must be one of "
                             f"{', '.join(FEEDFORWARD_VELOCITIES)}, got {self.velocity!r}")
        if self.law == "lugre_observer" and self.model != "lugre":
            raise ValueError("the lugre_observer law observes LuGre's bristle state: its "
                             f"friction.model must be lugre, got {self.model!r}")
        if not self.observer_gain > 0:
            raise ValueError(f"observer gain k_o must be > 0, got {self.observer_gain}")

    @cached_property
    def kernel(self) -> Compensation:
        """Return what ``estimate`` takes.

        It is computed once (the configuration is frozen): built anew it cost a node's control
        cycle some 20-30 us, half of the law's update.
        """
        return Compensation(LAWS.index(self.law), model_code(self.model), self.friction.as_array(),
                            float(self.zero_velocity_band), self.velocity == "measured",
                            float(self.observer_gain))


@kernel
def observer_step(z, v, r, period, ko, c):
    """Run the observer over one period with x' and r held: return z^(T) and z^'(T)."""
    a = v + ko * r
    b = c[SIGMA0] * abs(v) / lugre_sigma0_g(v, c)
    bt = b * period
    # (1 - exp(-bT)) / b, which tends to T as b -> 0
    gain = -math.expm1(-bt) / b if bt > 1e-12 else period
    z1 = z + (a - b * z) * gain
    return z1, a - b * z1


@kernel
def estimate(compensation, x, v, vd, r, period, state):
    """F^ of the law for this sample; advances the observer state ``state[0]`` in place."""
    c = compensation.friction
    if compensation.code == STATIC_FEEDFORWARD:
        return kinetic_friction(compensation.model, v if compensation.measured else vd, x, c,
                                compensation.band)
    if compensation.code == LUGRE_OBSERVER:
        z1, z_dot = observer_step(state[0], v, r, period, compensation.ko, c)
        state[0] = z1
        return c[SIGMA0] * z1 + c[SIGMA1] * z_dot + c[FV] * v
    return 0.0

