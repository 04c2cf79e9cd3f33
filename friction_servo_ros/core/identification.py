# SPDX-License-Identifier: Apache-2.0
"""Friction identification from sampled signals alone: stamps, measured state and command.

Nothing here knows the plant's parameters, so the same fits work on a recording of any axis
that publishes its state and the effort it was commanded. Two experiments, as on a real axis
(Olsson 1996; Armstrong-Helouvry 1991; ../shared/friction_compensation.md):

static   constant-velocity plateaus in both directions, log-spaced from well below the
         Stribeck velocity to the top of the working range, held by a stiff PID loop. Once a
         plateau has settled, friction = command - m * acceleration there. The plateaus are
         found in the measured position; velocity and acceleration on each come from a
         quadratic fit of the position (at 1e-6 m of noise far better than the velocity).
         Every section-2.2 model is fitted to F(x') by nonlinear least squares and ranked by
         BIC.
dynamic  the force as input (no controller): a slow ramp gives the pre-sliding stiffness
         sigma0 and the breakaway force; small force steps give the decay rate of the bristle
         ring, m x'' + (sigma1 + sigma2) x' + sigma0 x = u, hence sigma1; large pulses and the
         coasting after them give the mass.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
from scipy import stats
from scipy.optimize import OptimizeResult, least_squares

from .force_profile import ForceProfile, ProfileBuilder
from .friction import MODEL_NAMES, FrictionCoefficients, fitted_curve, friction_curve
from .trajectory import ConstantVelocitySweep

# --- the experiments -------------------------------------------------------------------------

STATIC_LOWEST, STATIC_HIGHEST = 2e-4, 1.0   # m/s: vs / 5 of the default axis, to the working range
STATIC_LEVELS = 17                          # log-spaced, each run in both directions
STATIC_SEGMENT = 1.0                        # s per plateau at least; half of it is for settling
# m slid on each plateau at least, so the slowest are held longest. Friction settles over a
# distance: LuGre's bristles reach their steady deflection after a few G / sigma0 slid (0.2 mm
# on the test family's 1e4 N/m axis), and 1 s plateaus at 2e-4 m/s ended first, fs 14 % low.
STATIC_TRAVEL = 2e-3
STATIC_RAMP = 0.1                           # s between plateaus
# A PID loop stiff enough to hold a plateau in the Stribeck region, where friction falls with
# velocity (negative damping up to 500 N s/m on the default axis) and a soft loop sticks and slips.
# Its gains are for a 1 kg axis: static_controller scales them to the axis's mass, so that the
# loop's dynamics are the same on any axis (an 8 kg joint under the 1 kg loop sticks and slips).
STATIC_K1, STATIC_KI = 500.0, 20000.0         # N s/m and N/m for each kg of the axis
STATIC_CONTROLLER = {"law": "adaptive", "regressor": "pid", "gamma": [0.0], "theta0": [0.0],
                     "k1": STATIC_K1, "lambda": 50.0, "ki": STATIC_KI}

RAMP_TIME = 3.0         # s of the breakaway ramp, from 0 to RAMP_TOP x the breakaway level
RAMP_TOP = 1.2
PULSE_LEVEL = 2.5       # x the breakaway level: the mass pulses, each followed by a coast to rest
PULSE_TIME, COAST_TIME = 0.25, 1.0
# x the breakaway level: the ring must stand out of the position noise, and a step moves the
# axis by STEP_LEVEL G / sigma0. At 0.02 that was a tenth of 1e-6 m of noise on stiff bristles,
# and sigma1 came out 92-131 % off there; at 0.25 it is within 14 % over the test's family with
# noise. The bristles then bend far enough for their hysteresis to show, which the LuGre ring
# fit takes in (the linear fit was biased 12 % by it at 0.05, zeta = 0.2).
STEP_LEVEL = 0.25
STEP_TIME = 0.15        # s at the step, then as long at zero force: two periods of a 84 rad/s ring
STEP_REPEATS = 20       # steps of each sign, fitted together (noise averages out)
# The ring fitted after each step: first over RING_WINDOW s, then over RING_PERIODS of the ring
# that fit found (at least RING_WINDOW, within the step). 40 ms is two periods of the default
# axis's ring; on a 6 kg joint's (129 rad/s) it is less than one, and sigma1 came out 20 % off.
RING_WINDOW = 0.04
RING_PERIODS = 1.5
# of the command's largest value: an arm's command less its rigid-body torque holds a profile's
# value to a few ulp of that torque (1e-16 of it), far below any step the experiments make
COMMAND_ROUNDING = 1e-12


def static_controller(loop_mass: float = 1.0) -> dict:
    """Return the static experiment's PID loop for an axis of about ``loop_mass`` kg.

    k1 and ki grow with the mass; the mass need only be known roughly (a datasheet's), as the
    fits identify it.
    """
    if not loop_mass > 0:
        raise ValueError(f"the static loop's mass must be > 0 kg, got {loop_mass}")
    return {**STATIC_CONTROLLER, "k1": STATIC_K1 * loop_mass, "ki": STATIC_KI * loop_mass}


def static_velocities(lowest: float = STATIC_LOWEST, highest: float = STATIC_HIGHEST,
                      levels: int = STATIC_LEVELS) -> list[float]:
    """Return the plateau velocities in the order run: each level forward, then back."""
    return [s * float(v) for v in np.geomspace(lowest, highest, levels) for s in (1.0, -1.0)]


def static_sweep(velocities=None, travel: float = STATIC_TRAVEL) -> ConstantVelocitySweep:
    """Return the static experiment's sweep over ``velocities`` (static_velocities()).

    ``travel``: slid on each plateau at least, a dozen rest deflections G / sigma0 of the axis.
    """
    return ConstantVelocitySweep(tuple(velocities or static_velocities()), segment=STATIC_SEGMENT,
                                 ramp=STATIC_RAMP, travel=travel)


def dynamic_profile(breakaway: float) -> ForceProfile:
    """Ramp, mass pulses, small steps, scaled by the breakaway level the static map found."""
    b = ProfileBuilder().hold(0.2).ramp_to(RAMP_TOP * breakaway, RAMP_TIME).step_to(0.0)
    b.hold(COAST_TIME)
    for sign in (1.0, -1.0):
        b.step_to(sign * PULSE_LEVEL * breakaway).hold(PULSE_TIME).step_to(0.0).hold(COAST_TIME)
    for _ in range(STEP_REPEATS):
        for sign in (1.0, -1.0):
            b.step_to(sign * STEP_LEVEL * breakaway).hold(STEP_TIME).step_to(0.0).hold(STEP_TIME)
    return b.build()


# --- signals -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Signals:
    """One experiment: at each stamp t_k the measured x, x' and the command u held from t_k."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    u: np.ndarray

    def __post_init__(self):
        arrays = [np.asarray(a, dtype=float) for a in (self.t, self.x, self.v, self.u)]
        if len({a.shape for a in arrays}) != 1 or arrays[0].ndim != 1 or arrays[0].size < 10:
            raise ValueError("signals need t, x, x' and u of one length, at least 10 samples")
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise ValueError("signals hold NaN or Inf")
        if np.any(np.diff(arrays[0]) <= 0):
            raise ValueError("signal stamps must increase")
        for name, a in zip(("t", "x", "v", "u"), arrays):
            object.__setattr__(self, name, a)

    @property
    def period(self) -> float:
        return float(np.median(np.diff(self.t)))

    def samples(self, seconds: float) -> int:
        return max(1, int(round(seconds / self.period)))

    def position_noise(self) -> float:
        """Std of the position noise, from the second differences (motion barely shows in them)."""
        return _noise(self.x)

    def velocity_noise(self) -> float:
        return _noise(self.v)


def _noise(a) -> float:
    """White noise std of a smooth signal: robust spread of its second differences / sqrt(6)."""
    d2 = a[2:] - 2 * a[1:-1] + a[:-2]
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0))


