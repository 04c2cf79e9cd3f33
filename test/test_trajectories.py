# SPDX-License-Identifier: Apache-2.0
"""References: analytic velocity and acceleration agree with the derivatives of the position."""
import numpy as np
import pytest

from friction_servo_ros.core.trajectory import ConstantVelocitySweep, Quintic, Sinusoid, carried

T = np.linspace(0.0, 4.0, 400001)
PROFILES = [Sinusoid(), Sinusoid(0.2, 3.0, 0.1, 0.7), Quintic(0.1, 0.6, 0.5, 1.5),
            ConstantVelocitySweep((0.01, 0.1, -0.05), segment=1.0, ramp=0.2, start=0.3)]


@pytest.mark.parametrize("profile", PROFILES, ids=lambda p: type(p).__name__)
def test_velocity_and_acceleration_are_the_derivatives(profile):
    x, v, a = profile(T)
    dt = T[1] - T[0]
    np.testing.assert_allclose(
        np.gradient(x, dt)[1:-1], v[1:-1], atol=1e-6 * max(1, np.abs(v).max())
    )
    np.testing.assert_allclose(
        np.gradient(v, dt)[1:-1], a[1:-1], atol=1e-3 * max(1, np.abs(a).max())
    )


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


def test_a_sweep_holds_each_velocity_over_its_travel_where_that_takes_longer():
    sweep = ConstantVelocitySweep((0.01, 0.1, -0.05), segment=1.0, ramp=0.2, travel=0.03)
    np.testing.assert_allclose(sweep.holds, [3.0, 1.0, 1.0])
    assert sweep.duration == pytest.approx(5.0)
    x, v, _ = sweep(np.array([2.9, 3.0, 3.5, 4.5]))
    np.testing.assert_allclose(v, [0.01, 0.01, 0.1, -0.05])
    # the slow level covers its travel but for the half ramp it starts with
    np.testing.assert_allclose(x[1], 0.01 * (3.0 - 0.1), rtol=1e-12)


def test_bad_profiles_are_refused():
    with pytest.raises(ValueError):
        Quintic(duration=0.0)
    with pytest.raises(ValueError):
        ConstantVelocitySweep(())
    with pytest.raises(ValueError):
        ConstantVelocitySweep((0.1,), segment=1.0, ramp=2.0)
    with pytest.raises(ValueError):
        ConstantVelocitySweep((0.1,), travel=-1e-3)


def test_every_sinusoid_parameter_sets_the_absolute_values():
    amplitude, frequency, offset, phase = 0.2, 3.0, 0.1, 0.7
    t = np.array([0.0, 0.05, 0.3])
    w = 2 * np.pi * frequency
    x, v, a = Sinusoid(amplitude, frequency, offset, phase)(t)
    np.testing.assert_allclose(x, offset + amplitude * np.sin(w * t + phase), rtol=1e-14)
    np.testing.assert_allclose(v, amplitude * w * np.cos(w * t + phase), rtol=1e-14)
    np.testing.assert_allclose(a, -amplitude * w * w * np.sin(w * t + phase), rtol=1e-14)


def test_every_quintic_parameter_sets_the_absolute_values():
    start, end, t0, duration = -0.2, 0.4, 0.5, 1.5
    x, v, a = Quintic(start, end, t0, duration)(
        np.array([0.2, t0, t0 + duration / 2, t0 + duration, 3.0])
    )
    np.testing.assert_allclose(x, [start, start, (start + end) / 2, end, end], rtol=1e-14)
    # at mid-move the quintic's speed is 15/8 of the mean speed and its acceleration zero
    np.testing.assert_allclose(v, [0, 0, 15 / 8 * (end - start) / duration, 0, 0], atol=1e-14)
    np.testing.assert_allclose(a[2], 0.0, atol=1e-12)


def test_every_sweep_parameter_sets_the_absolute_values():
    """Check that every sweep parameter sets the absolute values.

    Each segment covers its previous level over the segment and the step over all but half the
    ramp (the smoothstep covers half the step over the ramp).
    """
    levels, segment, ramp, start = (0.01, 0.1, -0.05), 1.0, 0.2, 0.3
    x, v, _ = ConstantVelocitySweep(levels, segment=segment, ramp=ramp, start=start)(
        np.array([0.0, 1.0, 2.0, 3.0, 3.5]))
    covered = [0.01 * (segment - ramp / 2),
               0.01 * segment + 0.09 * (segment - ramp / 2),
               0.1 * segment - 0.15 * (segment - ramp / 2)]
    np.testing.assert_allclose(
        x[:4], start + np.concatenate(([0.0], np.cumsum(covered))), rtol=1e-12
    )
    np.testing.assert_allclose(x[4], x[3] - 0.05 * 0.5, rtol=1e-12)  # after the last segment: held
    np.testing.assert_allclose(v[[1, 2, 3]], [0.01, 0.1, -0.05], rtol=1e-12)


def test_a_point_carried_along_its_derivatives_is_the_reference_at_the_later_time():
    reference = Sinusoid()
    t = 0.1234
    for dt in (1e-3, -1e-3, 2.5e-3):
        xd, vd, ad = carried(tuple(float(a) for a in reference(t)), dt)
        exact = reference(t + dt)
        jerk = 0.5 * (2 * np.pi) ** 3          # the bound of the Taylor step's remainder
        assert abs(xd - exact[0]) <= jerk * abs(dt) ** 3 / 6 * 1.01
        assert abs(vd - exact[1]) <= jerk * dt ** 2 / 2 * 1.01
    # a quadratic it carries exactly, and dt = 0 leaves the point as it is
    assert carried((1.0, 2.0, 4.0), 0.5) == (1.0 + 1.0 + 0.5, 4.0, 4.0)
    assert carried((0.3, -0.2, 0.1), 0.0) == (0.3, -0.2, 0.1)
