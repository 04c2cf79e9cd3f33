# SPDX-License-Identifier: Apache-2.0
"""Regressors S(x, x'): the section-4 sets, the complete model (18), the RBF network (20)."""
import numpy as np
import pytest

from friction_servo_ros.core.regressors import NAMED_SETS, Regressor

X = np.array([0.3, -0.2, 0.1, 0.0])
V = np.array([0.5, -2.0, 0.0, 1e-5])


def test_case_four_is_sgn_v_abs_v_sqrt():
    s = Regressor.named("case4")(X, V)
    expected = np.stack([np.sign(V), V, np.abs(V) * V, np.sqrt(np.abs(V)) * np.sign(V)], axis=-1)
    np.testing.assert_allclose(s, expected)


def test_each_case_extends_the_one_before():
    cases = [NAMED_SETS[f"case{i}"] for i in range(1, 5)]
    for smaller, larger in zip(cases, cases[1:]):
        assert larger[:len(smaller)] == smaller and len(larger) == len(smaller) + 1


def test_complete_model_has_the_stiction_term_only_at_rest():
    s = Regressor.named("complete", zero_velocity_band=1e-4)(X, V)
    np.testing.assert_allclose(s[:, 0], [0.0, 0.0, 0.1, 0.0])
    assert Regressor.named("complete").labels == ("stiction", "coulomb", "viscous", "drag", "lip")


def test_rbf_grid_nodes_are_gaussians_around_their_centres():
    net = Regressor.rbf_grid(10, 10, (-0.5, 0.5), (-np.pi, np.pi), width_sq=10.0)
    assert net.size == 100 and net.centres.shape == (100, 2)
    s = net(X, V)
    c = net.centres
    expected = np.exp(-((X[:, None] - c[:, 0]) ** 2 + (V[:, None] - c[:, 1]) ** 2) / 10.0)
    np.testing.assert_allclose(s, expected, rtol=1e-12)
    assert net(c[17, 0], c[17, 1])[17] == 1.0


def test_terms_and_nodes_combine_and_pid_is_empty():
    mixed = Regressor(terms=("coulomb",), centres=[[0.0, 0.0]], width_sq=2.0)
    np.testing.assert_allclose(mixed(1.0, 1.0), [1.0, np.exp(-1.0)])
    assert Regressor.named("pid")(X, V).shape == (4, 0)


def test_bad_regressors_are_refused():
    with pytest.raises(ValueError, match="unknown regressor terms"):
        Regressor(terms=("friction",))
    with pytest.raises(ValueError, match="unknown regressor set"):
        Regressor.named("case5")
    with pytest.raises(ValueError, match="sigma"):
        Regressor(centres=[[0, 0]], width_sq=0.0)
    with pytest.raises(ValueError):
        Regressor.rbf_grid(0, 10, (-1, 1), (-1, 1))
