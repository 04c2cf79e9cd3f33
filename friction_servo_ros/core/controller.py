# SPDX-License-Identifier: Apache-2.0
"""The unified adaptive law of Ge, Lee & Ren (2001), sampled at the control rate.

    e = xd - x,  r = e' + lambda e,  x''r = x''d + lambda e'                      (26)-(29)
    u = m^ x''r + S^T P^ + k1 r + ur + ki * integral(r)                           (30)
    theta^' = Gamma phi r - sigma theta^,  theta^ = [m^; P^],  phi = [x''r; S]    (33), (42)

Discretisation. Each sample first integrates the estimate over the period with the present phi
and r, then computes u with the *updated* estimate. The textbook order, u from the previous
sample's estimate, puts a one-sample delay into the loop that adaptation and mass form. That
loop is an oscillator whose squared frequency is phi^T Gamma phi / m; with the paper's RBF gains
(100 nodes near 1, Gamma = 100) and the initial x''r = lambda e'(0) = 50 pi it lies far above
the sample rate, and the delayed update diverges within milliseconds at 1 kHz. Updating first is
the semi-implicit (symplectic) Euler step of that oscillator, which adds no energy to it as
long as its frequency times the period stays well below 2. The paper's model cases meet that at
1 kHz; its RBF case starts at omega T = 1.6 at 1 kHz and diverges there too, and is bounded and
within 20 % of the continuous loop from 3 kHz on, so its configuration runs at 5 kHz
(omega T = 0.3). The scheme converges to
the continuous law as the period shrinks; the test oracle checks both.

Engagement. The continuous law converges from any error, the sampled one only from errors that
keep phi^T Gamma phi r small: a position error e enters r as lambda e, and one step of (33)
from r = 28 m/s, x''r = 157 m/s^2 (0.5 m off the paper's reference) makes m^ = 44 kg, beyond
the 2 / (lambda T) = 40 kg at which m^ lambda e' alone is an unstable derivative feedback at
1 kHz. So a law does not start on a position error: at its first sample (after construction,
``reset`` or ``engage``) it takes the offset p0 = x - xd and tracks xd + p0 h(s) instead, with
h(s) = 1 - 10 s^3 + 15 s^4 - 6 s^5 and s the time since engaging over ``engage`` seconds:
e = 0 at that sample, and h' = h'' = 0 at both ends, so the modified reference joins xd with
no step in position, velocity or acceleration. This is joint_trajectory_controller's rule of
planning from the current position, for a reference that is given, not planned.
With ``engage_velocity`` it joins the velocity too: with w0 = x' - xd' at that sample it adds
w0 D g(s), g(s) = s - 6 s^3 + 8 s^4 - 3 s^5 (g(0) = 0, g'(0) = 1, g(1) = g'(1) = g''(1) =
g''(0) = 0, D the duration), so e' = 0 and r = 0 at the first sample as well. Section 4 starts
on a velocity error (x'(0) = 0, xd'(0) = pi): r(0) = pi, the first steps drive m^ hard, and
on a loop with delay that takes it past its margin within ten cycles (doc/theory.md). Without
``engage_velocity`` the law starts on that error as the paper's does, and its cases, which
start on the reference's position, run exactly as the paper's.
With ``engage_speed`` the position's join takes longer from far away: its speed, p0 h'(s) / D
at most 15/8 p0 / D, stays within ``engage_speed``, so D = max(``engage``, 15/8 abs(p0) /
``engage_speed``). A fixed D asks a join from metres off for tens of m/s^2, which a law
without a mass term follows too far behind (the PID-type law faulted so from 1.7 m); under the
speed bound its peak acceleration, 10/sqrt(3) p0 / D^2, falls as the offset grows. The
velocity's join keeps ``engage``: over a longer D its excursion w0 D g(s) would grow with it.

Normalised step ("normalized"). The gradient step T Gamma phi r changes u, through phi^T,
by T phi^T Gamma phi r: with a large regressor that is a gain of far more than k1 per sample.
Divided by 1 + T phi^T Gamma phi, the change is below r (N per m/s) whatever phi and T are,
and for a small T phi^T Gamma phi the step is the gradient step. It is the normalised gradient
of Ioannou & Sun, Robust Adaptive Control, ch. 4.3, with its normalising signal taken over one
period: a different discretisation of (33), not the paper's. Normalising breaks the exact
cancellation of the cross term m~ x''r r in the derivative of (33)'s Lyapunov function, and
with it the guarantee that m^ stays near m: measured here, m^ swung below zero, where
m^ x''r turns into positive velocity feedback, and the loop diverged. So the normalised step
needs the projection of m^ onto m^ >= mass_min > 0, and the configuration asks for it.

Anti-windup, with u_max. Conditional integration (clamping): while the command sits on the
limit and r would push it further, the integral of r and theta^ keep their values, since both
move u in the direction of r (ki T r and T phi^T Gamma phi r). The saturation the step tests is
the previous sample's; the first sample on the limit still integrates.

Safety, the last step of every sample (a drive's faults). With ``error_limit``, a tracking
error abs(e) at or beyond it; with ``saturation_time``, a command on +-u_max for longer (the
time on the limit less the time off it, so that chattering from limit to limit counts); and
always a command that is not finite: each latches a fault (FAULTS), and from that sample on the
command is 0 (torque off), theta^ and the integral stand still, until ``reset``. The clamp at
u_max comes first, so no command beyond it, finite or not, ever leaves a law.

Every gain may differ per batch entry, so a grid of gains runs as one loop.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math
from typing import NamedTuple

import numpy as np

from .jit import kernel
from .model_compensation import Compensation, ModelCompensation, estimate
from .regressors import Basis, Regressor, evaluate

ROBUST_TERMS = ("none", "sgn", "tanh", "saturation")   # ur of (30), (38)-(41)
# The step of theta^ per sample: the paper's gradient law (33)/(42), or that step divided by
# 1 + T phi^T Gamma phi (see "Normalised step" above; not the paper's law).
ADAPTATIONS = ("gradient", "normalized")
ENGAGE_DURATION = 0.5   # s over which a law joins the reference from the measured position
# m/s (rad/s): the join's speed at most (the nodes' engage.speed), above the shipped
# references' pi/2 m/s; a join from up to 0.53 m off still lasts ENGAGE_DURATION
JOIN_SPEED = 2.0
DIVERGENCE_LIMIT = 10.0     # m: a tracking error beyond this counts as a diverged loop
# The nodes' faults by default, as a drive's: a following error of a few centimetres on the
# shipped 0.5 m references (the adaptive and model-based laws follow within 3 cm, engaged; the
# PID-type law at k1 = 10 within 6 cm, and config/pid.yaml sets its own), a command on its limit
# for a quarter of a second (engaging over 0.5 s onto a reference 3 m off, after a long pause,
# takes the shipped 100 N for some 0.2 s).
FOLLOWING_ERROR_LIMIT = 0.05    # m
SATURATION_TIMEOUT = 0.25       # s
NONE, SGN, TANH, SATURATION = range(len(ROBUST_TERMS))

# What one sample of the law reports, in this column order.
# ``engage_offset`` is what engagement adds to xd (zero once the law has joined the reference):
# e, e_dot and r are the law's, against xd + engage_offset.
# ``fault`` is the latched fault's code (FAULTS; 0: none).
# ``u_dynamics`` is a robot's rigid-body term (arm_law.py; zero for an axis's law).
OUTPUTS = ("u", "e", "e_dot", "r", "xr_ddot", "u_mass", "u_friction", "u_feedback", "u_robust",
           "u_integral", "engage_offset", "fault", "u_dynamics")
(U, E, E_DOT, R, XR_DDOT, U_MASS, U_FRICTION, U_FEEDBACK, U_ROBUST, U_INTEGRAL,
 ENGAGE_OFFSET, FAULT_OUT, U_DYNAMICS) = range(len(OUTPUTS))

# The law's scalar settings as the kernel reads them: one float row per batch entry, under named
# indices as friction.py's coefficients are, so that a new gain is a name here and a value in
# ControllerConfig.kernel_gains. The robust term's code and the normalised flag are small
# integers, exact as floats.
GAINS = ("k1", "lambda", "ki", "k2", "robust", "eps_r", "sigma", "u_max", "normalized",
         "mass_min", "mass_max", "engage", "engage_velocity", "error_limit", "saturation_time",
         "engage_speed")
(K1, LAMBDA, KI, K2, ROBUST, EPS_R, SIGMA, U_MAX, NORMALIZED, MASS_MIN, MASS_MAX,
 ENGAGE, ENGAGE_VELOCITY, ERROR_LIMIT, SATURATION_TIME, ENGAGE_SPEED) = range(len(GAINS))
# What the law carries from sample to sample besides theta^, in LawAxis.memory: the integral of
# r; the observer's bristle state z^; whether the law has engaged (0: it engages at its next
# sample, so that zeroed memory is a fresh law), the position offset it blends out and the time
# since it engaged, and the velocity offset; the sign of the last command's saturation (0: not
# saturated) and for how long it has stood on the limit; the latched fault (FAULTS; 0: none);
# how long the join lasts.
MEMORY = ("integral", "z_hat", "engaged", "offset", "since_engaged", "saturated",
          "velocity_offset", "pinned_for", "fault", "join_duration")
(INTEGRAL, Z_HAT, ENGAGED, OFFSET, SINCE_ENGAGED, SATURATED, VELOCITY_OFFSET, PINNED_FOR,
 FAULT, JOIN_DURATION) = range(len(MEMORY))
# What stops a law (code i + 1 in memory and in the ``fault`` output).
FAULTS = ("following_error", "saturation", "not_finite")
FOLLOWING_ERROR, SATURATION_FAULT, NOT_FINITE = range(1, len(FAULTS) + 1)


class LawModel(NamedTuple):
    """What a run of the law keeps fixed: the regressor S and the fixed-model term F^."""

    basis: Basis
    compensation: Compensation


class LawAxis(NamedTuple):
    """The law of one axis: its gains and its state, which ``law_step`` updates in place.

    The same fields with a leading batch dimension hold a whole batch (AdaptiveController.axes).
    """

    gains: np.ndarray       # (G,) see GAINS
    gamma: np.ndarray       # (n,) diag(Gamma) over [m^; P^]
    theta: np.ndarray       # (n,) theta^ = [m^; P^]
    memory: np.ndarray      # (len(MEMORY),) see MEMORY
    phi: np.ndarray         # (n,) [x''r; S] of the latest sample


@dataclass(frozen=True)
class ControllerConfig:
    """Gains of (30), (33), (42); ``k1`` may be (B,) over a batch, ``gamma`` (B, n) or (n,)."""

    lambda_: float = 50.0           # lambda of (26), section 4
    k1: float | np.ndarray = 10.0   # feedback gain of (30)
    ki: float = 0.0                 # integral gain of (30); section 4 uses 0
    k2: float = 0.0  # robust gain of (30); section 4 uses 0, Theorem 1 asks >= b_d
    robust: str = "tanh"  # ur: k2 sgn(r), k2 tanh(r / eps_r) (38)-(41), or k2 sat(r / eps_r)
    eps_r: float = 0.01             # boundary-layer width of the tanh and saturation terms
    gamma: float | np.ndarray = 0.0  # diag(Gamma) over [m^; P^], one value or one per entry
    sigma: float = 0.0              # sigma-modification of (42); 0 gives (33)
    theta0: float | np.ndarray = 0.0  # theta^(0); section 4 starts from 0
    u_max: float = 0.0              # output limit |u| <= u_max; 0 means none
    adaptation: str = "gradient"    # the theta^ step, see ADAPTATIONS
    mass_min: float = 0.0           # m^ projected onto [mass_min, mass_max] after each step;
    mass_max: float = 0.0           # 0: no bound on that side
    # s to join the reference from the measured position; 0, the paper's law, starts on the
    # error (the nodes' engage.duration defaults to ENGAGE_DURATION)
    engage: float = 0.0
    engage_velocity: bool = False   # join the velocity too (r = 0 at the first sample)
    # the join's speed at most, m/s: from farther off it lasts longer than ``engage``; 0: none
    # (the nodes' engage.speed defaults to JOIN_SPEED)
    engage_speed: float = 0.0
    # the safety faults: |e| at or beyond error_limit (m), the command on +-u_max for longer than
    # saturation_time (s); 0: none. The offline core stops a loop at DIVERGENCE_LIMIT by default.
    error_limit: float = DIVERGENCE_LIMIT
    saturation_time: float = 0.0
    # a fixed-model friction estimate added to S^T P^ (none for the paper's laws)
    compensation: ModelCompensation = ModelCompensation()
    # False: no m^ x''r (m^ held at 0), for a robot's joint whose inertia the rigid-body term
    # of arm_law.py carries instead
    mass_term: bool = True

    def __post_init__(self):
        if self.robust not in ROBUST_TERMS:
            raise ValueError(
                f"unknown robust term {self.robust!r}; choose one of {', '.join(ROBUST_TERMS)}"
            )
        if self.adaptation not in ADAPTATIONS:
            raise ValueError(
                f"unknown adaptation {self.adaptation!r}; choose one of {', '.join(ADAPTATIONS)}"
            )
        checks = {
            "lambda > 0": self.lambda_ > 0,
            "eps_r > 0": self.eps_r > 0,
            "ki >= 0": self.ki >= 0,
            "k2 >= 0": self.k2 >= 0,
            "sigma >= 0": self.sigma >= 0,
            "u_max >= 0": self.u_max >= 0,
            "mass_min >= 0": self.mass_min >= 0,
            "mass_max = 0 or >= mass_min": self.mass_max == 0 or self.mass_max >= self.mass_min,
            "engage >= 0": self.engage >= 0,
            "engage_speed >= 0": self.engage_speed >= 0,
            "error_limit >= 0": self.error_limit >= 0,
            "saturation_time >= 0": self.saturation_time >= 0,
            "u_max > 0 with a saturation_time": self.saturation_time == 0 or self.u_max > 0,
            "mass_min > 0 with the normalized step, which lets m^ through 0 otherwise":
                self.adaptation != "normalized" or self.mass_min > 0 or not self.mass_term,
            "k1 >= 0": np.all(np.asarray(self.k1) >= 0),
            "gamma >= 0": np.all(np.asarray(self.gamma) >= 0),
        }
        bad = [rule for rule, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"controller gains out of range: need {', '.join(bad)}")

    def batch_arrays(self, size: int, batch: int):
        """k1 (B,), gamma (B, n) and theta0 (B, n) for an estimate of ``size`` entries."""
        def shaped(value, name, shape):
            a = np.asarray(value, dtype=float)
            if a.ndim >= 1 and a.shape[-1] not in (1, shape[-1]):
                raise ValueError(f"{name} has {a.shape[-1]} entries; the estimate [m^; P^] has "
                                 f"{shape[-1]} (1 + {shape[-1] - 1} regressor terms)")
            return np.array(np.broadcast_to(a, shape), dtype=float)  # a writable copy
        return (shaped(self.k1, "k1", (batch,)), shaped(self.gamma, "gamma", (batch, size)),
                shaped(self.theta0, "theta0", (batch, size)))

    def kernel_gains(self, k1: np.ndarray) -> np.ndarray:
        """Return the (B, len(GAINS)) rows ``law_step`` reads, for the batch's k1 (B,)."""
        k1 = np.asarray(k1, dtype=float)
        gains = np.empty((k1.size, len(GAINS)))
        gains[:, K1] = k1
        gains[:, LAMBDA], gains[:, KI], gains[:, K2] = self.lambda_, self.ki, self.k2
        gains[:, ROBUST], gains[:, EPS_R] = ROBUST_TERMS.index(self.robust), self.eps_r
        gains[:, SIGMA], gains[:, U_MAX] = self.sigma, self.u_max
        gains[:, NORMALIZED] = self.adaptation == "normalized"
        if self.mass_term:
            gains[:, MASS_MIN], gains[:, MASS_MAX] = self.mass_min, self.mass_max
        else:
            gains[:, MASS_MIN] = gains[:, MASS_MAX] = 0.0
        gains[:, ENGAGE], gains[:, ENGAGE_VELOCITY] = self.engage, self.engage_velocity
        gains[:, ENGAGE_SPEED] = self.engage_speed
        gains[:, ERROR_LIMIT], gains[:, SATURATION_TIME] = self.error_limit, self.saturation_time
        return gains

    def law_axes(self, regressor: Regressor, batch: int) -> LawAxis:
        """Make B laws for ``regressor``, each at its theta^(0), integral and z^ zero."""
        k1, gamma, theta0 = self.batch_arrays(regressor.size + 1, batch)
        if not self.mass_term:
            gamma[:, 0] = theta0[:, 0] = 0.0
        return LawAxis(self.kernel_gains(k1), gamma, theta0, np.zeros((batch, len(MEMORY))),
                       np.zeros((batch, regressor.size + 1)))

    def law_model(self, regressor: Regressor) -> LawModel:
        return LawModel(regressor.basis, self.compensation.kernel)


