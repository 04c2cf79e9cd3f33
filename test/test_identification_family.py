# SPDX-License-Identifier: Apache-2.0
"""Identification over a family of LuGre axes, not only the default one.

Eight axes of a seeded Latin hypercube design span a robot's joints:
- mass 0.2-10 kg, fC 0.2-5 N and sigma0 1e4-1e6 N/m, each log-uniform;
- a bristle damping ratio (sigma1 + fv) / (2 sqrt(sigma0 m)) of 0.1-1;
- fs = 1.5 fC, fv = 0.4 fC N s/m.
Four of them again at the range's lightest damping, zeta = 0.1. Each is identified through the
core, with its static loop tuned for the power of two nearest its mass (a datasheet's figure).
Every axis must meet the single axis's targets: noise-free the static map within 2 %, sigma0
and sigma1 within 10 %; with 1e-6 m and 1e-4 m/s of noise 10 % and 30 %. The softest bristles
(axes 4 and 5) need the static plateaus held over their travel and sigma0 read with the
Gaussian map's rest level; the stiffest, with noise, the small steps at 0.25 G and the ring
fitted as LuGre's (doc/identification.md).
"""
import math

import numpy as np
import pytest
from scipy.stats import qmc

from friction_servo_ros import identify as I

SEED, AXES = 21, 8
TARGETS = {"fc": 0.02, "fs": 0.02, "vs": 0.02, "fv": 0.02, "sigma0": 0.10, "sigma1": 0.10}
NOISY_TARGETS = {"fc": 0.10, "fs": 0.10, "vs": 0.10, "fv": 0.10, "sigma0": 0.30, "sigma1": 0.30}

pytestmark = pytest.mark.slow


def family() -> list[dict]:
    """Return the plant values of the family's axes, in the design's order."""
    design = qmc.LatinHypercube(d=4, seed=SEED).random(AXES)
    low, high = np.log([0.2, 0.2, 1e4]), np.log([10.0, 5.0, 1e6])
    axes = []
    for row in design:
        mass, fc, sigma0 = np.exp(low + row[:3] * (high - low))
        zeta = 0.1 + 0.9 * row[3]
        fv = 0.4 * fc
        axes.append({"mass": float(mass), "friction.fc": float(fc),
                     "friction.fs": float(1.5 * fc), "friction.fv": float(fv),
                     "friction.sigma0": float(sigma0),
                     "friction.sigma1": float(2 * zeta * math.sqrt(sigma0 * mass) - fv)})
    return axes


def damping_ratio(axis: dict) -> float:
    return (axis["friction.sigma1"] + axis["friction.fv"]) / (
        2 * math.sqrt(axis["friction.sigma0"] * axis["mass"]))


def test_the_family_spans_the_ranges_asked_for():
    axes = family()
    for key, low, high in (("mass", 0.2, 10.0), ("friction.fc", 0.2, 5.0),
                           ("friction.sigma0", 1e4, 1e6)):
        values = [axis[key] for axis in axes]
        assert low <= min(values) and max(values) <= high
        assert max(values) / min(values) > (high / low) ** 0.5      # spread, not clustered
    ratios = [damping_ratio(axis) for axis in axes]
    assert 0.1 <= min(ratios) < 0.3 and 0.8 < max(ratios) <= 1.0


# The range's lightest damping on the family's stiffest, softest, lightest and heaviest axes:
# the design's own lowest is 0.20.
LIGHTEST = [(index, 0.1) for index in (0, 4, 5, 6)]


def with_damping_ratio(axis: dict, zeta: float) -> dict:
    return {**axis, "friction.sigma1": 2 * zeta * math.sqrt(axis["friction.sigma0"] * axis["mass"])
            - axis["friction.fv"]}


CASES = [(i, None, False) for i in range(AXES)] + [(i, z, False) for i, z in LIGHTEST] + [
    (i, None, True) for i in range(AXES)]
NOISE = {"noise.position_std": 1e-6, "noise.velocity_std": 1e-4, "noise.seed": 3}
IDS = [f"axis{i}" + (f"-zeta{z}" if z else "") + ("-noisy" if noisy else "")
       for i, z, noisy in CASES]


@pytest.mark.parametrize("index,zeta,noisy", CASES, ids=IDS)
def test_each_axis_of_the_family_is_identified_within_the_targets(index, zeta, noisy):
    axis = family()[index] if zeta is None else with_damping_ratio(family()[index], zeta)
    axis = {**axis, **NOISE} if noisy else axis
    loop_mass = 2.0 ** round(math.log2(axis["mass"]))
    result, _ = I.identify_offline(axis, loop_mass=loop_mass)
    found, true = result.parameters(), I.truth(axis)
    assert found["friction.model"] == "lugre"
    assert found["mass"] == pytest.approx(axis["mass"], rel=0.01)
    errors = {name: found[f"friction.{name}"] / true[f"friction.{name}"] - 1.0
              for name in TARGETS}
    bounds = NOISY_TARGETS if noisy else TARGETS
    assert all(abs(errors[name]) <= bound for name, bound in bounds.items()), (
        f"axis {index} (zeta {damping_ratio(axis):.2f}): "
        + ", ".join(f"{name} {100 * e:+.1f} %" for name, e in errors.items()))