# --- the static map ----------------------------------------------------------------------------

FORCE_RESOLUTION = 1e-6    # relative: no force is known better than 1 ppm, a plateau's included


@dataclass(frozen=True)
class Plateau:
    velocity: float         # m/s, from the position's quadratic fit at the window's centre
    force: float            # N: mean command minus m times the fitted acceleration
    acceleration: float
    start: float            # s: the settled window the values come from
    end: float
    force_std: float        # N: standard uncertainty of ``force``, weights the fits


def find_plateaus(s: Signals, mass: float, min_duration: float = 0.4, tolerance: float = 0.05,
                  settle: float = 0.5) -> list[Plateau]:
    """Find the constant-velocity stretches of at least ``min_duration``.

    Each is taken after its first ``settle`` fraction; the velocity of a stretch stays within
    ``tolerance`` of its start (plus noise).
    """
    w = s.samples(0.05)
    if s.t.size <= 2 * w + 1:
        return []
    coarse = (s.x[2 * w:] - s.x[:-2 * w]) / (s.t[2 * w:] - s.t[:-2 * w])   # centred on k = w..
    noise = 4.0 * math.sqrt(2.0) * s.position_noise() / (s.t[2 * w] - s.t[0]) + 1e-12
    # Backwards from each plateau's end, where it has settled most: a stretch runs back until
    # the velocity leaves the band about its settled value.
    plateaus, k = [], coarse.size - 1
    while k >= 0:
        ref = coarse[k]
        j = k - 1
        if abs(ref) > 2 * noise:
            while j >= 0 and abs(coarse[j] - ref) <= tolerance * abs(ref) + noise:
                j -= 1
        length = k - j
        if length * s.period >= min_duration:
            first, last = w + j + 1 + int(settle * length), w + k - s.samples(0.01)
            plateaus.append(_plateau(s, first, last, mass))
        k = j
    return plateaus[::-1]


