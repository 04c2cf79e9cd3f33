# SPDX-License-Identifier: Apache-2.0
"""A robot arm from its URDF with LuGre friction at every joint, advanced one period at a time.

    M(q) q'' + C(q, q') q' + g(q) + f(q', z) = tau,   f_j of (23)-(25) with joint j's coefficients

The rigid body (rigid_body.py, Pinocchio) and the joints' stiff bristle states are integrated
together, by the axis's scheme (plant.py): TR-BDF2 sub-steps on (q, q', z), a trapezoidal stage
then a BDF2 one, each an implicit solve. L-stable and of second order, as for the axis; the test
suite checks the order, the energy of the arm without friction, and the agreement with an
independent solution of the closed-form two-link arm.

Each stage solves, for q'1 with q1 = qs + beta h q'1 and z1 from backward Euler of (23),

    M(q1) (q'1 - q's) / (beta h) + C(q1, q'1) q'1 + g(q1) + f(q'1, z1(q'1)) = tau.

The stiff part is the friction's, joint by joint; the rigid body's is not stiff over a sub-step.
So Newton takes the Jacobian M(q1) / (beta h) + diag(df_j / dq'_j): M once per stage, the
residual's rigid-body part by one RNEA per iteration, and the friction with its exact
derivative inside one compiled call (``friction_correction``), which solves the friction's
nonlinearity to convergence against the linearised rigid body. The rigid body's Coriolis and
configuration terms left out of the Jacobian shrink each correction by beta h times their size
relative to M: a few iterations end the solve.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

import numpy as np

from .friction import FC, FS, FV, SIGMA0, SIGMA1, VS, FrictionCoefficients, lugre_sigma0_g
from .jit import kernel
from .plant import (
    DEFAULT_MAX_SUBSTEP,
    NEWTON_MAX_ITERATIONS,
    NEWTON_TOLERANCE,
    TRBDF2_BETA,
    TRBDF2_C_NEW,
    TRBDF2_C_OLD,
)
from .rigid_body import RigidBody

# A stage's correction below this, relative to 1 rad/s + |q'|, ends its Newton iterations. Each
# iteration solves the friction exactly (to NEWTON_TOLERANCE); what is left is the rigid body's
# linearisation, which shrinks by beta h |dC/dq'| / |M| (some 3e-4 on the UR5) per iteration:
# after a correction of 1e-9 rad/s the error left is near 1e-13, as the axis's stop leaves it.
RIGID_BODY_TOLERANCE = 1e-9
# Times a sub-step whose Newton does not converge is halved, at most, before the plant gives up.
MAX_HALVINGS = 10


class IntegrationError(ArithmeticError):
    """The arm's state cannot be advanced: Newton does not converge even in the least sub-step."""


@kernel
def bristles(v, z, h, c, z1, friction, slope):
    """Backward Euler of (23) over h from z at the velocities v, per joint.

    Writes z1, the friction f = sigma0 z1 + sigma1 (z1 - z) / h + fv v and df/dv.
    """
    for j in range(v.size):
        cj = c[j]
        sigma0 = cj[SIGMA0]
        if sigma0 == 0.0:       # no bristles: viscous friction alone
            z1[j], friction[j], slope[j] = 0.0, cj[FV] * v[j], cj[FV]
            continue
        stribeck = cj[FS] - cj[FC]
        hump = stribeck * math.exp(-(v[j] / cj[VS]) ** 2)
        inv_g = 1.0 / (cj[FC] + hump)                    # 1 / (sigma0 g(x')), (25)
        speed = abs(v[j])
        inv_den = 1.0 / (1.0 + h * speed * sigma0 * inv_g)
        z1[j] = (z[j] + h * v[j]) * inv_den
        sign = 1.0 if v[j] > 0.0 else (-1.0 if v[j] < 0.0 else 0.0)
        da = sigma0 * inv_g * (sign + speed * hump * 2.0 * v[j] / (cj[VS] * cj[VS]) * inv_g)
        dz1 = h * (1.0 - z1[j] * da) * inv_den
        friction[j] = sigma0 * z1[j] + cj[SIGMA1] * (z1[j] - z[j]) / h + cj[FV] * v[j]
        slope[j] = (sigma0 + cj[SIGMA1] / h) * dz1 + cj[FV]


@kernel
def _solve(a, b):
    """X with a x = b, a square and nonsingular: Gaussian elimination with partial pivoting."""
    n = b.size
    a, x = a.copy(), b.copy()
    for k in range(n):
        p = k + np.argmax(np.abs(a[k:, k]))
        if p != k:
            for j in range(n):
                a[k, j], a[p, j] = a[p, j], a[k, j]
            x[k], x[p] = x[p], x[k]
        for i in range(k + 1, n):
            f = a[i, k] / a[k, k]
            for j in range(k, n):
                a[i, j] -= f * a[k, j]
            x[i] -= f * x[k]
    for k in range(n - 1, -1, -1):
        s = x[k]
        for j in range(k + 1, n):
            s -= a[k, j] * x[j]
        x[k] = s / a[k, k]
    return x


