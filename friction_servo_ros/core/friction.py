# SPDX-License-Identifier: Apache-2.0
"""Friction models of Ge, Lee & Ren (2001), section 2.2, and the LuGre model (23)-(25).

``kinetic_friction`` is the sliding force of every static model, and LuGre's steady-state
curve, as one compiled scalar kernel the plant calls per sub-step; ``friction_curve`` evaluates
it over arrays for plots and identification. What happens at zero velocity (sticking up to the
breakaway force, LuGre's bristles) is the plant's business, see ``plant.py``.

The paper writes the Stribeck terms of (9)-(15) without an explicit sign; here every velocity-
dependent term opposes motion, which is what the paper means.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
import math

import numpy as np

from .jit import kernel

DEFAULT_ZERO_VELOCITY_BAND = 1e-4   # m/s: |x'| below this counts as rest, delta(x') of (5), (18)


@dataclass(frozen=True)
class FrictionCoefficients:
    """All coefficients any model uses; a model reads the ones it needs.

    Defaults are the LuGre benchmark of Canudas de Wit et al. (1995), which the paper simulates
    (section 4 states vs, sigma0, sigma1 and fv; fc and fs come from that benchmark).
    """

    fc: float = 1.0                  # Coulomb level (6), N
    fs: float = 1.5                  # static / breakaway level (3), (9), (25), N
    fv: float = 0.4                  # viscous coefficient (7), (44), N s/m; section 4
    fd: float = 0.0                  # drag coefficient (8), N s^2/m^2
    fr: float = 0.0                  # square-root (LIP) coefficient (14), N (s/m)^0.5
    ft: float = 0.0                  # pre-sliding spring at zero velocity (5), N/m
    vs: float = 0.001                # Stribeck velocity x's (9), (25), m/s; section 4
    beta: float = 2.0                # Stribeck exponent (9): 2 Gaussian (10), 1 Tustin (13)
    fs2: float = 0.0                 # height of the second break of (11)-(12), N
    vs2: float = 0.01                # width of the second break of (11)-(12), m/s
    v10: float = 0.0                 # first break velocity offset x'10 of (12), m/s
    v20: float = 0.0                 # second break velocity offset x'20 of (12), m/s
    sigma0: float = 1.0e5            # LuGre bristle stiffness (24), N/m; section 4
    sigma1: float = math.sqrt(1.0e5)  # LuGre bristle damping (24), N s/m; section 4

    def replace(self, **changes: float) -> FrictionCoefficients:
        return replace(self, **changes)

    def as_array(self) -> np.ndarray:
        """Return the coefficients in field order, as the compiled kernels take them."""
        # not dataclasses.astuple, which deep-copies each field: the identification's fits
        # spent a third of their time there
        return np.array([getattr(self, name) for name in self.names()], dtype=float)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return _NAMES


_NAMES = tuple(f.name for f in fields(FrictionCoefficients))
# Positions in FrictionCoefficients.as_array(); module constants are compile-time in numba.
FC, FS, FV, FD, FR, FT, VS, BETA, FS2, VS2, V10, V20, SIGMA0, SIGMA1 = range(14)
assert FrictionCoefficients.names()[SIGMA1] == "sigma1"

# Model name -> code the kernels branch on, with the equation it implements.
MODELS = {
    "coulomb": "(6) fC sgn(x')",
    "viscous": "(7) fv x'",
    "drag": "(8) fd |x'| x'",
    "stiction": "(3)-(4) sticks up to fs, slides on fC sgn(x') + fv x'",
    "exponential": "(9) [fC + (fs - fC) exp(-|x'/x's|^beta)] sgn(x') + fv x'",
    "gaussian": "(10) = (9) with beta = 2",
    "tustin": "(13) = (9) with beta = 1",
    "two_breaks": "(11)-(12) [fC + (fs - fC) exp(-((|x'| - x'10)/x's)^2)"
                  " + fs2 exp(-((|x'| - x'20)/vs2)^2)] sgn(x') + fv x'",
    "lip": "(14) [fC + fr |x'|^(1/2)] sgn(x') + fv x'",
    "lorentzian": "(15) [fC + (fs - fC) / (1 + (x'/x's)^2)] sgn(x') + fv x'",
    "complete": "(16)-(19) ft x delta(x') + fC sgn + fv x' + fd x'|x'| + fr |x'|^(1/2) sgn",
    "lugre": "(23)-(25) dynamic bristle model; steady sliding gives sigma0 g(x') sgn(x') + fv x'",
}
MODEL_NAMES = tuple(MODELS)
(COULOMB, VISCOUS, DRAG, STICTION, EXPONENTIAL, GAUSSIAN, TUSTIN, TWO_BREAKS, LIP, LORENTZIAN,
 COMPLETE, LUGRE) = range(len(MODEL_NAMES))

def model_code(model: str) -> int:
    if model not in MODELS:
        raise ValueError(
            f"unknown friction model {model!r}; choose one of {', '.join(MODEL_NAMES)}"
        )
    return MODEL_NAMES.index(model)


@kernel
def breakaway_level(code, c):
    """Return the largest force the friction holds at rest (the plant's Karnopp level).

    That is fs for the models that stick above the Coulomb level, nothing for pure viscous and
    drag.
    """
    if code == VISCOUS or code == DRAG:
        return 0.0
    if code == COULOMB or code == LIP or code == COMPLETE:
        return c[FC]
    return max(c[FS], c[FC])


def breakaway_force(model: str, c: FrictionCoefficients) -> float:
    return float(breakaway_level(model_code(model), c.as_array()))


@kernel
def _sign(v):
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


@kernel
def lugre_sigma0_g(v, c):
    """sigma0 g(x') = fC + (fS - fC) exp(-(x'/x's)^2), eq. (25)."""
    return c[FC] + (c[FS] - c[FC]) * math.exp(-(v / c[VS]) ** 2)


@kernel
def kinetic_friction(code, v, x, c, zero_velocity_band):
    """Sliding friction force of model ``code`` at velocity v (position x for (5), (16))."""
    s = _sign(v)
    speed = abs(v)
    if code == COULOMB:
        return c[FC] * s
    if code == VISCOUS:
        return c[FV] * v
    if code == DRAG:
        return c[FD] * speed * v
    if code == STICTION:
        return c[FC] * s + c[FV] * v
    if code == EXPONENTIAL or code == GAUSSIAN or code == TUSTIN:
        beta = 2.0 if code == GAUSSIAN else (1.0 if code == TUSTIN else c[BETA])
        return (c[FC] + (c[FS] - c[FC]) * math.exp(-(speed / c[VS]) ** beta)) * s + c[FV] * v
    if code == TWO_BREAKS:
        first = (c[FS] - c[FC]) * math.exp(-((speed - c[V10]) / c[VS]) ** 2)
        second = c[FS2] * math.exp(-((speed - c[V20]) / c[VS2]) ** 2)
        return (c[FC] + first + second) * s + c[FV] * v
    if code == LIP:
        return (c[FC] + c[FR] * math.sqrt(speed)) * s + c[FV] * v
    if code == LORENTZIAN:
        return (c[FC] + (c[FS] - c[FC]) / (1.0 + (v / c[VS]) ** 2)) * s + c[FV] * v
    if code == COMPLETE:
        spring = c[FT] * x if speed < zero_velocity_band else 0.0
        return spring + (c[FC] + c[FR] * math.sqrt(speed)) * s + c[FV] * v + c[FD] * speed * v
    return lugre_sigma0_g(v, c) * s + c[FV] * v   # LUGRE: steady sliding, z' = 0


@kernel
def _curve(code, v, x, c, band, out):
    for i in range(v.size):
        out[i] = kinetic_friction(code, v[i], x[i], c, band)


def friction_curve(model: str, velocity, c: FrictionCoefficients = FrictionCoefficients(),
                   position=0.0,
                   zero_velocity_band: float = DEFAULT_ZERO_VELOCITY_BAND) -> np.ndarray:
    """Return the kinetic friction over arrays of velocity (and position), as plots need.

    Parameters
    ----------
    model
        A name of MODEL_NAMES: a static model of section 2.2 or LuGre's steady state.
    velocity, position
        Arrays (or numbers) broadcast together.
    c
        The coefficients.
    zero_velocity_band
        The band of delta(x') in the stiction terms, m/s.

    Returns
    -------
    numpy.ndarray
        The friction force, of the broadcast shape.

    References
    ----------
    Ge, Lee & Ren (2001), section 2.2, equations (5)-(19).
    """
    v, x = np.broadcast_arrays(
        np.asarray(velocity, dtype=float), np.asarray(position, dtype=float)
    )
    out = np.empty(v.size)
    _curve(model_code(model), np.ascontiguousarray(v).ravel(), np.ascontiguousarray(x).ravel(),
           c.as_array(), zero_velocity_band, out)
    return out.reshape(v.shape)


def fitted_curve(model: str, names):
    """Return curve(v, values): the friction of ``model`` with the coefficients ``names`` set.

    The others stay at their defaults. ``v`` is a contiguous float array. This is
    ``friction_curve`` for a fit, which evaluates it thousands of times: the same kernel,
    without building a FrictionCoefficients for each evaluation.
    """
    code, index = model_code(model), [_NAMES.index(name) for name in names]
    base = FrictionCoefficients().as_array()

    def curve(v: np.ndarray, values) -> np.ndarray:
        c = base.copy()
        c[index] = values
        out = np.empty(v.size)
        _curve(code, v, np.zeros(v.size), c, DEFAULT_ZERO_VELOCITY_BAND, out)
        return out
    return curve