def _plateau(s: Signals, first: int, last: int, mass: float) -> Plateau:
    t, u = s.t[first:last], s.u[first:last]
    centre = 0.5 * (t[0] + t[-1])
    c2, c1, _ = np.polyfit(t - centre, s.x[first:last], 2)
    # The uncertainty of the mean force: batch means (the loop's noise is correlated in time)
    # and the drift of a plateau that has not quite settled.
    batches = np.array([b.mean() for b in np.array_split(u, 10)])
    drift = np.polyfit(t - centre, u, 1)[0] * (t[-1] - t[0]) / 2
    std = math.sqrt(np.var(batches, ddof=1) / batches.size + drift ** 2)
    force = float(np.mean(u) - mass * 2 * c2)
    return Plateau(velocity=float(c1), force=force, acceleration=float(2 * c2), start=float(t[0]),
                   end=float(t[-1]), force_std=max(std, FORCE_RESOLUTION * abs(force)))


# The parameters each static model is fitted with (the others do not enter its map).
STATIC_MODELS = {
    "coulomb": ("fc",), "viscous": ("fv",), "drag": ("fd",), "stiction": ("fc", "fv"),
    "gaussian": ("fc", "fs", "vs", "fv"), "tustin": ("fc", "fs", "vs", "fv"),
    "lorentzian": ("fc", "fs", "vs", "fv"), "exponential": ("fc", "fs", "vs", "beta", "fv"),
    "lip": ("fc", "fr", "fv"),
    "two_breaks": ("fc", "fs", "vs", "fs2", "vs2", "v10", "v20", "fv"),
}
assert set(STATIC_MODELS) <= set(MODEL_NAMES)
_POSITIVE = {"vs", "vs2", "beta"}
_BOUNDS = {"beta": (0.2, 10.0)}


@dataclass(frozen=True)
class StaticFit:
    model: str
    values: dict                # parameter -> value
    half_width: dict            # parameter -> half-width of the 95 % confidence interval
    chi2: float                 # sum of squared residuals over their uncertainties
    aic: float
    bic: float
    points: int

    @property
    def coefficients(self) -> FrictionCoefficients:
        return FrictionCoefficients().replace(**self.values)

    def __call__(self, v):
        return friction_curve(self.model, v, self.coefficients)


def fit_static_model(model: str, v, force, std=None) -> StaticFit:
    """Fit one model's map to the plateau points by weighted least squares.

    Each point is weighted by the inverse of its uncertainty ``std``; several starts are tried
    where one could end in a local minimum.
    """
    v, force = np.ascontiguousarray(v, dtype=float), np.asarray(force, dtype=float)
    weight = 1.0 / np.asarray(std if std is not None else np.ones_like(v), dtype=float)
    names = STATIC_MODELS[model]
    curve = fitted_curve(model, names)
    best: OptimizeResult | None = None
    for start in _starts(model, v, force, std):
        x0 = np.array([start[p] for p in names])
        low = np.array(
            [_BOUNDS.get(p, (1e-12 if p in _POSITIVE else 0.0, np.inf))[0] for p in names]
        )
        high = np.array([_BOUNDS.get(p, (0.0, np.inf))[1] for p in names])
        x0 = np.clip(x0, low + 1e-15, np.where(np.isfinite(high), high - 1e-12, np.inf))

        def residual(p):
            return (curve(v, p) - force) * weight
        result = least_squares(residual, x0, bounds=(low, high), x_scale="jac", xtol=1e-15,
                               ftol=1e-15, gtol=1e-15, max_nfev=2000)
        if best is None or result.cost < best.cost:
            best = result
    assert best is not None   # _starts gives at least one start
    n, k = v.size, len(names)
    chi2 = float(2 * best.cost)
    dof = max(n - k, 1)
    # The uncertainties are known, so the criteria are chi^2 + penalty; a model that does not
    # fit within them (chi^2 / dof > 1) gets its intervals widened by that ratio.
    covariance = np.linalg.pinv(best.jac.T @ best.jac) * max(1.0, chi2 / dof)
    half = stats.t.ppf(0.975, dof) * np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    return StaticFit(model, dict(zip(names, best.x.tolist())), dict(zip(names, half.tolist())),
                     chi2, chi2 + 2 * k, chi2 + k * math.log(n), n)


