# SPDX-License-Identifier: Apache-2.0
"""The paper's law lifted to a robot arm: a rigid-body term beside each joint's friction law.

Per joint the law is (30) as for the axis, its friction term S^T P^ adapted by (33) joint by
joint. What the axis's m^ x''r carries becomes, for the arm, one term for all joints:

    dynamics: none       nothing; each joint's own m^ x''r, the coupling and gravity left to
                         its feedback (the baseline: the single-axis laws, joint by joint)
    dynamics: model      M(q) q''r + C(q, q') q'r + g(q) from the URDF (Slotine & Li 1987):
                         the arm is known, the friction is not
    dynamics: adaptive   Y(q, q', q'r, q''r) pi^, pi^ the links' inertial parameters (or the
                         payload's alone, ``adapt: payload``), with the update of (33):
                         pi^' = Gamma Y^T r

with q'r = q'd + lambda e and q''r = q''d + lambda e' per joint, the reference as each joint's
engagement shapes it. With the rigid-body term the joints' m^ x''r is left out (their
``mass_term`` off). The adaptive step takes the joints' other rules with it: the update before
the command, the normalised step where the joints' laws take it, a projection (every mass
entry >= 0), and anti-windup (a joint on its limit with r pushing further adds nothing to the
update). The limits and faults then judge each joint's whole command.

With the Christoffel C, M' - 2 C is skew (rigid_body.py), and V = r^T M r / 2 + pi~^T Gamma^-1
pi~ / 2 + the friction terms of (33) has V' = -r^T K r - ... as in the paper: Slotine & Li,
On the adaptive control of robot manipulators, IJRR 6(3), 1987.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .controller import FAULT_OUT, U_DYNAMICS, XR_DDOT, R
from .joint_group import JointLaws
from .rigid_body import INERTIAL_PARAMETERS, RigidBody

DYNAMICS = ("none", "model", "adaptive")
ADAPT = ("links", "payload")


@dataclass(frozen=True)
class DynamicsConfig:
    """Which rigid-body term the arm's law adds, and how the adaptive one learns."""

    mode: str = "none"
    adapt: str = "links"
    # diag(Gamma) per link over its ten parameters (INERTIAL_PARAMETERS), one value or ten
    gamma: Sequence[float] = (1.0,)
    normalized: bool = False

    def __post_init__(self):
        if self.mode not in DYNAMICS:
            raise ValueError(f"unknown dynamics {self.mode!r}; choose one of "
                             f"{', '.join(DYNAMICS)}")
        if self.adapt not in ADAPT:
            raise ValueError(f"unknown dynamics.adapt {self.adapt!r}; choose one of "
                             f"{', '.join(ADAPT)}")
        gamma = np.asarray(self.gamma, dtype=float)
        if gamma.size not in (1, len(INERTIAL_PARAMETERS)) or not (
                np.all(np.isfinite(gamma)) and np.all(gamma >= 0)):
            raise ValueError(f"dynamics.gamma must be 1 or {len(INERTIAL_PARAMETERS)} finite "
                             f"values >= 0 (over {', '.join(INERTIAL_PARAMETERS)}), got "
                             f"{list(self.gamma)}")


