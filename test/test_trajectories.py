"""References: analytic velocity and acceleration agree with the derivatives of the position."""
import numpy as np
import pytest

from friction_servo_ros.core.trajectory import ConstantVelocitySweep, Quintic, Sinusoid

T = np.linspace(0.0, 4.0, 400001)
PROFILES = [Sinusoid(), Sinusoid(0.2, 3.0, 0.1, 0.7), Quintic(0.1, 0.6, 0.5, 1.5),
            ConstantVelocitySweep((0.01, 0.1, -0.05), segment=1.0, ramp=0.2, start=0.3)]


@pytest.mark.parametrize("profile", PROFILES, ids=lambda p: type(p).__name__)
def test_velocity_and_acceleration_are_the_derivatives(profile):
    x, v, a = profile(T)
    dt = T[1] - T[0]
    np.testing.assert_allclose(np.gradient(x, dt)[1:-1], v[1:-1], atol=1e-6 * max(1, np.abs(v).max()))
    np.testing.assert_allclose(np.gradient(v, dt)[1:-1], a[1:-1], atol=1e-3 * max(1, np.abs(a).max()))


def test_paper_reference_is_half_sin_two_pi_t():
    x, v, a = Sinusoid()(np.array([0.0, 0.25]))
    np.testing.assert_allclose(x, [0.0, 0.5], atol=1e-15)
    assert v[0] == pytest.approx(np.pi) and a[1] == pytest.approx(-0.5 * (2 * np.pi) ** 2)


def test_quintic_is_rest_to_rest():
    move = Quintic(0.1, 0.6, 0.5, 1.5)
    x, v, a = move(np.array([0.0, 0.5, 2.0, 3.0]))
    np.testing.assert_allclose(x, [0.1, 0.1, 0.6, 0.6])
    np.testing.assert_allclose(v, 0.0, atol=1e-15)
    np.testing.assert_allclose(a, 0.0, atol=1e-15)


def test_sweep_holds_each_velocity_after_its_ramp():
    sweep = ConstantVelocitySweep((0.01, 0.1, -0.05), segment=1.0, ramp=0.2)
    _, v, a = sweep(np.array([0.5, 0.99, 1.5, 2.5, 3.5]))
    np.testing.assert_allclose(v, [0.01, 0.01, 0.1, -0.05, -0.05])
    np.testing.assert_allclose(a, 0.0)


def test_bad_profiles_are_refused():
    with pytest.raises(ValueError):
        Quintic(duration=0.0)
    with pytest.raises(ValueError):
        ConstantVelocitySweep(())
    with pytest.raises(ValueError):
        ConstantVelocitySweep((0.1,), segment=1.0, ramp=2.0)