def _starts(model: str, v, force, std):
    """Return starting points from the data: slope at the top, level in the middle and bottom."""
    speed, level = np.abs(v), np.abs(force)
    order = np.argsort(speed)
    speed, level = speed[order], level[order]
    fv = (
        max((level[-1] - level[-2]) / (speed[-1] - speed[-2]), 0.0)
        if speed[-1] > speed[-2]
        else 0.0
    )
    sliding = level - fv * speed
    fc = float(np.min(sliding))
    fs = float(max(sliding[0], fc))
    half = fc + 0.5 * (fs - fc)
    vs = float(speed[np.argmax(sliding <= half)]) if fs > fc else float(np.median(speed))
    base = {"fc": fc, "fs": fs, "vs": max(vs, 1e-9), "fv": fv, "fd": level[-1] / speed[-1] ** 2,
            "fr": 0.0, "beta": 2.0, "fs2": 0.0, "vs2": vs, "v10": 0.0, "v20": 0.0}
    # the Stribeck velocity tried at each measured speed: a poor one ends in a local minimum
    stribeck = [{**base, "vs": float(v), "vs2": float(v)}
                for v in np.geomspace(speed[0], speed[-1], 6)]
    if model == "exponential":
        return [{**start, "beta": b} for start in stribeck for b in (1.0, 2.0)]
    if "vs" in STATIC_MODELS[model] and model != "two_breaks":
        return stribeck
    if model != "two_breaks":
        return [base]
    # the second break: a bump of the residual of the Gaussian fit, tried at each level
    gaussian = fit_static_model("gaussian", v, force, std)
    bump = level - np.abs(gaussian(speed))
    at = np.unique(
        np.searchsorted(speed, np.geomspace(speed[0], speed[-1], 8)).clip(0, speed.size - 1)
    )
    return [{**base, **gaussian.values, "fs2": max(float(bump[i]), 1e-3), "v20": float(speed[i]),
             "vs2": float(speed[i]) / 2} for i in at]


# A model that is another with some parameters fixed: where the general one's fit holds those
# values within its 95 % confidence interval, the data cannot tell the two apart, and the one
# with fewer parameters is named.
NESTED = {"exponential": (("gaussian", {"beta": 2.0}), ("tustin", {"beta": 1.0})),
          "two_breaks": (("gaussian", {"fs2": 0.0, "v10": 0.0}),),
          "lip": (("stiction", {"fr": 0.0}),)}


def rank_static_models(v, force, std=None, models=tuple(STATIC_MODELS)) -> list[StaticFit]:
    """Fit every model and rank the fits, best first.

    The lowest BIC goes first, except that a model whose fit is a special case of the best one
    (NESTED) goes before it.
    """
    ranking = sorted((fit_static_model(m, v, force, std) for m in models), key=lambda f: f.bic)
    by_name = {f.model: f for f in ranking}
    best = ranking[0]
    for special, fixed in NESTED.get(best.model, ()):
        if special in by_name and all(abs(best.values[p] - value) <= best.half_width[p]
                                      for p, value in fixed.items()):
            ranking.remove(by_name[special])
            return [by_name[special]] + ranking
    return ranking


# --- the dynamic experiment --------------------------------------------------------------------

@dataclass(frozen=True)
class Segment:
    start: int      # first sample of a stretch of constant (or constantly rising) command
    end: int        # one past its last
    force: float    # the command there (at the start, for a ramp)


def rounding(u) -> float:
    """Return the change in a held command that is rounding, not a step.

    An arm's command less its rigid-body torque (``without_rigid_body``) holds a value only
    to a few ulp of that torque.
    """
    return COMMAND_ROUNDING * max(1.0, float(np.max(np.abs(u))))


def constant_runs(u, minimum: int = 2) -> list[Segment]:
    """Stretches where the command holds one value, at least ``minimum`` samples long.

    A run held at zero to rounding has the force 0.0.
    """
    tolerance = rounding(u)
    jumps = np.flatnonzero(np.abs(np.diff(u)) > tolerance) + 1
    bounds = np.concatenate(([0], jumps, [u.size]))
    return [Segment(int(a), int(b), float(u[a]) if abs(u[a]) > tolerance else 0.0)
            for a, b in zip(bounds[:-1], bounds[1:]) if b - a >= minimum]


def find_ramp(u) -> Segment:
    """Find the longest stretch of a command rising by an even amount each sample."""
    du = np.diff(u)
    rising = du > rounding(u)
    best, k = None, 0
    while k < du.size:
        if not rising[k]:
            k += 1
            continue
        j = k
        while j < du.size and rising[j] and abs(du[j] - du[k]) <= 1e-6 * abs(du[k]):
            j += 1
        if best is None or j - k > best.end - best.start:
            best = Segment(k, j + 1, float(u[k]))
        k = j
    if best is None or best.end - best.start < 50:
        raise ValueError("no force ramp in the command: is this the dynamic experiment?")
    return best


@dataclass(frozen=True)
class Presliding:
    sigma0: float | None        # N/m; None when the axis shows no pre-sliding motion
    sigma0_half_width: float
    breakaway: float            # N: the command where the axis broke away on the ramp
    fit_window: tuple           # (first, end) samples of the ramp used for the fit
    level: float                # N: the rest level G the ramp is read with


