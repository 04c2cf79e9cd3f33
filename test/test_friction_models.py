# SPDX-License-Identifier: Apache-2.0
"""The friction models of section 2.2 and LuGre's steady state, evaluated over arrays."""
import numpy as np
import pytest

from friction_servo_ros.core.friction import (
    MODEL_NAMES,
    FrictionCoefficients,
    breakaway_force,
    fitted_curve,
    friction_curve,
)

C = FrictionCoefficients(fd=0.05, fr=0.3, ft=20.0, fs2=0.2, vs2=0.05, v10=0.0005, v20=0.01)
V = np.array([-2.0, -0.3, -0.01, -0.001, -2e-4, 2e-4, 0.001, 0.01, 0.3, 2.0])
sgn = np.sign(V)
EXPECTED = {
    "coulomb": C.fc * sgn,
    "viscous": C.fv * V,
    "drag": C.fd * np.abs(V) * V,
    "stiction": C.fc * sgn + C.fv * V,
    "exponential": (C.fc + (C.fs - C.fc) * np.exp(-np.abs(V / C.vs) ** C.beta)) * sgn + C.fv * V,
    "gaussian": (C.fc + (C.fs - C.fc) * np.exp(-(V / C.vs) ** 2)) * sgn + C.fv * V,
    "tustin": (C.fc + (C.fs - C.fc) * np.exp(-np.abs(V / C.vs))) * sgn + C.fv * V,
    "two_breaks": (C.fc + (C.fs - C.fc) * np.exp(-((np.abs(V) - C.v10) / C.vs) ** 2)
                   + C.fs2 * np.exp(-((np.abs(V) - C.v20) / C.vs2) ** 2)) * sgn + C.fv * V,
    "lip": (C.fc + C.fr * np.sqrt(np.abs(V))) * sgn + C.fv * V,
    "lorentzian": (C.fc + (C.fs - C.fc) / (1 + (V / C.vs) ** 2)) * sgn + C.fv * V,
    # away from rest the stiction spring of (16) is off
    "complete": C.fc * sgn + C.fv * V + C.fd * np.abs(V) * V + C.fr * np.sqrt(np.abs(V)) * sgn,
    "lugre": (C.fc + (C.fs - C.fc) * np.exp(-(V / C.vs) ** 2)) * sgn + C.fv * V,
}


def test_every_model_is_covered():
    assert set(EXPECTED) == set(MODEL_NAMES)


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_curve_matches_its_equation_and_opposes_motion(model):
    f = friction_curve(model, V, C, position=0.1)
    np.testing.assert_allclose(f, EXPECTED[model], rtol=1e-12)
    np.testing.assert_allclose(friction_curve(model, -V, C, position=0.1), -f, rtol=1e-12)
    if model not in ("viscous", "drag"):
        assert np.all(f * V > 0)


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_the_fits_curve_is_friction_curve_with_those_coefficients_set(model):
    names = ("fc", "fs", "vs", "beta", "fv", "fs2", "vs2", "v20")
    values = [getattr(C, name) for name in names]
    expected = friction_curve(model, V, FrictionCoefficients().replace(**dict(zip(names, values))))
    np.testing.assert_array_equal(fitted_curve(model, names)(V, values), expected)


def test_complete_model_carries_the_presliding_spring_only_at_rest():
    f = friction_curve("complete", [0.0, 1e-5, 0.5], C, position=0.01, zero_velocity_band=1e-4)
    assert f[0] == pytest.approx(C.ft * 0.01)
    assert f[1] == pytest.approx(C.ft * 0.01 + C.fc + C.fv * 1e-5 + C.fr * np.sqrt(1e-5), rel=1e-9)
    assert f[2] == pytest.approx(C.fc + C.fv * 0.5 + C.fd * 0.25 + C.fr * np.sqrt(0.5))


def test_curve_keeps_the_shape_of_its_input():
    grid = np.linspace(-1, 1, 12).reshape(3, 4)
    assert friction_curve("gaussian", grid).shape == (3, 4)


def test_breakaway_levels_and_unknown_model():
    assert breakaway_force("lugre", C) == C.fs
    assert breakaway_force("coulomb", C) == C.fc
    assert breakaway_force("viscous", C) == 0.0
    with pytest.raises(ValueError, match="unknown friction model 'karnopp'.*lugre"):
        friction_curve("karnopp", V)
