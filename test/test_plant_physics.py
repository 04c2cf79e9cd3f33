# SPDX-License-Identifier: Apache-2.0
"""Physics of the simulated axis: Stribeck curve, pre-sliding, breakaway, integrator accuracy."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

from friction_servo_ros.core.friction import FrictionCoefficients, friction_curve
from friction_servo_ros.core.identification import step_response
from friction_servo_ros.core.plant import PlantConfig, ServoPlant

C = FrictionCoefficients()
PERIOD = 1e-3


def hold_velocity(plant, velocity, seconds, gain=3000.0, period=1e-4):
    """Hold the plant at a velocity with a stiff PI loop; return the friction it settles at.

    The gain beats the Stribeck curve's negative slope (about -600 N s/m near x's).
    """
    integral = 0.0
    for _ in range(int(seconds / period)):
        error = velocity - plant.v[0]
        integral += error * period
        plant.step(gain * error + 30 * gain * integral, period)
    return plant.friction[0]


@pytest.mark.parametrize("velocity", [0.0005, 0.001, 0.002, 0.005, 0.05, 0.5, -0.001, -0.2])
def test_steady_sliding_follows_the_stribeck_curve(velocity):
    plant = ServoPlant(PlantConfig())
    friction = hold_velocity(plant, velocity, 2.0)
    expected = np.sign(velocity) * (C.fc + (C.fs - C.fc) * np.exp(-(velocity / C.vs) ** 2)) \
        + C.fv * velocity
    assert plant.v[0] == pytest.approx(velocity, rel=1e-3)
    assert friction == pytest.approx(expected, rel=2e-3)
    assert friction_curve("lugre", velocity) == pytest.approx(expected, rel=1e-12)


def ramp_and_hold(force, ramp=1.0, hold=1.0):
    """Ramp the force up over ``ramp`` s (no bristle ringing), hold it; positions while held."""
    plant = ServoPlant(PlantConfig())
    ramp_steps, hold_steps = int(ramp / PERIOD), int(hold / PERIOD)
    held = []
    for k in range(ramp_steps + hold_steps):
        plant.step(force * min(1.0, (k + 1) / ramp_steps), PERIOD)
        if k >= ramp_steps:
            held.append(plant.x[0])
    return plant, np.array(held)


@pytest.mark.parametrize("fraction", [0.05, 0.1, 0.2])
def test_force_well_below_coulomb_gives_bounded_presliding_near_f_over_sigma0(fraction):
    force = fraction * C.fc
    plant, held = ramp_and_hold(force)
    # LuGre is no pure spring: z lags x by a slip that grows with F / fs (its known drift).
    assert held[-1] == pytest.approx(force / C.sigma0, rel=0.12)
    assert np.ptp(held[len(held) // 2:]) < 1e-4 * held[-1]   # settles and stays put
    assert plant.z[0] == pytest.approx(force / C.sigma0, rel=1e-6)  # bristles carry F


def test_breakaway_happens_above_fs_and_not_well_below():
    below, held = ramp_and_hold(0.9 * C.fs)
    assert np.max(np.abs(held)) < 10 * C.fs / C.sigma0
    assert np.ptp(held[len(held) // 2:]) < 1e-4 * held[-1]
    above, _ = ramp_and_hold(1.02 * C.fs, hold=0.5)
    assert above.v[0] > 0.1


@pytest.mark.parametrize("model", ["coulomb", "stiction", "gaussian", "lorentzian"])
def test_static_models_stick_below_breakaway_and_slide_above(model):
    breakaway = C.fs if model != "coulomb" else C.fc
    below, above = (ServoPlant(PlantConfig(friction_model=model)) for _ in range(2))
    for _ in range(500):
        below.step(0.95 * breakaway, PERIOD)
        above.step(1.05 * breakaway + 0.5, PERIOD)
    assert below.x[0] == 0.0 and below.v[0] == 0.0
    assert below.friction[0] == pytest.approx(0.95 * breakaway)   # force of constraint (3)
    assert above.v[0] > 0.1


def test_coulomb_axis_accelerates_at_the_net_force():
    plant = ServoPlant(PlantConfig(friction_model="coulomb"))
    for _ in range(1000):
        plant.step(3.0, PERIOD)
    assert plant.v[0] == pytest.approx((3.0 - C.fc) * 1.0, rel=1e-3)


def lugre_reference(u_samples, t_end):
    """LuGre axis under the same zero-order-held force, by LSODA at tight tolerance."""
    def rhs(t, y):
        v, z = y[1], y[2]
        u = u_samples[min(int(t / PERIOD), len(u_samples) - 1)]
        g = C.fc + (C.fs - C.fc) * np.exp(-(v / C.vs) ** 2)
        z_dot = v - abs(v) * C.sigma0 * z / g
        return [v, u - C.sigma0 * z - C.sigma1 * z_dot - C.fv * v, z_dot]
    y, ends = np.zeros(3), []
    for k in range(len(u_samples)):  # one solve per hold interval: the input jumps in between
        y = solve_ivp(rhs, (k * PERIOD, (k + 1) * PERIOD), y, method="LSODA", rtol=1e-10,
                      atol=1e-13).y[:, -1]
        ends.append(y[:2].copy())
    return np.array(ends)


def test_integrator_converges_to_the_ode_solution_as_the_substep_shrinks():
    t = np.arange(400) * PERIOD
    u = 2.5 * np.sin(2 * np.pi * 5 * t)      # through stiction, reversal and sliding
    reference = lugre_reference(u, t[-1])
    errors = []
    for substep in (1e-3, 1e-4, 1e-5):
        plant = ServoPlant(PlantConfig(max_substep=substep))
        states = []
        for uk in u:
            plant.step(uk, PERIOD)
            states.append([plant.x[0], plant.v[0]])
        errors.append(np.max(np.abs(np.array(states) - reference), axis=0))
    errors = np.array(errors)
    # second order: a tenth of the sub-step, at most a fiftieth of the error (backward Euler,
    # first order, gave a tenth)
    assert np.all(errors[1] < errors[0] / 50) and np.all(errors[2] < errors[1] / 50), errors
    assert errors[2][1] < 1e-5 * np.max(np.abs(reference[:, 1]))


@pytest.mark.parametrize("zeta", [0.05, 0.1, 0.5])
def test_the_pre_sliding_ring_has_the_damping_its_coefficients_give(zeta):
    """A small force step from rest rings at sqrt(sigma0 / m) with zeta = (sigma1 + fv) / (2 m w).

    Backward Euler at the default sub-step damped a 536 rad/s ring by about w h / 2 more, and
    a robot joint's sigma1 identified from it came out 30 % above its coefficients at zeta = 0.1.
    The step is 0.2 % of fC, where the bristles act linearly.
    """
    mass, sigma0, fc = 0.7, 2.0e5, 0.3
    omega = np.sqrt(sigma0 / mass)
    friction = C.replace(fc=fc, fs=1.5 * fc, fv=0.4 * fc, sigma0=sigma0,
                         sigma1=2 * zeta * omega * mass - 0.4 * fc)
    plant, force = ServoPlant(PlantConfig(mass=mass, friction=friction)), 0.002 * fc
    x = []
    for _ in range(100):
        x.append(plant.x[0])
        plant.step(force, PERIOD)
    tau = np.arange(len(x)) * PERIOD

    def misfit(p):
        return step_response(tau, p[0], p[1])[0] - np.array(x) * sigma0 / force
    fit = least_squares(misfit, [omega * 1.1, 0.3], x_scale=[omega, 1.0])
    assert fit.x[0] == pytest.approx(omega, rel=0.01)
    assert fit.x[1] == pytest.approx(zeta, rel=0.02)