def fit_presliding(s: Signals, level: float, stribeck_velocity: float) -> Presliding:
    """Fit sigma0 to the ramp.

    In pre-sliding LuGre gives F = G (1 - exp(-sigma0 dx / G)) with G the friction level at
    rest, so dx = -(G / sigma0) ln(1 - u / G); it is fitted up to u = 0.7 G.
    """
    ramp = find_ramp(s.u)
    k0 = ramp.start
    u = s.u[k0:ramp.end] - s.u[k0]
    use = u < 0.7 * level
    q = -level * np.log1p(-u[use] / level)
    dx = s.x[k0:ramp.end][use]
    design = np.stack([np.ones_like(q), q], axis=1)
    coef, *_ = np.linalg.lstsq(design, dx, rcond=None)
    resid = dx - design @ coef
    dof = max(q.size - 2, 1)
    cov = np.linalg.pinv(design.T @ design) * float(resid @ resid) / dof
    compliance, se = float(coef[1]), float(math.sqrt(max(cov[1, 1], 0.0)))
    moving = _smoothed(s.v, 5)[k0:ramp.end]
    threshold = max(
        stribeck_velocity,
        5.0 * float(np.std(s.v[max(k0 - s.samples(0.1), 0) : k0] if k0 else s.v[:10])),
    )
    broke = np.flatnonzero(np.abs(moving) > threshold)
    breakaway = float(s.u[k0 + broke[0]]) if broke.size else float("nan")
    if not compliance > 5 * se:   # no displacement that the noise could not explain
        return Presliding(None, float("nan"), breakaway, (k0, k0 + int(use.sum())), level)
    sigma0 = 1.0 / compliance
    return Presliding(
        sigma0, sigma0 * 1.96 * se / compliance, breakaway, (k0, k0 + int(use.sum())), level
    )


def _smoothed(a, n: int):
    return np.convolve(a, np.ones(n) / n, mode="same")


@dataclass(frozen=True)
class BristleRing:
    omega: float            # rad/s: natural frequency of the pre-sliding ring
    zeta: float             # its damping ratio
    decay_rate: float       # zeta omega = (sigma1 + sigma2) / (2 m), 1/s
    compliance: float       # m/N: the ring's static deflection per newton, 1 / sigma0
    steps: int
    window: int             # samples fitted after each step
    responses: np.ndarray = field(repr=False)    # (steps, window + 1) x - x0, normalised by u
    fitted: np.ndarray = field(repr=False)       # (window + 1,) the fitted response to 1 N


def step_response(tau, omega, zeta):
    """Return (h, h'): the unit step response of a second-order system, and its derivative.

    The system is x'' + 2 zeta omega x' + omega^2 x = omega^2, at any damping.
    """
    zeta = zeta if abs(zeta - 1.0) > 1e-9 else 1.0 + 1e-9
    root = omega * np.sqrt(complex(zeta * zeta - 1.0))
    p1, p2 = -zeta * omega + root, -zeta * omega - root
    e1, e2 = np.exp(p1 * tau), np.exp(p2 * tau)
    return (np.real(1.0 - (p2 * e1 - p1 * e2) / (p2 - p1)),
            np.real(p1 * p2 * (e2 - e1) / (p2 - p1)))


def _small_steps(s: Signals, level: float, n: int):
    """Return the small steps from rest, (x, x') over n samples after each, and their forces.

    The steps are those with abs(u) < G / 2 (well below breakaway, and the pulses) after a
    stretch of zero command; the state at a step's stamp is measured before its command acts.
    """
    runs = constant_runs(s.u)
    steps = [r for prev, r in zip(runs, runs[1:])
             if prev.force == 0.0 and 0.0 < abs(r.force) < 0.5 * level and prev.end == r.start
             and r.end - r.start > n and r.start > 0]
    if len(steps) < 2:
        raise ValueError("no small force steps from rest in the command: is this the dynamic "
                         "experiment?")
    x = np.array([s.x[r.start:r.start + n + 1] for r in steps])
    v = np.array([s.v[r.start:r.start + n + 1] for r in steps])
    return steps, x, v, np.array([r.force for r in steps])


