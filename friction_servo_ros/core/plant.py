# SPDX-License-Identifier: Apache-2.0
"""The servo axis m x'' + f(x, x') + d(t) = u of (1), advanced one control period at a time.

LuGre's bristle state is very stiff (time constant g(x') / abs(x'), about 1e-5 s at 0.3 m/s), so
the LuGre axis takes TR-BDF2 sub-steps on (x, x', z): a trapezoidal stage, then a BDF2 one, each
an implicit solve by Newton (Bank et al. 1985). It is L-stable, so any sub-step is stable and the
stiff mode settles onto its quasi-steady state instead of ringing, and of second order, so the
lightly damped pre-sliding ring keeps its damping: backward Euler, used before, damped it by
about omega h / 2 in zeta (0.026 at 535 rad/s and h = 1e-4, a quarter of zeta = 0.1).
Static models stick by Karnopp's rule: inside a small velocity band the axis holds still while
the applied force stays below the breakaway force.

State arrays have one entry per axis, so a batch of closed loops advances in one call.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

from .disturbance import Disturbance, MeasurementNoise
from .friction import (
    DEFAULT_ZERO_VELOCITY_BAND,
    FC,
    FS,
    FV,
    LUGRE,
    SIGMA0,
    SIGMA1,
    VS,
    FrictionCoefficients,
    breakaway_level,
    kinetic_friction,
    lugre_sigma0_g,
    model_code,
)
from .jit import kernel

NEWTON_TOLERANCE = 1e-13  # a velocity correction below this, relative to 1 m/s + |x'|, ends Newton
NEWTON_MAX_ITERATIONS = 50
DEFAULT_MAX_SUBSTEP = 1e-4  # s: longest plant sub-step; 10 per period at 1 kHz


@dataclass(frozen=True)
class PlantConfig:
    mass: float = 1.0       # m of (1), kg; not stated in the paper (LuGre benchmark value)
    friction_model: str = "lugre"
    friction: FrictionCoefficients = field(default_factory=FrictionCoefficients)
    disturbance: Disturbance = field(default_factory=Disturbance)
    noise: MeasurementNoise = field(default_factory=MeasurementNoise)
    max_substep: float = DEFAULT_MAX_SUBSTEP
    zero_velocity_band: float = DEFAULT_ZERO_VELOCITY_BAND
    fc_drift: float = 0.0   # N/s: fC changes by this much per second of the run (temperature)
    # s from a sample to the moment its command acts (command_hold.py); 0: at once
    command_delay: float = 0.0

    def __post_init__(self):
        model_code(self.friction_model)
        if not (math.isfinite(self.command_delay) and self.command_delay >= 0):
            raise ValueError(f"command_delay must be finite and >= 0, got {self.command_delay}")
        if not self.mass > 0:
            raise ValueError(f"mass must be > 0, got {self.mass}")
        if not self.max_substep > 0:
            raise ValueError(f"max_substep must be > 0, got {self.max_substep}")

    def substeps(self, period: float) -> int:
        """Sub-steps per control period: as few as keep each one within max_substep."""
        return max(1, math.ceil(period / self.max_substep - 1e-9))


@kernel
def drifted(c, fc_drift, t):
    """Return the coefficients over the period from t, with fC drifted to fC + rate t.

    A copy, as temperature moves fC; the others as they are.
    """
    if fc_drift == 0.0:
        return c
    out = c.copy()
    out[FC] = c[FC] + fc_drift * t
    return out


# TR-BDF2 with gamma = 2 - sqrt(2): both stages then weigh their implicit term by the same
# beta h, and the BDF2 stage starts from C_NEW y(gamma h) - C_OLD y(0).
TRBDF2_GAMMA = 2.0 - math.sqrt(2.0)
TRBDF2_BETA = 1.0 - 1.0 / math.sqrt(2.0)
TRBDF2_C_NEW = 1.0 / (TRBDF2_GAMMA * (2.0 - TRBDF2_GAMMA))
TRBDF2_C_OLD = (1.0 - TRBDF2_GAMMA) ** 2 / (TRBDF2_GAMMA * (2.0 - TRBDF2_GAMMA))


@kernel
def lugre_rates(v, z, force, m, c):
    """Return (x'', z') of (1) with (23)-(24) at the state (x', z)."""
    z_dot = v - abs(v) * z * c[SIGMA0] / lugre_sigma0_g(v, c)
    return (force - c[SIGMA0] * z - c[SIGMA1] * z_dot - c[FV] * v) / m, z_dot


@kernel
def lugre_substep(x, v, z, force, h, m, c):
    """TR-BDF2 over h of (1) with (23)-(24): returns x, x', z and f at t + h."""
    bh = TRBDF2_BETA * h
    a0, z_dot0 = lugre_rates(v, z, force, m, c)
    v_gamma, z_gamma, _ = lugre_implicit(v + bh * a0, z + bh * z_dot0, force, bh, m, c)
    x_gamma = x + bh * (v + v_gamma)
    v1, z1, friction = lugre_implicit(TRBDF2_C_NEW * v_gamma - TRBDF2_C_OLD * v,
                                      TRBDF2_C_NEW * z_gamma - TRBDF2_C_OLD * z, force, bh, m, c)
    return TRBDF2_C_NEW * x_gamma - TRBDF2_C_OLD * x + bh * v1, v1, z1, friction


