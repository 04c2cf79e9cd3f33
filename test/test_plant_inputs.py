# SPDX-License-Identifier: Apache-2.0
"""What enters and leaves the plant, each on its own, against a response derived by hand.

The axis runs open loop here (a law with every gain zero commands u = 0), so what moves it is the
disturbance alone, and what the loop measures is the state plus the noise alone:
    m x'' = -fv x' - d(t)     (1) with viscous friction (7): a first-order linear ODE for x'.
"""
import math

import numpy as np
import pytest

from friction_servo_ros.core.closed_loop import simulate
from friction_servo_ros.core.controller import ControllerConfig
from friction_servo_ros.core.disturbance import Disturbance, MeasurementNoise
from friction_servo_ros.core.friction import FrictionCoefficients
from friction_servo_ros.core.plant import PlantConfig, ServoPlant
from friction_servo_ros.core.regressors import Regressor
from friction_servo_ros.core.trajectory import Sinusoid

M, FV = 2.0, 0.8
OPEN_LOOP = ControllerConfig(k1=0.0, gamma=0.0, theta0=0.0)      # u = 0 whatever the state


def open_loop(plant: PlantConfig, duration=2.0, rate=1000.0):
    return simulate(plant, OPEN_LOOP, Regressor.named("pid"), Sinusoid(), duration, rate)


def viscous(**kwargs) -> PlantConfig:
    return PlantConfig(
        mass=M, friction_model="viscous", friction=FrictionCoefficients(fv=FV), **kwargs
    )


def test_a_constant_disturbance_pushes_the_axis_against_its_sign_by_its_size():
    d0, a = 0.5, FV / M
    run = open_loop(viscous(disturbance=Disturbance(constant=d0)))
    t = run.t
    v = -(d0 / FV) * (1 - np.exp(-a * t))                      # m x'' = -fv x' - d0
    x = -(d0 / FV) * (t - (1 - np.exp(-a * t)) / a)
    assert np.all(run.u == 0.0)
    # the sub-steps' discretisation error is absolute near t = 0 (5e-7 m here)
    np.testing.assert_allclose(run.v[:, 0], v, rtol=2e-3, atol=1e-6)
    np.testing.assert_allclose(run.x[:, 0], x, rtol=2e-3, atol=1e-6)
    assert run.x[-1, 0] < -0.35                                 # d > 0 pushes towards negative x


def test_a_sinusoidal_disturbance_has_its_amplitude_and_frequency():
    amplitude, frequency, a = 0.3, 2.0, FV / M
    w = 2 * math.pi * frequency
    run = open_loop(viscous(disturbance=Disturbance(amplitude=amplitude, frequency=frequency)))
    t = run.t
    # x'' + a x' = -(A/m) sin(w t) from rest
    v = (
        -(amplitude / M)
        * (a * np.sin(w * t) - w * np.cos(w * t) + w * np.exp(-a * t))
        / (a * a + w * w)
    )
    np.testing.assert_allclose(run.v[:, 0], v, rtol=0, atol=2e-3 * np.abs(v).max())


def test_the_disturbance_is_sampled_where_each_substep_ends():
    """Each sub-step holds the force at d of its end (where an implicit step evaluates it)."""
    plant = ServoPlant(PlantConfig(disturbance=Disturbance(amplitude=2.0, frequency=3.0),
                                   max_substep=2.5e-4))
    samples = plant.disturbance_samples(np.array([0.01, 0.02]), 1e-3)
    ends = np.array([0.01, 0.02])[:, None] + 2.5e-4 * np.arange(1, 5)
    np.testing.assert_array_equal(samples.shape, (2, 4))
    np.testing.assert_allclose(samples, 2.0 * np.sin(2 * np.pi * 3.0 * ends), rtol=1e-12)


def test_run_friction_is_the_friction_the_plant_applies():
    d0 = 0.5
    run = open_loop(viscous(disturbance=Disturbance(constant=d0)))
    a, h = FV / M, PlantConfig().max_substep
    # viscous friction fv x', applied over the last sub-step before t_k (semi-implicit Euler
    # evaluates it where the sub-step starts); at the first sample nothing has moved yet
    v_applied = -(d0 / FV) * (1 - np.exp(-a * (run.t - h)))
    np.testing.assert_allclose(run.friction[1:, 0], FV * v_applied[1:], rtol=2e-3)
    assert run.friction[0, 0] == 0.0
    # a Coulomb axis pushed hard slides against fC
    coulomb = open_loop(PlantConfig(mass=M, friction_model="coulomb",
                                    friction=FrictionCoefficients(fc=1.5),
                                    disturbance=Disturbance(constant=-4.0)), duration=0.5)
    np.testing.assert_allclose(coulomb.friction[10:, 0], 1.5)


@pytest.mark.parametrize("position_std,velocity_std", [(1e-3, 0.0), (0.0, 2e-2)])
def test_each_noise_channel_reaches_only_its_own_signal(position_std, velocity_std):
    run = open_loop(PlantConfig(noise=MeasurementNoise(position_std, velocity_std, seed=3)), 5.0)
    x, v = run.x[:, 0], run.v[:, 0]       # measured; the axis itself stays at rest (u = 0)
    for measured, std in ((x, position_std), (v, velocity_std)):
        if std:
            assert (
                np.std(measured) == pytest.approx(std, rel=0.05)
                and abs(np.mean(measured)) < 0.1 * std
            )
        else:
            assert np.all(measured == 0.0)
    # the law sees what was measured: e = xd - x_measured
    np.testing.assert_array_equal(run.e[:, 0], run.xd - x)


def test_max_substep_sets_the_substeps_and_the_accuracy():
    """Check that the LuGre axis converges to the ODE solution as max_substep shrinks.

    Open loop under a force: halving max_substep must change the result, and bring it closer.
    """
    assert [PlantConfig(max_substep=h).substeps(1e-3) for h in (1e-3, 2.5e-4, 1e-4, 3e-5)] == [
        1,
        4,
        10,
        34,
    ]
    from scipy.integrate import solve_ivp
    c, force = FrictionCoefficients(), 1.3

    def rhs(t, y):
        v, z = y[1], y[2]
        g = c.fc + (c.fs - c.fc) * math.exp(-(v / c.vs) ** 2)
        z_dot = v - abs(v) * c.sigma0 * z / g
        return [v, force - (c.sigma0 * z + c.sigma1 * z_dot + c.fv * v), z_dot]
    exact = solve_ivp(rhs, (0, 0.05), [0, 0, 0], method="LSODA", rtol=1e-11, atol=1e-13).y[:, -1]
    errors = []
    for h in (1e-3, 1e-4, 1e-5):
        plant = ServoPlant(PlantConfig(max_substep=h))
        for _ in range(50):
            plant.step(force, 1e-3)
        errors.append(abs(plant.x[0] - exact[0]))
    assert errors[0] > 3 * errors[1] > 9 * errors[2], errors