def _fit_ring(s: Signals, x, v, forces, response, starts) -> BristleRing:
    """Fit p = (ln omega, zeta, ln compliance) of ``response(p)`` -> (x, x') to the steps.

    Position and velocity both carry the ring, each weighted by its noise.
    """
    wx = 1.0 / max(s.position_noise(), 1e-15)
    wv = 1.0 / max(s.velocity_noise(), 1e-12)

    def residual(p):
        # Each step's offset enters linearly: at the optimum it is its window's mean, so it is
        # projected out (variable projection) and the solver sees three parameters, not 3 + N.
        model_x, model_v = response(p)
        rest = x - model_x
        out = np.concatenate((((rest - rest.mean(axis=1)[:, None]) * wx).ravel(),
                              ((v - model_v) * wv).ravel()))
        return np.where(np.isfinite(out), out, 1e10)    # a ring that ran away fits nothing
    best: OptimizeResult | None = None
    for p0 in starts:
        r = least_squares(residual, p0, bounds=([-np.inf, 0.01, -np.inf], [np.inf, 20.0, np.inf]),
                          x_scale="jac", max_nfev=5000)
        if best is None or r.cost < best.cost:
            best = r
    assert best is not None
    omega, zeta = math.exp(best.x[0]), float(best.x[1])
    model_x, _ = response(best.x)
    offsets = (x - model_x).mean(axis=1)
    return BristleRing(omega, zeta, zeta * omega, math.exp(best.x[2]), forces.size,
                       x.shape[1] - 1,
                       (x - offsets[:, None]) / forces[:, None],
                       np.mean(model_x / forces[:, None], axis=0))


def fit_bristle_ring(s: Signals, level: float, window_time: float = RING_WINDOW) -> BristleRing:
    """Fit the bristles' ring after the small steps from rest as a linear second-order system.

    The sampled positions after each are fitted together to a second-order step response (one
    offset each).
    """
    n = s.samples(window_time)
    _, x, v, forces = _small_steps(s, level, n)
    tau = np.arange(n + 1) * s.period

    def linear(p):
        h, h_dot = step_response(tau, math.exp(p[0]), p[1])
        gain = math.exp(p[2]) * forces[:, None]
        return gain * h[None, :], gain * h_dot[None, :]
    compliance = max(np.ptp(x[0]), 1e-12) / abs(forces[0])
    starts = [np.array([math.log(omega0), 0.5, math.log(compliance)])
              for omega0 in (100.0, 300.0, 1000.0)]
    return _fit_ring(s, x, v, forces, linear, starts)


def lugre_responses(u, period: float, p, static: dict):
    """Return (x, x') of LuGre axes from rest under the forces ``u``, (axes, samples + 1) each.

    ``u`` (axes, samples) holds each force for a period. ``p`` = (ln omega, zeta,
    ln compliance) of the ring in its linear limit, where sigma0 = 1 / compliance,
    m = sigma0 / omega^2 and sigma1 + fv = 2 zeta omega m; ``static`` gives the Gaussian map's
    fc, fs, vs and fv. Runge-Kutta 4 with sub-steps of at most a tenth of 1 / omega: in
    pre-sliding the bristles are not stiff.
    """
    u = np.asarray(u, dtype=float)
    omega, zeta, sigma0 = math.exp(p[0]), p[1], math.exp(-p[2])
    m = sigma0 / omega ** 2
    fc, fs, vs, fv = (static[k] for k in ("fc", "fs", "vs", "fv"))
    sigma1 = 2.0 * zeta * omega * m - fv
    substeps = max(1, math.ceil(10.0 * omega * period))
    h = period / substeps

    def rates(v, z, force):
        z_dot = v - sigma0 * np.abs(v) * z / (fc + (fs - fc) * np.exp(-(v / vs) ** 2))
        return (force - sigma0 * z - sigma1 * z_dot - fv * v) / m, z_dot
    x, v, z = (np.zeros(u.shape[0]) for _ in range(3))
    xs, vs_out = [x], [v]
    with np.errstate(over="ignore", invalid="ignore"):
        for force in u.T:
            for _ in range(substeps):
                a1, w1 = rates(v, z, force)
                v2 = v + 0.5 * h * a1
                a2, w2 = rates(v2, z + 0.5 * h * w1, force)
                v3 = v + 0.5 * h * a2
                a3, w3 = rates(v3, z + 0.5 * h * w2, force)
                v4 = v + h * a3
                a4, w4 = rates(v4, z + h * w3, force)
                x = x + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
                v = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
                z = z + h / 6.0 * (w1 + 2.0 * w2 + 2.0 * w3 + w4)
            xs.append(x)
            vs_out.append(v)
    return np.array(xs).T, np.array(vs_out).T