class ArmLaws:
    """The joints' laws of a robot with the rigid-body term of ``dynamics``.

    Parameters
    ----------
    laws
        Each joint's law, in the body's joint order; with a rigid-body term their configs
        must leave out m^ x''r (``mass_term=False``).
    body
        The controller's model of the arm: the URDF as given, no payload.
    dynamics
        The term and its adaptation.
    """

    def __init__(self, laws: JointLaws, body: RigidBody, dynamics: DynamicsConfig):
        if laws.size != body.size:
            raise ValueError(f"{laws.size} joint laws for the {body.size} joints of the arm")
        self.laws, self.body, self.dynamics = laws, body, dynamics
        self.nominal = body.inertial_parameters()
        if dynamics.adapt == "payload":
            self.columns = body.payload_columns
            self._pi0 = np.zeros(len(INERTIAL_PARAMETERS))
            self.labels_pi = tuple(f"payload.{p}" for p in INERTIAL_PARAMETERS)
        else:
            self.columns = slice(0, len(self.nominal))
            self._pi0 = self.nominal.copy()
            names = [body.model.names[j] for j in range(1, body.model.njoints)]
            self.labels_pi = tuple(f"{name}.{p}" for name in names
                                      for p in INERTIAL_PARAMETERS)
        # one value for all ten, or ten repeated link by link
        self.gamma = np.resize(np.asarray(dynamics.gamma, dtype=float), len(self._pi0))
        self._mass = np.arange(0, len(self._pi0), len(INERTIAL_PARAMETERS))
        self.pi = self._pi0.copy()

    @property
    def size(self) -> int:
        return self.laws.size

    @property
    def u_max(self) -> np.ndarray:
        """Each joint's limit, 0 for none."""
        return self.laws.u_max

    def labels(self, joint: int) -> tuple[str, ...]:
        """Return the names of ``joint``'s own theta^ entries (its friction law's)."""
        return self.laws.labels(joint)

    def theta(self, joint: int) -> np.ndarray:
        """Return ``joint``'s own theta^ (its friction law's, as JointLaws.theta); writable."""
        return self.laws.theta(joint)

    def reset(self, joint: int | None = None) -> None:
        """Set a joint's law back to its start, or every joint's and pi^ (``joint`` None)."""
        self.laws.reset(joint)
        if joint is None:
            self.pi[:] = self._pi0

    def engage(self) -> None:
        """Every joint joins its reference again from where it is, estimates kept."""
        self.laws.engage()

    def elapse(self, seconds: float) -> None:
        """Move every joint's join clock by ``seconds`` (AdaptiveController.elapse)."""
        self.laws.elapse(seconds)

    def carry_from(self, old: ArmLaws) -> None:
        """Keep what a live change keeps: each joint's (JointLaws.carry_from), and pi^ if alike."""
        self.laws.carry_from(old.laws)
        if old.labels_pi == self.labels_pi:
            self.pi[:] = old.pi

    def update(self, q, v, reference, period: float) -> np.ndarray:
        """One sample of every joint's law with the rigid-body term: (N, len(OUTPUTS))."""
        out = self.laws.terms(q, v, reference, period)
        mode = self.dynamics.mode
        if mode != "none":
            r, ar = out[:, R], out[:, XR_DDOT]
            vr = v + r      # q'd + lambda e, as each joint's engagement shapes it
            if mode == "model":
                tau = self.body.slotine_li(q, v, vr, ar)
            else:
                tau = self._adapt(q, v, vr, ar, r, out, period)
            out[:, U_DYNAMICS] = np.where(out[:, FAULT_OUT] == 0.0, tau, 0.0)
        self.laws.finish(out, period)
        return out

    def _adapt(self, q, v, vr, ar, r, out, period):
        """pi^ one step of Gamma Y^T r, then Y pi^ (update first, as the joints' law)."""
        y = self.body.slotine_li_regressor(q, v, vr, ar)
        ya = y[:, self.columns]
        # a faulted joint, or one on its limit with r pushing further, drives no update
        driving = r * ((out[:, FAULT_OUT] == 0.0) & (self.laws.saturated * r <= 0.0))
        step = self.gamma * (driving @ ya)
        if self.dynamics.normalized:
            step /= 1.0 + period * float(np.sum(self.gamma * np.sum(ya * ya, axis=0)))
        self.pi += period * step
        self.pi[self._mass] = np.maximum(self.pi[self._mass], 0.0)
        known = self.body.armature * ar
        if self.dynamics.adapt == "payload":      # the URDF's arm, and the payload learnt
            return known + y @ self.nominal + ya @ self.pi
        return known + y @ self.pi
