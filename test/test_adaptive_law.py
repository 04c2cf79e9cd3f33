# SPDX-License-Identifier: Apache-2.0
"""The sampled law (30) with (33)/(42): one sample against a hand calculation, and its parts."""
from dataclasses import replace

import numpy as np
import pytest

from friction_servo_ros.core.controller import (
    OUTPUTS,
    AdaptiveController,
    ControllerConfig,
    carry_over,
)
from friction_servo_ros.core.regressors import Regressor

T = 1e-3
col = OUTPUTS.index


def test_one_sample_by_hand():
    config = ControllerConfig(lambda_=50.0, k1=80.0, ki=2.0, k2=0.5, robust="tanh", eps_r=0.01,
                              gamma=[10.0, 1.0, 2.0], sigma=0.1, theta0=[1.0, 0.5, 0.2])
    law = AdaptiveController(config, Regressor.named("case2"))
    x, v, xd, vd, ad = 0.1, 0.2, 0.11, 0.25, -1.0
    out = law.update(x, v, xd, vd, ad, T)[0]
    e, e_dot = xd - x, vd - v
    r = e_dot + 50.0 * e
    phi = np.array([ad + 50.0 * e_dot, np.sign(v), v])
    theta = np.array([1.0, 0.5, 0.2])
    theta = theta + T * (np.array([10.0, 1.0, 2.0]) * phi * r - 0.1 * theta)   # (42), then used
    integral = T * r
    u = theta @ phi + 80.0 * r + 0.5 * np.tanh(r / 0.01) + 2.0 * integral
    assert out[col("u")] == pytest.approx(u, rel=1e-12)
    assert out[col("r")] == pytest.approx(r) and out[col("xr_ddot")] == pytest.approx(phi[0])
    assert out[col("u_friction")] == pytest.approx(theta[1:] @ phi[1:])
    assert out[col("u_mass")] + out[col("u_friction")] + out[col("u_feedback")] \
        + out[col("u_robust")] + out[col("u_integral")] == pytest.approx(u)
    np.testing.assert_allclose(law.theta[0], theta)


@pytest.mark.parametrize(
    "robust,expected",
    [("none", 0.0), ("sgn", 2.0), ("tanh", 2.0 * np.tanh(0.5)), ("saturation", 1.0)],
)
def test_robust_terms(robust, expected):
    law = AdaptiveController(
        ControllerConfig(lambda_=1.0, k1=0.0, k2=2.0, robust=robust, eps_r=2.0),
        Regressor.named("pid"),
    )
    out = law.update(0.0, 0.0, 0.0, 1.0, 0.0, T)[0]     # r = 1
    assert out[col("u_robust")] == pytest.approx(expected)


def test_sigma_modification_pulls_the_estimate_to_zero_without_error():
    law = AdaptiveController(
        ControllerConfig(gamma=5.0, sigma=2.0, theta0=1.0), Regressor.named("case1")
    )
    for _ in range(1000):
        law.update(0.0, 0.1, 0.0, 0.1, 0.0, T)           # r = 0
    np.testing.assert_allclose(law.theta[0], (1.0 - 2.0 * T) ** 1000 * np.ones(2), rtol=1e-9)
    np.testing.assert_allclose(law.theta[0], np.exp(-2.0), rtol=3e-3)   # the continuous decay
    law.reset()
    np.testing.assert_allclose(law.theta[0], [1.0, 1.0])
    assert law.integral[0] == 0.0


def test_output_limit_and_batch_entries_are_independent():
    config = ControllerConfig(k1=np.array([10.0, 1000.0]), u_max=50.0)
    law = AdaptiveController(config, Regressor.named("pid"), batch=2)
    np.testing.assert_allclose(
        law.update(0.0, 0.0, 0.1, 0.0, 0.0, T)[:, col("u")], [10.0 * 5.0, 50.0]
    )
    np.testing.assert_allclose(
        law.update(0.0, 0.0, -0.1, 0.0, 0.0, T)[:, col("u")], [-10.0 * 5.0, -50.0]
    )


def test_bad_gains_are_refused_with_the_rule():
    with pytest.raises(ValueError, match="k1 >= 0"):
        ControllerConfig(k1=-1.0)
    with pytest.raises(ValueError, match="lambda > 0"):
        ControllerConfig(lambda_=0.0)
    with pytest.raises(ValueError, match="unknown robust term"):
        ControllerConfig(robust="smc")
    with pytest.raises(ValueError, match="gamma has 3 entries.*has 5"):
        AdaptiveController(ControllerConfig(gamma=[1.0, 2.0, 3.0]), Regressor.named("case4"))


def adapted(regressor: Regressor, seed: int = 0) -> AdaptiveController:
    """Make a law whose estimates and integral have values no rule would make up."""
    law = AdaptiveController(ControllerConfig(gamma=1.0), regressor)
    law.theta[:] = np.random.default_rng(seed).uniform(1.0, 2.0, law.theta.shape)
    law.integral[:] = 0.37
    return law


THETA0 = -5.0       # what a term that is not kept starts from: far from every adapted value


def switched(old: AdaptiveController, regressor: Regressor) -> AdaptiveController:
    new = AdaptiveController(ControllerConfig(gamma=1.0, theta0=THETA0), regressor)
    carry_over(old, new)
    return new