@kernel
def lugre_implicit(v, z, force, h, m, c):
    """Solve y1 = y + h f(y1) for y = (x', z) of (1) with (23)-(24); return x'1, z1 and f(y1).

    With h the sub-step this is backward Euler; TR-BDF2 solves each stage with it.
    """
    stribeck = c[FS] - c[FC]
    sigma0, sigma1, fv = c[SIGMA0], c[SIGMA1], c[FV]
    inv_h = 1.0 / h
    inv_vs2 = 1.0 / (c[VS] * c[VS])
    # Divisions dominate this loop's cost, so each reciprocal is taken once.
    jacobian_mass = m * inv_h + fv
    bristle_gain = sigma0 + sigma1 * inv_h
    v1 = v
    z1 = z
    for _ in range(NEWTON_MAX_ITERATIONS):
        hump = stribeck * math.exp(-v1 * v1 * inv_vs2)
        inv_g = 1.0 / (c[FC] + hump)                    # 1 / (sigma0 g(x')), (25)
        speed = abs(v1)
        inv_den = 1.0 / (1.0 + h * speed * sigma0 * inv_g)
        z1 = (z + h * v1) * inv_den                     # backward Euler of (23)
        residual = m * (v1 - v) * inv_h - force + sigma0 * z1 + sigma1 * (z1 - z) * inv_h + fv * v1
        sign = 1.0 if v1 > 0.0 else (-1.0 if v1 < 0.0 else 0.0)
        da = sigma0 * inv_g * (sign + speed * hump * 2.0 * v1 * inv_vs2 * inv_g)  # d/dv |v|/g
        dz1 = h * (1.0 - z1 * da) * inv_den
        dv = residual / (jacobian_mass + bristle_gain * dz1)
        v1 -= dv
        if abs(dv) < NEWTON_TOLERANCE * (1.0 + abs(v1)):
            break   # z1 belongs to v1 + dv; a last correction this small changes it by ~h dv
    return v1, z1, sigma0 * z1 + sigma1 * (z1 - z) * inv_h + fv * v1


@kernel
def static_substep(code, x, v, force, h, m, c, band, breakaway):
    """Semi-implicit Euler over h with Karnopp stiction: returns x'(t+h) and the friction force."""
    at_rest = abs(v) < band
    if at_rest and abs(force) <= breakaway:
        return 0.0, force           # stuck: friction is the force of constraint (3)
    # Breaking away, the friction opposes the applied force; sliding, it opposes the motion.
    v_eval = (band if force > 0.0 else -band) if at_rest else v
    friction = kinetic_friction(code, v_eval, x, c, band)
    v1 = v + h * (force - friction) / m
    # A reversal inside one sub-step stops the axis; it breaks away next step if the force
    # suffices. This keeps Coulomb friction from chattering about zero velocity.
    if v1 * v < 0.0:
        v1 = 0.0
    return v1, friction


@kernel
def axis_substep(code, x, v, z, force, h, m, c, band, breakaway):
    """One sub-step of h with ``force`` applied: returns x, x', z and f at t + h."""
    if code == LUGRE:
        return lugre_substep(x, v, z, force, h, m, c)
    v, friction = static_substep(code, x, v, force, h, m, c, band, breakaway)
    return x + h * v, v, z, friction