@kernel
def law_step(x, v, reference, period, axis, model, out):
    """Run one sample of (30) with (33)/(42) for one axis.

    The law acts at the measured (x, x') and the reference (xd, xd', xd''), plus the
    fixed-model estimate of ``model.compensation`` (model_compensation.py); it updates ``axis``
    in place and writes OUTPUTS into ``out``.
    """
    if law_terms(x, v, reference, period, axis, model, out):
        law_output(period, axis, out)


@kernel
def law_terms(x, v, reference, period, axis, model, out):
    """Run the first part of ``law_step``: every term, the command unlimited in out[U].

    Returns False for a law that has faulted, whose outputs are then final. A robot's law
    (arm_law.py) adds its rigid-body term between this and ``law_output``, so that the limits
    and faults judge the whole command.
    """
    xd, vd, ad = reference
    g, gamma, theta, phi, memory = axis.gains, axis.gamma, axis.theta, axis.phi, axis.memory
    lam, k2, eps_r = g[LAMBDA], g[K2], g[EPS_R]
    if memory[FAULT] != 0.0:        # stopped: torque off, nothing moves until reset
        for j in range(out.size):
            out[j] = 0.0
        out[E], out[E_DOT] = xd - x, vd - v
        out[R], out[FAULT_OUT] = out[E_DOT] + lam * out[E], memory[FAULT]
        return False
    if memory[ENGAGED] == 0.0:
        memory[ENGAGED], memory[SINCE_ENGAGED] = 1.0, 0.0
        memory[OFFSET] = x - xd if g[ENGAGE] > 0.0 else 0.0
        memory[VELOCITY_OFFSET] = v - vd if g[ENGAGE] > 0.0 and g[ENGAGE_VELOCITY] else 0.0
        memory[JOIN_DURATION] = g[ENGAGE]
        if g[ENGAGE_SPEED] > 0.0:      # h' peaks at 15/8 (s = 1/2)
            memory[JOIN_DURATION] = max(g[ENGAGE],
                                        1.875 * abs(memory[OFFSET]) / g[ENGAGE_SPEED])
    offset = 0.0
    if memory[OFFSET] != 0.0 or memory[VELOCITY_OFFSET] != 0.0:
        duration = memory[JOIN_DURATION]
        s = memory[SINCE_ENGAGED] / duration
        if s >= 1.0:
            memory[OFFSET] = memory[VELOCITY_OFFSET] = 0.0
        else:
            p0 = memory[OFFSET]
            offset = p0 * (1.0 - s * s * s * (10.0 - 15.0 * s + 6.0 * s * s))
            xd += offset
            vd -= p0 * 30.0 * s * s * (1.0 - s) * (1.0 - s) / duration
            ad -= p0 * 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (duration * duration)
            # the velocity over engage.duration alone: its excursion w0 D g grows with D
            w0, duration = memory[VELOCITY_OFFSET], g[ENGAGE]
            s = memory[SINCE_ENGAGED] / duration
            if w0 != 0.0 and s < 1.0:       # w0 D g(s), g = s - 6 s^3 + 8 s^4 - 3 s^5
                joined = w0 * duration * s * (1.0 - s * s * (6.0 - 8.0 * s + 3.0 * s * s))
                offset += joined
                xd += joined
                vd += w0 * (1.0 - s * s * (18.0 - 32.0 * s + 15.0 * s * s))
                ad -= w0 * 12.0 * s * (3.0 - 8.0 * s + 5.0 * s * s) / duration
            memory[SINCE_ENGAGED] += period
    e = xd - x
    e_dot = vd - v
    r = e_dot + lam * e
    xr_ddot = ad + lam * e_dot
    phi[0] = xr_ddot
    evaluate(model.basis, x, v, phi[1:])
    scale = 1.0
    if g[NORMALIZED]:
        weight = 0.0
        for j in range(theta.size):
            weight += gamma[j] * phi[j] * phi[j]
        scale = 1.0 / (1.0 + period * weight)
    # Anti-windup: on the limit, with r pushing further, neither theta^ nor the integral moves.
    frozen = memory[SATURATED] * r > 0.0
    if not frozen:
        sigma = g[SIGMA]
        for j in range(theta.size):
            theta[j] += period * (scale * gamma[j] * phi[j] * r - sigma * theta[j])
    # Projection onto mass_min <= m^ <= mass_max (in the Gamma^-1 metric, for a diagonal Gamma,
    # a clip): while the true mass lies inside, the projected estimate is never farther from
    # it, so the Lyapunov argument of (33) survives; m^ can neither turn negative nor wind up.
    mass_min, mass_max = g[MASS_MIN], g[MASS_MAX]
    if mass_min > 0.0 and theta[0] < mass_min:
        theta[0] = mass_min
    if mass_max > 0.0 and theta[0] > mass_max:
        theta[0] = mass_max
    if not frozen:
        memory[INTEGRAL] += period * r
    u_friction = estimate(model.compensation, x, v, vd, r, period, memory[Z_HAT:Z_HAT + 1])
    for j in range(1, theta.size):
        u_friction += phi[j] * theta[j]
    robust = g[ROBUST]
    if k2 == 0.0:
        u_robust = 0.0
    elif robust == SGN:
        u_robust = k2 * (1.0 if r > 0.0 else (-1.0 if r < 0.0 else 0.0))
    elif robust == TANH:
        u_robust = k2 * math.tanh(r / eps_r)
    elif robust == SATURATION:
        u_robust = k2 * min(1.0, max(-1.0, r / eps_r))
    else:
        u_robust = 0.0
    out[E], out[E_DOT], out[R], out[XR_DDOT] = e, e_dot, r, xr_ddot
    out[U_MASS], out[U_FRICTION], out[U_FEEDBACK] = theta[0] * xr_ddot, u_friction, g[K1] * r
    out[U_ROBUST], out[U_INTEGRAL] = u_robust, g[KI] * memory[INTEGRAL]
    out[ENGAGE_OFFSET] = offset
    out[U_DYNAMICS] = out[FAULT_OUT] = 0.0     # law_output judges the fault
    out[U] = out[U_MASS] + u_friction + out[U_FEEDBACK] + u_robust + out[U_INTEGRAL]
    return True