def fit_lugre_ring(s: Signals, ring: BristleRing, static: StaticFit, level: float) -> BristleRing:
    """Fit the ring again, now as LuGre's own response, starting from ``ring``.

    The linear fit reads the bristles' hysteresis as damping (z' = x' - sigma0 abs(x') z / g):
    even steps of 0.02 G on a ring of zeta = 0.1 decay as if zeta were 0.106, and sigma1 came
    out 7 % high. LuGre's response needs the Gaussian map (``static``) and fv, which the static
    experiment gives. A slow, lightly damped ring still goes on when the next step comes, so
    each step is simulated from where the rings before it have died down to 1 %. The steps
    that come sooner after the first are left out: before it the axis coasted to rest from a
    pulse, and what is left of that ring is no step's.
    """
    steps, x, v, forces = _small_steps(s, level, ring.window)
    n = ring.window
    back = s.samples(math.log(100.0) / ring.decay_rate)
    late = [k for k, step in enumerate(steps) if step.start - back >= steps[0].start]
    if len(late) < 2:
        return ring      # a ring too slow for the steps: the linear fit is what there is
    steps, x, v, forces = [steps[k] for k in late], x[late], v[late], forces[late]
    u = np.array([s.u[step.start - back:step.start + n] for step in steps])

    def lugre(p):
        model_x, model_v = lugre_responses(u, s.period, p, static.values)
        return model_x[:, back:], model_v[:, back:]
    start = np.array([math.log(ring.omega), ring.zeta, math.log(ring.compliance)])
    return _fit_ring(s, x, v, forces, lugre, [start])


def fit_mass(s: Signals, static: StaticFit, stribeck_velocity: float, level: float) -> float:
    """Estimate m from the pulses and the coasting after them.

    Over each stretch of held command while sliding, m (x'(b) - x'(a)) = sum (u - F(x')) T
    (velocities averaged over 5 samples).
    """
    skip = s.samples(0.02)
    moving = np.abs(s.v) > 20.0 * stribeck_velocity
    impulses, changes = [], []
    for r in constant_runs(s.u):
        if abs(r.force) < 1.5 * level and r.force != 0.0:
            continue            # not a pulse, nor a coast
        a, b = r.start + skip, r.end - 3
        if b - a < skip:
            continue
        inside = moving[a:b]
        if not inside.any():
            continue
        # from when it slides (a heavy axis takes a while) until it stops: the static map is the
        # friction of a sliding axis only
        a += int(np.argmax(inside))
        inside = moving[a:b]
        b = a + int(np.argmin(inside)) if not inside.all() else b
        if b - a < skip:
            continue
        va, vb = np.mean(s.v[a - 2:a + 3]), np.mean(s.v[b - 2:b + 3])
        impulses.append(float(np.sum((s.u[a:b] - static(s.v[a:b])) * np.diff(s.t[a:b + 1]))))
        changes.append(float(vb - va))
    if not changes:
        raise ValueError("no sliding stretch of held command to weigh the axis with")
    dv, j = np.array(changes), np.array(impulses)
    return float(dv @ j / (dv @ dv))


def without_rigid_body(signals: dict[str, Signals], body) -> dict[str, Signals]:
    """Each joint of an arm's recording, its command less the arm's torque at no acceleration.

    ``body`` is the arm (rigid_body.RigidBody), its joints those of ``signals`` in their order,
    each recorded at the same stamps. From each command the torque that holds the measured
    motion without accelerating it, C(q, q') q' + g(q), over the period the command is held
    (``RigidBody.holding_torque``), is taken off. What is left is each
    joint's friction and the inertia of the accelerations, and the experiments keep those to
    one joint's own: the static plateaus are at constant velocity, and the force experiment
    drives one joint at a time, so a joint's M_jj (with its armature) is the mass the fits
    weigh. No acceleration is estimated, so a noisy recording costs nothing here.
    """
    joints = list(signals)
    if list(body.names) != joints:
        raise ValueError(f"the recording's joints {joints} are not the arm's {list(body.names)}")
    stamps = [s.t for s in signals.values()]
    if any(t.shape != stamps[0].shape or np.any(t != stamps[0]) for t in stamps):
        raise ValueError("an arm's joints must be recorded at the same stamps (one joint_states "
                         "message for all of them)")
    q = np.stack([s.x for s in signals.values()], axis=1)
    v = np.stack([s.v for s in signals.values()], axis=1)
    period = signals[joints[0]].period
    torque = np.array([body.holding_torque(qk, vk, period) for qk, vk in zip(q, v)])
    return {joint: Signals(s.t, s.x, s.v, s.u - torque[:, j])
            for j, (joint, s) in enumerate(signals.items())}


# --- the whole identification --------------------------------------------------------------------