def test_a_switch_keeps_the_mass_the_integral_and_each_basis_term_by_name():
    old = adapted(Regressor(terms=("coulomb", "viscous")))
    new = switched(old, Regressor(terms=("drag", "viscous", "coulomb")))    # reordered, plus one
    value = dict(zip(old.labels, old.theta[0]))
    assert new.labels == ("m", "drag", "viscous", "coulomb")
    np.testing.assert_array_equal(
        new.theta[0], [value["m"], THETA0, value["viscous"], value["coulomb"]]
    )
    np.testing.assert_array_equal(new.integral, old.integral)


def test_rbf_weights_are_kept_for_the_same_network_only():
    grid = Regressor.rbf_grid(3, 4, (-0.5, 0.5), (-3.0, 3.0))
    old = adapted(grid)
    same = switched(old, Regressor.rbf_grid(3, 4, (-0.5, 0.5), (-3.0, 3.0)))
    np.testing.assert_array_equal(same.theta, old.theta)
    for other in (Regressor.rbf_grid(3, 4, (-0.5, 0.5), (-3.0, 3.0), width_sq=5.0),     # width
                  Regressor.rbf_grid(3, 4, (-0.6, 0.5), (-3.0, 3.0)),                    # centres
                  Regressor.rbf_grid(4, 3, (-0.5, 0.5), (-3.0, 3.0))):                   # grid
        new = switched(old, other)
        assert new.theta[0, 0] == old.theta[0, 0]                                       # m^ still
        np.testing.assert_array_equal(new.theta[0, 1:], THETA0)


def test_basis_terms_survive_beside_a_changed_network():
    old = adapted(Regressor(terms=("coulomb",), centres=[(0.0, 0.0), (0.1, 1.0)]))
    new = switched(old, Regressor(terms=("coulomb",), centres=[(0.0, 0.0)]))
    np.testing.assert_array_equal(new.theta[0], [old.theta[0, 0], old.theta[0, 1], THETA0])


def test_the_normalized_step_is_the_gradient_step_divided_by_one_plus_t_phi_gamma_phi():
    from friction_servo_ros import parameters as P
    values = {"regressor": "case2", "gamma": [5.0, 3.0, 2.0], "theta0": [0.5, 0.2, 0.1],
              "sigma": 0.3, "mass_min": 0.1, "engage.duration": 0.0}
    plain = AdaptiveController(*P.controller(values))
    normed = AdaptiveController(*P.controller({**values, "adaptation": "normalized"}))
    x, v, xd, vd, ad, period = 0.01, 0.4, 0.02, 0.5, 3.0, 2e-3
    plain.update(x, v, xd, vd, ad, period)
    normed.update(x, v, xd, vd, ad, period)
    e, e_dot = xd - x, vd - v
    r = e_dot + 50.0 * e
    phi = np.array([ad + 50.0 * e_dot, 1.0, v])
    gamma, theta0 = np.array([5.0, 3.0, 2.0]), np.array([0.5, 0.2, 0.1])
    scale = 1.0 / (1.0 + period * np.sum(gamma * phi ** 2))
    np.testing.assert_allclose(
        normed.theta[0], theta0 + period * (scale * gamma * phi * r - 0.3 * theta0), rtol=1e-13
    )
    np.testing.assert_allclose(plain.theta[0], theta0 + period * (gamma * phi * r - 0.3 * theta0),
                               rtol=1e-13)


def test_projection_keeps_the_mass_estimate_above_its_bound_and_nothing_else():
    """Clip m^ to mass_min where the step would take it below, and change nothing above.

    The friction estimates and u follow from the projected theta^.
    """
    config = ControllerConfig(k1=80.0, gamma=10.0, theta0=[0.6, 0.0, 0.0], mass_min=0.5)
    law, free = (
        AdaptiveController(replace(config, mass_min=m), Regressor.named("case2"))
        for m in (0.5, 0.0)
    )
    # r = 0.25, xr'' = ad + lambda e' = -90: the step lowers m^ by T Gamma 90 r = 0.225
    args = (0.0, 0.0, 0.001, 0.2, -100.0, T)
    out, unprojected = law.update(*args)[0], free.update(*args)[0]
    assert free.theta[0, 0] < 0.5 and law.theta[0, 0] == 0.5
    np.testing.assert_array_equal(law.theta[0, 1:], free.theta[0, 1:])
    assert out[col("u_mass")] == pytest.approx(0.5 * out[col("xr_ddot")])
    assert out[col("u_friction")] == unprojected[col("u_friction")]
    above = AdaptiveController(replace(config, theta0=[2.0, 0.0, 0.0]), Regressor.named("case2"))
    reference = AdaptiveController(replace(config, theta0=[2.0, 0.0, 0.0], mass_min=0.0),
                                   Regressor.named("case2"))
    np.testing.assert_array_equal(above.update(*args), reference.update(*args))


def test_projection_bounds_the_mass_estimate_from_above():
    """mass_max clips a step that would wind m^ up; u uses the clipped value."""
    config = ControllerConfig(k1=80.0, gamma=10.0, theta0=[1.9, 0.0, 0.0], mass_max=2.0)
    law, free = (
        AdaptiveController(replace(config, mass_max=m), Regressor.named("case2"))
        for m in (2.0, 0.0)
    )
    args = (0.0, 0.0, 0.001, 0.2, 100.0, T)       # r = 0.25, xr'' = 110: m^ up by 0.275
    out = law.update(*args)[0]
    free.update(*args)
    assert free.theta[0, 0] > 2.0 and law.theta[0, 0] == 2.0
    assert out[col("u_mass")] == pytest.approx(2.0 * out[col("xr_ddot")])
    with pytest.raises(ValueError, match="mass_max = 0 or >= mass_min"):
        ControllerConfig(mass_min=1.0, mass_max=0.5)
