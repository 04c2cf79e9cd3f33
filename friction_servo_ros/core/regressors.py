# SPDX-License-Identifier: Apache-2.0
"""Friction regressors S(x, x') of the unified law (30): f^ = S^T P^.

A regressor is a list of named basis terms of the complete model (18), followed by the nodes of
a Gaussian RBF network (20)-(21); either part may be empty. The section-4 sets are named lists.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
import math
from typing import NamedTuple

import numpy as np

from .friction import DEFAULT_ZERO_VELOCITY_BAND
from .jit import kernel

# Basis terms of (18), named after the friction component whose coefficient each one carries.
BASIS_TERMS = {
    "stiction": "x delta(x') -> ft, (5)",
    "coulomb": "sgn(x') -> fC, (6)",
    "viscous": "x' -> fv, (7)",
    "drag": "x'|x'| -> fd, (8)",
    "lip": "|x'|^(1/2) sgn(x') -> fr, (14)",
}
STICTION, COULOMB, VISCOUS, DRAG, LIP = range(len(BASIS_TERMS))

# Section 4.1 ("pid": no regressor), the cases of section 4.2, and the complete model (18).
NAMED_SETS = {
    "pid": (),
    "case1": ("coulomb",),
    "case2": ("coulomb", "viscous"),
    "case3": ("coulomb", "viscous", "drag"),
    "case4": ("coulomb", "viscous", "drag", "lip"),
    "complete": ("stiction", "coulomb", "viscous", "drag", "lip"),
}
RBF_WIDTH_SQ = 10.0     # sigma^2 of (20), section 4.3


class Basis(NamedTuple):
    """A regressor as the kernels take it (``Regressor.basis``)."""

    terms: np.ndarray       # (T,) int codes of the basis terms, STICTION...LIP
    centres: np.ndarray     # (N, 2) RBF centres in (x, x')
    width_sq: float         # sigma^2 of (20)
    band: float             # |x'| below this is rest, delta(x') of (5)


@kernel
def evaluate(basis, x, v, out):
    """Write S(x, x') into ``out`` (length terms.size + len(centres))."""
    terms, centres = basis.terms, basis.centres
    s = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
    for j in range(terms.size):
        term = terms[j]
        if term == STICTION:
            out[j] = x if abs(v) < basis.band else 0.0
        elif term == COULOMB:
            out[j] = s
        elif term == VISCOUS:
            out[j] = v
        elif term == DRAG:
            out[j] = abs(v) * v
        else:
            out[j] = math.sqrt(abs(v)) * s
    offset = terms.size
    for i in range(centres.shape[0]):
        dx = x - centres[i, 0]
        dv = v - centres[i, 1]
        out[offset + i] = math.exp(-(dx * dx + dv * dv) / basis.width_sq)


@dataclass(frozen=True)
class Regressor:
    terms: tuple[str, ...] = ()
    centres: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    width_sq: float = RBF_WIDTH_SQ
    zero_velocity_band: float = DEFAULT_ZERO_VELOCITY_BAND
    codes: np.ndarray = field(init=False, repr=False, compare=False)  # terms as kernel codes

    def __post_init__(self):
        unknown = [t for t in self.terms if t not in BASIS_TERMS]
        if unknown:
            raise ValueError(f"unknown regressor terms {unknown}; known: {', '.join(BASIS_TERMS)}")
        centres = np.ascontiguousarray(self.centres, dtype=float).reshape(-1, 2)
        object.__setattr__(self, "centres", centres)
        if len(centres) and not self.width_sq > 0:
            raise ValueError(f"RBF sigma^2 must be > 0, got {self.width_sq}")
        codes = np.array([list(BASIS_TERMS).index(t) for t in self.terms], dtype=np.int64)
        object.__setattr__(self, "codes", codes)

    @classmethod
    def rbf_grid(cls, nodes_position: int, nodes_velocity: int, position_range, velocity_range,
                 width_sq: float = RBF_WIDTH_SQ) -> Regressor:
        """RBF network with centres on a regular grid over the (low, high) ranges."""
        if int(nodes_position) < 1 or int(nodes_velocity) < 1:
            raise ValueError("an RBF grid needs at least one node along each axis")
        (x_low, x_high), (v_low, v_high) = position_range, velocity_range
        xs = np.linspace(x_low, x_high, int(nodes_position))
        vs = np.linspace(v_low, v_high, int(nodes_velocity))
        return cls(centres=np.array([(x, v) for x in xs for v in vs]), width_sq=width_sq)

    @classmethod
    def named(cls, name: str, zero_velocity_band: float = DEFAULT_ZERO_VELOCITY_BAND) -> Regressor:
        if name not in NAMED_SETS:
            raise ValueError(f"unknown regressor set {name!r}; known: {', '.join(NAMED_SETS)}")
        return cls(terms=NAMED_SETS[name], zero_velocity_band=zero_velocity_band)

    @cached_property
    def basis(self) -> Basis:
        """What the kernels take; built once, the regressor being frozen."""
        return Basis(
            self.codes, self.centres, float(self.width_sq), float(self.zero_velocity_band)
        )

    @property
    def size(self) -> int:
        return len(self.terms) + len(self.centres)

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(self.terms) + tuple(f"rbf{i}" for i in range(len(self.centres)))

    def __call__(self, x, v) -> np.ndarray:
        """S over arrays: shape x.shape + (size,)."""
        x, v = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(v, dtype=float))
        out = np.empty((x.size, self.size))
        for i, (xi, vi) in enumerate(zip(x.ravel(), v.ravel())):
            evaluate(self.basis, xi, vi, out[i])
        return out.reshape(x.shape + (self.size,))