@kernel
def stage_iteration(jm, rigid, tau, qs, vs, zs, h, c, q1, v1, a1, z1, friction):
    """One Newton iteration of a stage, from the rigid body's RNEA at (q1, q'1, a1) in ``rigid``.

    Solves jm d + (rigid - tau) + f(q'1 + d) = 0 for d, the joints' friction f after h from
    zs, to convergence (jm is M / h: the rigid body linearised), and moves (q1, q'1, a1) by d,
    z1 and f with them. Returns whether d was below the tolerance: the stage has converged.
    """
    n = v1.size
    residual0 = rigid - tau
    d = np.zeros(n)
    slope = np.empty(n)
    jacobian = jm.copy()
    for _ in range(NEWTON_MAX_ITERATIONS):
        bristles(v1 + d, zs, h, c, z1, friction, slope)
        residual = jm @ d + residual0 + friction
        for j in range(n):
            jacobian[j, j] = jm[j, j] + slope[j]
        step = _solve(jacobian, residual)
        d -= step
        if np.all(np.abs(step) < NEWTON_TOLERANCE * (1.0 + np.abs(v1 + d))):
            break
    converged = True
    for j in range(n):
        v1[j] += d[j]
        converged = converged and abs(d[j]) < RIGID_BODY_TOLERANCE * (1.0 + abs(v1[j]))
        q1[j] = qs[j] + h * v1[j]
        a1[j] = (v1[j] - vs[j]) / h
    bristles(v1, zs, h, c, z1, friction, slope)
    return converged


@kernel
def bristle_rates(v, z, c):
    """Z' of (23) and the friction f of (24) at (q', z), per joint."""
    z_dot, friction = np.empty(v.size), np.empty(v.size)
    for j in range(v.size):
        cj = c[j]
        if cj[SIGMA0] == 0.0:
            z_dot[j], friction[j] = 0.0, cj[FV] * v[j]
            continue
        z_dot[j] = v[j] - abs(v[j]) * z[j] * cj[SIGMA0] / lugre_sigma0_g(v[j], cj)
        friction[j] = cj[SIGMA0] * z[j] + cj[SIGMA1] * z_dot[j] + cj[FV] * v[j]
    return z_dot, friction


@dataclass(frozen=True)
class Payload:
    """A point mass at the last link from ``start`` s of the run on (rigid_body.set_payload)."""

    mass: float = 0.0
    start: float = 0.0

    def __post_init__(self):
        if not (math.isfinite(self.mass) and self.mass >= 0):
            raise ValueError(f"payload.mass must be finite and >= 0 (kg), got {self.mass}")
        if not (math.isfinite(self.start) and self.start >= 0):
            raise ValueError(f"payload.start must be finite and >= 0 (s), got {self.start}")

    def at(self, t: float) -> float:
        return self.mass if t >= self.start else 0.0