@kernel
def law_output(period, axis, out):
    """Run the last part of ``law_step``: the clamp at u_max and the faults, on out[U].

    ``out[U_DYNAMICS]`` (a robot's rigid-body term, written by its caller) is part of it.
    """
    g, memory = axis.gains, axis.memory
    u_max = g[U_MAX]
    u = out[U]
    if out[U_DYNAMICS] != 0.0:
        u += out[U_DYNAMICS]
    e = out[E]
    finite = math.isfinite(u)       # before the clamp, which would make an infinite u finite
    memory[SATURATED] = 0.0
    if u_max > 0.0 and abs(u) > u_max:
        memory[SATURATED] = 1.0 if u > 0.0 else -1.0
        u = u_max * memory[SATURATED]
    # Time on the limit less the time off it: a loop that chatters from limit to limit, as a
    # delayed high-gain loop does, faults too, and a brief saturation is forgotten as fast.
    if memory[SATURATED] != 0.0:
        memory[PINNED_FOR] += period
    else:
        memory[PINNED_FOR] = max(memory[PINNED_FOR] - period, 0.0)
    if not finite:
        memory[FAULT] = NOT_FINITE
    elif g[ERROR_LIMIT] > 0.0 and not abs(e) < g[ERROR_LIMIT]:
        memory[FAULT] = FOLLOWING_ERROR
    elif g[SATURATION_TIME] > 0.0 and memory[PINNED_FOR] > g[SATURATION_TIME]:
        memory[FAULT] = SATURATION_FAULT
    out[FAULT_OUT] = memory[FAULT]
    out[U] = u if memory[FAULT] == 0.0 else 0.0


