# SPDX-License-Identifier: Apache-2.0
"""The laws of a robot's joints under one controller, batched by what the kernel shares.

Each joint keeps its own law: gains, estimates, integral of r, engagement. The compiled kernel
runs one batch per regressor and fixed-model term, since it takes one of each per call: joints
whose laws share both run in one call (the usual case, every joint on the same regressor),
and a joint on another regressor or model-based law makes a second batch. A cycle is then one
call per batch, never one per joint.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .controller import OUTPUTS, U_MAX, AdaptiveController, ControllerConfig, carry_over
from .regressors import Regressor


def _batch_key(config: ControllerConfig, regressor: Regressor):
    """Return what the laws of one batch must share: the regressor S and the fixed model."""
    return (regressor.terms, regressor.centres.shape, regressor.centres.tobytes(),
            regressor.width_sq, regressor.zero_velocity_band, config.compensation)


class JointLaws:
    """The laws of N joints, one per (config, regressor) in joint order.

    ``update`` takes and returns arrays in joint order, whatever batches the laws run in.
    """

    def __init__(self, laws: Sequence[tuple[ControllerConfig, Regressor]]):
        if not laws:
            raise ValueError("a joint group needs at least one joint")
        groups: dict = {}
        for joint, (config, regressor) in enumerate(laws):
            groups.setdefault(_batch_key(config, regressor), []).append(joint)
        self.size = len(laws)
        self.batches: list[tuple[np.ndarray, AdaptiveController]] = []
        self.where: list[tuple[AdaptiveController, int]] = []   # each joint's law, its row
        place = {}
        for joints in groups.values():
            law = AdaptiveController([laws[j][0] for j in joints], laws[joints[0]][1])
            self.batches.append((np.array(joints), law))
            place.update({joint: (law, row) for row, joint in enumerate(joints)})
        self.where = [place[joint] for joint in range(self.size)]
        # One batch of every joint in order (the usual case) takes the arrays as they are.
        self._in_order = len(self.batches) == 1

    def labels(self, joint: int) -> tuple[str, ...]:
        """Return the names of ``joint``'s theta^ entries, the mass first."""
        return self.where[joint][0].labels

    def theta(self, joint: int) -> np.ndarray:
        """Return ``joint``'s theta^ = [m^; P^]; writable."""
        law, row = self.where[joint]
        return law.theta[row]

    def update(self, x, v, reference, period: float) -> np.ndarray:
        """One sample of every joint's law.

        ``x``, ``v`` are (N,); ``reference`` is (xd, xd', xd''), each (N,). Returns (N,
        len(OUTPUTS)), the rows in joint order.
        """
        return self._each("update", x, v, reference, period)

    def _each(self, method: str, x, v, reference, period: float) -> np.ndarray:
        xd, vd, ad = reference
        if self._in_order:
            return getattr(self.batches[0][1], method)(x, v, xd, vd, ad, period)
        out = np.empty((self.size, len(OUTPUTS)))
        x, v = np.asarray(x, dtype=float), np.asarray(v, dtype=float)
        xd, vd, ad = (np.asarray(r, dtype=float) for r in reference)
        for joints, law in self.batches:
            out[joints] = getattr(law, method)(x[joints], v[joints], xd[joints], vd[joints],
                                               ad[joints], period)
        return out

    def terms(self, x, v, reference, period: float) -> np.ndarray:
        """``update`` up to the limits (AdaptiveController.terms), in joint order."""
        return self._each("terms", x, v, reference, period)

    def finish(self, out: np.ndarray, period: float) -> None:
        """Limit and judge the commands of ``terms`` in place, in joint order."""
        if self._in_order:
            self.batches[0][1].finish(out, period)
            return
        for joints, law in self.batches:
            rows = out[joints]
            law.finish(rows, period)
            out[joints] = rows

    @property
    def u_max(self) -> np.ndarray:
        """Each joint's limit as its law holds it, 0 for none."""
        return np.array([law.axes.gains[row, U_MAX] for law, row in self.where])

    @property
    def saturated(self) -> np.ndarray:
        """Return the sign of each joint's last saturation, 0 where within u_max, (N,)."""
        signs = np.empty(self.size)
        for joints, law in self.batches:
            signs[joints] = law.saturated
        return signs

    def reset(self, joint: int | None = None) -> None:
        """Set ``joint``'s law (every joint's by default) back to its start; it engages again."""
        if joint is None:
            for _, law in self.batches:
                law.reset()
        else:
            law, row = self.where[joint]
            law.reset(row)

    def engage(self) -> None:
        """Every joint joins its reference again from where it is, estimates kept."""
        for _, law in self.batches:
            law.engage()

    def elapse(self, seconds: float) -> None:
        """Move every joint's join clock by ``seconds`` (AdaptiveController.elapse)."""
        for _, law in self.batches:
            law.elapse(seconds)

    def carry_from(self, old: JointLaws) -> None:
        """Keep in each joint's law what a live change keeps (``carry_over``) from ``old``'s."""
        for joint in range(self.size):
            (new_law, new_row), (old_law, old_row) = self.where[joint], old.where[joint]
            carry_over(old_law, new_law, old_row, new_row)