class ArmPlant:
    """A URDF's joints with LuGre friction, one force or torque per joint.

    Parameters
    ----------
    body
        The rigid body (its gravity and payload mass as the plant then sets them).
    friction
        Each joint's LuGre coefficients, in ``body.names`` order.
    max_substep
        The longest sub-step, s.
    payload
        The payload and when it is attached.
    position, velocity
        The initial state, one per joint or one for all; the bristles start relaxed.
    """

    def __init__(self, body: RigidBody, friction: Sequence[FrictionCoefficients],
                 max_substep: float = DEFAULT_MAX_SUBSTEP, payload: Payload = Payload(),
                 position=0.0, velocity=0.0):
        if len(friction) != body.size:
            raise ValueError(f"{len(friction)} friction models for {body.size} joints")
        if not max_substep > 0:
            raise ValueError(f"max_substep must be > 0, got {max_substep}")
        self.body = body
        self.coefficients = np.array([c.as_array() for c in friction])
        self.max_substep = max_substep
        self.payload = payload
        n = body.size
        self.q = np.array(np.broadcast_to(np.asarray(position, dtype=float), (n,)))
        self.v = np.array(np.broadcast_to(np.asarray(velocity, dtype=float), (n,)))
        if not (np.all(np.isfinite(self.q)) and np.all(np.isfinite(self.v))):
            raise ValueError("the arm's initial position and velocity must be finite")
        self.z = np.zeros(n)
        self.friction = np.zeros(n)
        self.t = 0.0
        self.iterations = 0     # RNEA-corrected Newton iterations so far (the cost benchmark)
        self.halvings = 0       # sub-steps done again as two halves, their Newton unconverged

    def reconfigure(self, friction: Sequence[FrictionCoefficients], payload: Payload,
                    gravity: float) -> None:
        """Take new friction coefficients, payload and gravity (a live change); keep the state."""
        if len(friction) != self.body.size:
            raise ValueError(f"{len(friction)} friction models for {self.body.size} joints")
        self.coefficients = np.array([c.as_array() for c in friction])
        self.payload = payload
        self.body.gravity = gravity

    def substeps(self, period: float) -> int:
        return max(1, math.ceil(period / self.max_substep - 1e-9))

    def step(self, u, period: float, t: float | None = None, earlier=0.0,
             switch: float = 0.0) -> None:
        """Advance by ``period`` with the joint torques ``u`` held, as ServoPlant.step.

        ``earlier`` acts for the first ``switch`` sub-steps (a delayed command); the payload
        is attached at the first period that starts at or after its start.
        """
        if t is not None:
            self.t = t
        mass = self.payload.at(self.t)
        if mass != self.body.payload_mass:
            self.body.set_payload(mass)
        n = self.substeps(period)
        h = period / n
        u, earlier = (x if isinstance(x, np.ndarray) and x.shape == self.q.shape
                      else np.broadcast_to(np.asarray(x, dtype=float), self.q.shape)
                      for x in (u, earlier))
        for i in range(n):
            if switch >= i + 1.0:
                self._substep(earlier, h)
            elif switch > i:        # the command changes inside this sub-step: two pieces
                first = (switch - i) * h
                self._substep(earlier, first)
                self._substep(u, h - first)
            else:
                self._substep(u, h)
        self.t += period

    def _substep(self, tau, h: float, halvings: int = 0) -> None:
        """TR-BDF2 over h, as plant.lugre_substep, on the whole arm.

        Where a stage's Newton does not converge (the rigid body's linearisation, which the
        Jacobian leaves out, is not small over h: a falling humanoid's limbs), the sub-step is
        done as two of h / 2, down to 2^-MAX_HALVINGS of it; the state never becomes NaN.
        """
        bh = TRBDF2_BETA * h
        q, v, z = self.q, self.v, self.z
        z_dot, friction = bristle_rates(v, z, self.coefficients)
        a = self.body.forward_dynamics(q, v, tau - friction)
        vs = v + bh * a
        gamma = self._stage(q + bh * v, vs, z + bh * z_dot, tau, bh, a)
        # the BDF2 stage starts from the acceleration the trapezoidal one ended with
        end = gamma and self._stage(
            TRBDF2_C_NEW * gamma[0] - TRBDF2_C_OLD * q, TRBDF2_C_NEW * gamma[1] - TRBDF2_C_OLD * v,
            TRBDF2_C_NEW * gamma[2] - TRBDF2_C_OLD * z, tau, bh, (gamma[1] - vs) / bh)
        if end:
            self.q, self.v, self.z = end
        elif halvings < MAX_HALVINGS:
            self.halvings += 1
            self._substep(tau, h / 2, halvings + 1)
            self._substep(tau, h / 2, halvings + 1)
        else:
            raise IntegrationError(
                f"the arm's integration does not converge at t = {self.t:.6f} s even in "
                f"sub-steps of {h:.3g} s (|q'| up to {np.abs(v).max():.3g}, |tau| up to "
                f"{np.abs(tau).max():.3g}): lower max_substep, or check the URDF's inertias")

    def _stage(self, qs, vs, zs, tau, bh, a):
        """Solve y1 = ys + bh f(y1) for y = (q, q', z); return q1, q'1, z1 (module text).

        Newton starts from q'1 = q's + bh a, ``a`` the acceleration last known. None where it
        does not converge to a finite state.
        """
        body, c = self.body, self.coefficients
        v1 = vs + bh * a
        q1 = qs + bh * v1
        a1 = a.copy()
        jm = body.mass_matrix(q1) / bh
        z1, friction = np.empty_like(v1), np.empty_like(v1)
        for _ in range(NEWTON_MAX_ITERATIONS):
            self.iterations += 1
            if stage_iteration(jm, body.rnea(q1, v1, a1), tau, qs, vs, zs, bh, c, q1, v1, a1,
                               z1, friction):
                break
        else:
            return None
        if not (np.isfinite(v1).all() and np.isfinite(z1).all()):
            return None
        self.friction = friction
        return q1, v1, z1

    def energy(self) -> float:
        """Return the rigid body's kinetic plus potential energy, J."""
        return self.body.energy(self.q, self.v)