@kernel
def law_steps(x, v, references, period, axes, model, out):
    """Run ``law_step`` for every axis of a batch, in one compiled call.

    ``axes`` has a leading batch dimension; each axis acts at its own (x[b], x'[b]) and
    follows its own reference row (xd, xd', xd'') = ``references[b]``: the joints of a robot
    each have theirs.
    """
    gains, gamma, theta, memory, phi = axes
    for b in range(x.size):
        law_step(x[b], v[b], (references[b, 0], references[b, 1], references[b, 2]), period,
                 LawAxis(gains[b], gamma[b], theta[b], memory[b], phi[b]), model, out[b])


@kernel
def law_terms_all(x, v, references, period, axes, model, out):
    """``law_terms`` for every axis of a batch (as law_steps); a faulted one's outputs final."""
    gains, gamma, theta, memory, phi = axes
    for b in range(x.size):
        law_terms(x[b], v[b], (references[b, 0], references[b, 1], references[b, 2]), period,
                  LawAxis(gains[b], gamma[b], theta[b], memory[b], phi[b]), model, out[b])


@kernel
def law_outputs_all(period, axes, out):
    """``law_output`` for every axis of a batch that has not faulted before this sample."""
    gains, gamma, theta, memory, phi = axes
    for b in range(out.shape[0]):
        if out[b, FAULT_OUT] == 0.0:
            law_output(period, LawAxis(gains[b], gamma[b], theta[b], memory[b], phi[b]), out[b])