@dataclass
class Identification:
    mass: float
    mass_given: bool
    plateaus: list
    ranking: list                   # StaticFit, best first
    presliding: Presliding | None = None
    ring: BristleRing | None = None

    @property
    def static(self) -> StaticFit:
        return self.ranking[0]

    @property
    def model(self) -> str:
        """Give the friction model, LuGre where the axis shows pre-sliding motion.

        LuGre's steady state is the Gaussian map; without pre-sliding the best static model.
        """
        dynamic = self.presliding is not None and self.presliding.sigma0 is not None
        return "lugre" if dynamic else self.static.model

    @property
    def lugre_source(self) -> StaticFit:
        return next(f for f in self.ranking if f.model == "gaussian")

    @property
    def sigma1(self) -> float | None:
        if self.ring is None or self.model != "lugre":
            return None
        return 2.0 * self.mass * self.ring.decay_rate - self.lugre_source.values["fv"]

    def parameters(self) -> dict:
        """Return the plant's own parameter names: a --params-file for plant or compensators."""
        out: dict[str, float | str] = {"mass": self.mass, "friction.model": self.model}
        if self.model == "lugre":
            g = self.lugre_source.values
            out.update({f"friction.{k}": g[k] for k in ("fc", "fs", "vs", "fv")})
            sigma0 = self.presliding.sigma0 if self.presliding is not None else None
            assert sigma0 is not None     # the model is lugre only with a fitted sigma0
            out["friction.sigma0"] = sigma0
            if self.sigma1 is not None:
                out["friction.sigma1"] = self.sigma1
        else:
            out.update({f"friction.{k}": v for k, v in self.static.values.items()})
        return {k: float(v) if not isinstance(v, str) else v for k, v in out.items()}


def rest_level(fit: StaticFit) -> float:
    """Return the friction of a fitted map just above zero velocity, G(0)."""
    return float(fit(np.array([1e-9]))[0])


def identify_static(s: Signals, mass: float = 0.0) -> tuple[list, list]:
    """Return (plateaus, ranking) of a static experiment.

    ``mass`` corrects F for the small residual acceleration of the plateaus (0 before the mass
    is known).
    """
    plateaus = find_plateaus(s, mass)
    if len(plateaus) < 6 or len({p.velocity > 0 for p in plateaus}) < 2:
        raise ValueError(f"found {len(plateaus)} constant-velocity plateaus; a static map needs "
                         "at least 6, in both directions: is this the static experiment?")
    v = np.array([p.velocity for p in plateaus])
    force = np.array([p.force for p in plateaus])
    return plateaus, rank_static_models(v, force, [p.force_std for p in plateaus])


def identify_static_map(static: Signals, mass: float | None = None) -> Identification:
    """Fit the static experiment.

    The mass, where not given, is 0 until add_dynamic weighs the axis (it only corrects for the
    plateaus' small residual acceleration).
    """
    plateaus, ranking = identify_static(static, mass or 0.0)
    return Identification(mass=mass or 0.0, mass_given=mass is not None, plateaus=plateaus,
                          ranking=ranking)


def add_dynamic(result: Identification, static: Signals, dynamic: Signals) -> Identification:
    """Add the force experiment's fits to ``result``.

    These are the mass (unless given; then the plateaus again with m a taken off, where that is
    not lost in their noise), sigma0, the breakaway force and sigma1.
    """
    # the lowest break of the map: two_breaks' upper one can sit near the top of the range
    # (0.22 rad/s, flat, on a UR5 wrist), and nothing would count as sliding above 20 of it
    vs = min((value for name, value in result.static.values.items() if name in ("vs", "vs2")),
             default=STATIC_LOWEST)
    if not result.mass_given:
        result.mass = fit_mass(dynamic, result.static, vs, rest_level(result.static))
        if any(abs(result.mass * p.acceleration) > 0.1 * p.force_std for p in result.plateaus):
            result.plateaus, result.ranking = identify_static(static, result.mass)
    # Pre-sliding is LuGre's, whose steady state is the Gaussian map: the ramp is read with its
    # rest level fs. The best-ranked map's may be lower (two_breaks' was about fC where its
    # second break fitted the bristles' slow settling), and sigma0 came out 24 % high.
    level = rest_level(result.lugre_source)
    result.presliding = fit_presliding(dynamic, level, vs)
    if result.presliding.sigma0 is not None:
        first = fit_bristle_ring(dynamic, level)
        window = max(RING_WINDOW, min(RING_PERIODS * 2 * math.pi / first.omega, 0.9 * STEP_TIME))
        linear = fit_bristle_ring(dynamic, level, window) if window > RING_WINDOW else first
        result.ring = fit_lugre_ring(dynamic, linear, result.lugre_source, level)
    return result


def identify(
    static: Signals, dynamic: Signals | None = None, mass: float | None = None
) -> Identification:
    """Everything from the recordings of both experiments, or of the static one with the mass.

    Parameters
    ----------
    static
        The constant-velocity experiment's signals (the static map, the mass from them).
    dynamic
        The force experiment's signals (pre-sliding, the bristle ring, the mass), or None.
    mass
        The mass, where the dynamic experiment is not given.

    Returns
    -------
    Identification
        The ranked static fits and, with the dynamic experiment, sigma0, sigma1 and the mass.
    """
    if dynamic is None and mass is None:
        raise ValueError("without the dynamic experiment the mass must be given")
    result = identify_static_map(static, mass)
    return add_dynamic(result, static, dynamic) if dynamic is not None else result