@kernel
def advance_axis(code, x, v, z, u, disturbance, h, m, c, band, earlier, switch):
    """One axis over len(disturbance) sub-steps of h: returns x, x', z, friction.

    The force ``earlier`` acts for the first ``switch`` sub-steps (a fraction of one included),
    ``u`` from then on: a command that takes effect inside the period (command_hold.py's
    delay). With ``switch`` 0, ``u`` is held over the whole period.
    """
    friction = 0.0
    breakaway = breakaway_level(code, c)
    for i in range(disturbance.size):
        d = disturbance[i]
        if switch >= i + 1.0:
            x, v, z, friction = axis_substep(code, x, v, z, earlier - d, h, m, c, band, breakaway)
        elif switch > i:        # the command changes inside this sub-step: two pieces
            first = (switch - i) * h
            x, v, z, friction = axis_substep(code, x, v, z, earlier - d, first, m, c, band,
                                             breakaway)
            x, v, z, friction = axis_substep(code, x, v, z, u - d, h - first, m, c, band,
                                             breakaway)
        else:
            x, v, z, friction = axis_substep(code, x, v, z, u - d, h, m, c, band, breakaway)
    return x, v, z, friction


class ServoPlant:
    """One axis, or a batch of identical axes driven by different commands.

    Parameters
    ----------
    config
        Mass, friction model and coefficients, disturbance, noise and sub-step.
    batch
        The number of identical axes.
    position, velocity
        The initial state; the bristles start relaxed.

    References
    ----------
    C. Canudas de Wit, H. Olsson, K. J. Astrom, P. Lischinsky, A new model for control of
    systems with friction, IEEE Trans. Automatic Control 40(3), 1995 (LuGre).
    """

    def __init__(self, config: PlantConfig = PlantConfig(), batch: int = 1,
                 position: float = 0.0, velocity: float = 0.0):
        self._take(config, previous=None)
        self.t = 0.0
        self.x = np.full(batch, float(position))
        self.v = np.full(batch, float(velocity))
        self.z = np.zeros(batch)
        self.friction = np.zeros(batch)

    def reconfigure(self, config: PlantConfig) -> None:
        """Take a new configuration and keep the state; seeded signals restart only if changed."""
        self._take(config, previous=self.config)

    def _take(self, config: PlantConfig, previous: PlantConfig | None) -> None:
        self.config = config
        # What the compiled kernels take: model code, mass, coefficients, band.
        self.kernel_parameters = (model_code(config.friction_model), config.mass,
                                  config.friction.as_array(), config.zero_velocity_band)
        if previous is None or previous.disturbance != config.disturbance:
            self._disturbance = config.disturbance.signal()
        if previous is None or previous.noise != config.noise:
            self._noise = config.noise.source()

    def disturbance_samples(self, t0, period: float) -> np.ndarray:
        """Return d at the end of each sub-step of the periods from t0: t0.shape + (substeps,).

        Each sub-step holds the force at its end's value of d.
        """
        n = self.config.substeps(period)
        if self.config.disturbance.is_zero:
            # the usual case: the zeros the signal gives, without evaluating it (half of a node's
            # plant step, which a robot's plant takes once per joint)
            return np.zeros((n,) if isinstance(t0, float) else np.shape(t0) + (n,))
        times = np.asarray(t0, dtype=float)[..., None] + np.arange(1, n + 1) * (period / n)
        return np.ascontiguousarray(self._disturbance(times))

    def measure(self):
        """Measured (position, velocity), with the configured noise."""
        noise = self._noise(self.x.shape)
        return self.x + noise[:, 0], self.v + noise[:, 1]

    def step(self, u, period: float, t: float | None = None, earlier=0.0,
             switch: float = 0.0) -> None:
        """Advance by ``period`` seconds with the force ``u`` held (zero-order hold).

        ``t`` is when the period starts, for a caller that counts time exactly (the lockstep
        plant, from its stamps: t_k = k T as the offline loop has it); by default the plant's
        own clock, the sum of the periods so far, which drifts from k T in the last bits and
        would sample d(t) at other times than the offline loop. ``earlier`` acts for the first
        ``switch`` sub-steps, before ``u`` takes over (``advance_axis``; a delayed command).
        """
        u = np.asarray(u, dtype=float)
        if u.shape != self.x.shape:      # one force for every axis (what a node passes)
            u = np.broadcast_to(u, self.x.shape)
        earlier = np.broadcast_to(np.asarray(earlier, dtype=float), self.x.shape)
        if t is not None:
            self.t = t
        d = self.disturbance_samples(self.t, period)
        code, m, c, band = self.kernel_parameters
        c = drifted(c, self.config.fc_drift, self.t)
        for b in range(self.x.size):
            self.x[b], self.v[b], self.z[b], self.friction[b] = advance_axis(
                code, self.x[b], self.v[b], self.z[b], u[b], d, period / d.size, m, c, band,
                earlier[b], switch)
        self.t += period