class AdaptiveController:
    """The law (30) with (33)/(42) for a regressor S and a batch of B gain sets.

    Parameters
    ----------
    config
        The gains, the adaptation step, the projection, engagement and the fixed-model term;
        or a sequence of B of them, one per law (the joints of a robot), which must share the
        fixed-model term: the kernel takes one model per call.
    regressor
        The regressor S of (30): basis terms (18) and/or an RBF network (20).
    batch
        B, the number of laws run side by side (``update`` takes one state per law); with a
        sequence of configs, their number.

    References
    ----------
    S. S. Ge, T. H. Lee, S. X. Ren, Adaptive friction compensation of servo mechanisms,
    Int. J. Systems Science 32(4), 2001, equations (26)-(33) and (42).
    """

    def __init__(self, config: ControllerConfig | Sequence[ControllerConfig], regressor: Regressor,
                 batch: int = 1):
        if isinstance(config, ControllerConfig):
            self.axes = config.law_axes(regressor, batch)
        else:
            configs, config = list(config), config[0]
            if any(c.compensation != config.compensation for c in configs):
                raise ValueError("the laws of one batch share their fixed-model term")
            batch = len(configs)
            rows = [c.law_axes(regressor, 1) for c in configs]
            self.axes = LawAxis(*(np.concatenate(arrays) for arrays in zip(*rows)))
        self.config = config
        self.regressor = regressor
        self.batch = batch
        self.model = config.law_model(regressor)
        self._theta0 = self.axes.theta.copy()

    @property
    def labels(self) -> tuple[str, ...]:
        """The names of theta^'s entries, the mass first, then one per regressor term."""
        return ("m",) + self.regressor.labels

    @property
    def theta(self) -> np.ndarray:
        """(B, n) theta^ = [m^; P^]; writable, the law goes on from what is written."""
        return self.axes.theta

    @property
    def integral(self) -> np.ndarray:
        """(B,) the integral of r; writable."""
        return self.axes.memory[:, INTEGRAL]

    @property
    def observer(self) -> np.ndarray:
        """(B, 1) the observer's z^; writable."""
        return self.axes.memory[:, Z_HAT:Z_HAT + 1]

    def reset(self, law=slice(None)) -> None:
        """Set the estimates back to theta^(0), and the integral of r and z^ to zero.

        ``law`` picks the laws (an index, a slice; all by default). They engage again at their
        next sample.
        """
        self.axes.theta[law] = self._theta0[law]
        self.axes.memory[law] = 0.0

    def engage(self) -> None:
        """Join the reference again from the position measured at the next sample.

        The estimates and the integral are kept: this is what a resumed law does after a pause.
        """
        self.axes.memory[:, ENGAGED] = 0.0

    def elapse(self, seconds: float) -> None:
        """Move the join's clock by ``seconds`` beyond the periods ``update`` was given.

        A sample steps the join by its period for the next sample, as if that came a period
        later. On the wall clock it comes when it comes, and a long gap is integrated over ten
        periods at most; the reference moves on in true time meanwhile. With its clock behind,
        a velocity join from rest lagged a reference at pi m/s by 11 cm after 39 ms without a
        state, and the law faulted (``make bench-wall``).
        """
        self.axes.memory[:, SINCE_ENGAGED] += seconds

    def update(self, x, v, xd, vd, ad, period: float) -> np.ndarray:
        """One sample for every law.

        Parameters
        ----------
        x, v
            The measured position and velocity: one value, or one per law.
        xd, vd, ad
            The reference and its first two derivatives at the sample: one value each, or
            one per law.
        period
            The time the estimates integrate over, s.

        Returns
        -------
        numpy.ndarray
            (B, len(OUTPUTS)): every term of the law, column ``U`` the command.
        """
        out = np.empty((self.batch, len(OUTPUTS)))
        law_steps(*self._arguments(x, v, xd, vd, ad), float(period), self.axes, self.model, out)
        return out

    def terms(self, x, v, xd, vd, ad, period: float) -> np.ndarray:
        """``update`` up to the limits: every term, out[:, U] the command before them.

        ``finish`` then limits it, with ``out[:, U_DYNAMICS]`` added (a robot's rigid-body
        term, arm_law.py). ``terms`` then ``finish`` with nothing added is ``update``.
        """
        out = np.empty((self.batch, len(OUTPUTS)))
        law_terms_all(*self._arguments(x, v, xd, vd, ad), float(period), self.axes, self.model,
                      out)
        return out

    def finish(self, out: np.ndarray, period: float) -> None:
        """Limit and judge the commands of ``terms`` in place (law_output)."""
        law_outputs_all(float(period), self.axes, out)

    @property
    def saturated(self) -> np.ndarray:
        """Return the sign of each law's last saturation, 0 where within u_max, (B,)."""
        return self.axes.memory[:, SATURATED]

    def _arguments(self, x, v, xd, vd, ad):
        x, v = np.asarray(x, dtype=float), np.asarray(v, dtype=float)
        if x.shape != (self.batch,) or v.shape != (self.batch,):
            # one value for every axis; broadcast_to alone cost a node 6 % of its CPU
            x, v = (np.ascontiguousarray(np.broadcast_to(a, (self.batch,))) for a in (x, v))
        references = np.empty((self.batch, 3))
        references[:, 0], references[:, 1], references[:, 2] = xd, vd, ad
        return x, v, references


def carry_over(old: AdaptiveController, new: AdaptiveController, old_law=slice(None),
               new_law=slice(None)) -> None:
    """Keep in ``new`` what a live change of the law keeps from ``old``.

    ``old_law`` and ``new_law`` pick the laws (an index, a slice; all by default): a joint's
    law may move between the batches of a joint group.

    That is the integral of r, m^, the estimate of each basis term present before and after (by
    name, wherever it stands), the RBF weights only when the network is the same (centres and
    width), and the observer's z^ (the bristles do not jump). Everything else starts from
    theta^(0); so does m^ of a model-based law, which is the model's mass and not an estimate.
    """
    new.axes.memory[new_law] = old.axes.memory[old_law]
    same_network = (np.array_equal(old.regressor.centres, new.regressor.centres)
                    and old.regressor.width_sq == new.regressor.width_sq)
    fixed_mass = new.config.compensation.law != "adaptive"
    for j, label in enumerate(new.labels):
        if label == "m" and fixed_mass:
            continue
        if label in old.labels and (not label.startswith("rbf") or same_network):
            new.theta[new_law, j] = old.theta[old_law, old.labels.index(label)]
