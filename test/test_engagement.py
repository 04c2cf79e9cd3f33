# SPDX-License-Identifier: Apache-2.0
"""The law from wherever the axis is, in the core.

Engagement, the normalised step, anti-windup and the region of attraction (test_recovery.py
takes the same cases through the nodes).
"""
from dataclasses import replace

import numpy as np
import pytest

from friction_servo_ros import parameters as P
from friction_servo_ros import region
from friction_servo_ros.core.closed_loop import simulate
from friction_servo_ros.core.controller import (
    ENGAGE_DURATION,
    OUTPUTS,
    AdaptiveController,
    ControllerConfig,
)
from friction_servo_ros.core.metrics import last_second_rms
from friction_servo_ros.core.plant import PlantConfig, ServoPlant
from friction_servo_ros.core.regressors import Regressor
from friction_servo_ros.core.trajectory import Quintic, Sinusoid
from friction_servo_ros.resources import config_file
from friction_servo_ros.study import load_study

T = 1e-3


def rms(run) -> np.ndarray:
    return last_second_rms(run.t, run.e)


def col(name: str) -> int:
    return OUTPUTS.index(name)


def shipped(case: str, **controller):
    """(plant, controller config, regressor) of config/<case>.yaml, with changes."""
    values = P.load_params_file(config_file(f"{case}.yaml"))
    config, regressor = P.controller({**values.get("controller", {}), **controller})
    return P.plant_config(values.get("plant", {})), config, regressor


@pytest.mark.parametrize("case", ["case3", "case4"])
def test_a_reference_half_a_metre_and_a_metre_off_is_joined_and_tracked(case):
    """Check that an engaged law joins a reference 0.5 m and 1 m off and tracks it.

    Without engagement the paper's step diverges from 0.5 m at 1 kHz (the first step makes
    m^ = 44 kg); engaged, the last second is the nominal run's to within 3x.
    """
    plant, config, regressor = shipped(case)
    assert config.engage == ENGAGE_DURATION
    nominal = rms(simulate(plant, config, regressor, Sinusoid(), 3.0))[0]
    for offset in (0.5, 1.0):
        run = simulate(plant, config, regressor, Sinusoid(offset=offset), 3.0)
        assert not run.diverged[0] and rms(run)[0] < 3 * nominal, offset
    unengaged = simulate(plant, replace(config, engage=0.0), regressor, Sinusoid(offset=0.5), 3.0)
    assert unengaged.diverged[0] or rms(unengaged)[0] > 1e3 * nominal


def test_engaging_starts_at_zero_error_and_joins_the_reference_without_a_step():
    config = ControllerConfig(k1=80.0, gamma=10.0, engage=0.4)
    law = AdaptiveController(config, Regressor.named("case3"))
    reference, x0 = Sinusoid(offset=0.3), -0.2
    xd0 = reference(0.0)[0]
    offsets, errors, rates = [], [], []
    for k in range(600):
        out = law.update(x0, 0.0, *reference(k * T), T)[0]   # the axis held where it is
        offsets.append(out[col("engage_offset")])
        errors.append(out[col("e")])
        rates.append(out[col("e_dot")])
    offsets, p0 = np.array(offsets), x0 - xd0
    assert offsets[0] == p0 and abs(errors[0]) < 1e-15
    s = np.arange(400) * T / 0.4
    np.testing.assert_allclose(offsets[:400], p0 * (1 - 10 * s**3 + 15 * s**4 - 6 * s**5),
                               rtol=1e-12, atol=1e-12)
    assert np.all(offsets[400:] == 0.0)
    # the law's reference velocity is xd' plus the offset's derivative (the axis is at rest)
    t = np.arange(400) * T
    np.testing.assert_allclose(rates[:400], reference(t)[1] - p0 * 30 * s**2 * (1 - s)**2 / 0.4,
                               rtol=1e-12, atol=1e-12)
    # smooth at both ends: the steps between samples shrink to nothing there
    steps = np.abs(np.diff(offsets))
    assert steps[0] < 1e-6 and steps[398] < 1e-6
    assert steps.max() < 1.001 * 1.875 * abs(p0) / 0.4 * T       # h' peaks at 15/8


@pytest.mark.parametrize("case", ["pid", "case3"])
def test_a_law_restarted_metres_from_the_reference_joins_it_within_its_faults(case):
    """From 3 m off, the join slows to engage.speed instead of asking 70 m/s^2 in 0.5 s.

    The PID-type law (no mass term) followed such a join more than its 10 cm behind, and its
    following-error fault tripped, as a restarted controller's did on a coasted axis. The join
    lasts 15/8 |p0| / engage.speed, its speed stays within engage.speed, and from up to
    engage.speed x engage.duration / (15/8) off it is today's join, bit for bit.
    """
    plant, config, regressor = shipped(case)
    speed = P.defaults(P.CONTROLLER)["engage.speed"]
    assert config.engage_speed == speed > 0
    nominal = rms(simulate(plant, config, regressor, Sinusoid(), 3.0))[0]
    far = simulate(plant, config, regressor, Sinusoid(offset=3.0), 6.0)
    assert not far.diverged[0]
    assert np.all(far.outputs[:, 0, col("fault")] == 0.0)
    assert rms(far)[0] < 3 * nominal
    # after engage.duration only the position's join is left (the velocity's keeps its 0.5 s)
    offset = far.outputs[int(config.engage / T) + 1:, 0, col("engage_offset")]
    assert np.abs(np.diff(offset)).max() <= 1.001 * speed * T
    joined = int(round(1.875 * 3.0 / speed / T)) - int(config.engage / T) - 1
    assert offset[joined - 10] != 0.0 and np.all(offset[joined + 1:] == 0.0)
    near = 0.99 * speed * config.engage / 1.875
    bounded = simulate(plant, config, regressor, Sinusoid(offset=near), 1.0)
    unbounded = simulate(plant, replace(config, engage_speed=0.0), regressor,
                         Sinusoid(offset=near), 1.0)
    np.testing.assert_array_equal(bounded.outputs, unbounded.outputs)


def test_section_4_s_start_is_the_same_run_with_position_engagement_or_without():
    """Without engage.velocity (the paper's study sets it off) section 4 runs as the paper's."""
    plant, config, regressor = shipped("case3", **{"engage.velocity": False})
    engaged = simulate(plant, config, regressor, Sinusoid(), 2.0)
    plain = simulate(plant, replace(config, engage=0.0), regressor, Sinusoid(), 2.0)
    np.testing.assert_array_equal(engaged.outputs, plain.outputs)
    np.testing.assert_array_equal(engaged.theta, plain.theta)


def test_engaging_the_velocity_starts_at_r_zero_and_joins_without_a_step():
    """From rest at 0.1 m under a reference moving at pi m/s: e, e' and r start at 0.

    The blend's velocity is w0 g'(s) on top of xd' and its position w0 D g(s), g = s - 6 s^3
    + 8 s^4 - 3 s^5; after D the law's reference is xd itself.
    """
    duration = 0.4
    config = ControllerConfig(k1=80.0, gamma=10.0, engage=duration, engage_velocity=True)
    law = AdaptiveController(config, Regressor.named("case3"))
    reference, x0 = Sinusoid(), 0.1
    xd0, vd0, _ = reference(0.0)
    rows = np.array([law.update(x0, 0.0, *reference(k * T), T)[0] for k in range(600)])
    assert abs(rows[0, col("e")]) < 1e-15 and abs(rows[0, col("e_dot")]) < 1e-15
    assert abs(rows[0, col("r")]) < 1e-15
    s = np.arange(400) * T / duration
    p0, w0 = x0 - xd0, 0.0 - vd0
    g = s - 6 * s**3 + 8 * s**4 - 3 * s**5
    np.testing.assert_allclose(rows[:400, col("engage_offset")],
                               p0 * (1 - 10 * s**3 + 15 * s**4 - 6 * s**5) + w0 * duration * g,
                               rtol=1e-12, atol=1e-12)
    assert np.all(rows[400:, col("engage_offset")] == 0.0)
    steps = np.abs(np.diff(rows[:, col("engage_offset")]))
    assert steps[398] < 1e-6 and steps[399] < 1e-6          # g, g' and g'' end at 0


def test_the_join_keeps_true_time_through_uneven_samples_and_a_gap_integrated_over_less():
    """Samples at 1, 0.5 and 2 ms, then after 39 ms integrated over 10 ms (the nodes' cap).

    With ``elapse`` by each gap less what the sample before was given, the join is where true
    time puts it, as the reference is: in one wall-clock run its clock fell 29 ms behind over
    such a gap, 9 cm of a reference at pi m/s, and the law faulted.
    """
    duration = 0.4
    config = ControllerConfig(k1=80.0, gamma=10.0, engage=duration, engage_velocity=True)
    law = AdaptiveController(config, Regressor.named("case3"))
    reference, x0 = Sinusoid(), 0.1
    xd0, vd0, _ = reference(0.0)
    times = np.cumsum([0.0, 1e-3, 0.5e-3, 2e-3, 39e-3, 1e-3])
    given, offsets = T, []
    for k, t in enumerate(times):
        if k:
            law.elapse(t - times[k - 1] - given)
            given = min(t - times[k - 1], 10 * T)
        offsets.append(law.update(x0, 0.0, *reference(t), given)[0, col("engage_offset")])
    s = times / duration
    p0, w0 = x0 - xd0, 0.0 - vd0
    g = s - 6 * s**3 + 8 * s**4 - 3 * s**5
    np.testing.assert_allclose(offsets, p0 * (1 - 10 * s**3 + 15 * s**4 - 6 * s**5)
                               + w0 * duration * g, rtol=1e-12, atol=1e-12)


def test_section_4_s_start_engaged_in_velocity_commands_far_less_and_tracks_as_well():
    """The velocity error of pi m/s is what drives case 3's first commands to 1 kN."""
    plant, config, regressor = shipped("case3", **load_study()[1][0].controller_changes)
    paper = simulate(plant, config, regressor, Sinusoid(), 3.0)
    engaged = simulate(plant, replace(config, engage_velocity=True), regressor, Sinusoid(), 3.0)
    assert np.abs(paper.u).max() > 500.0 and np.abs(engaged.u).max() < 100.0
    assert rms(engaged)[0] < 1.5 * rms(paper)[0]


def paused_run(case: str, engage_on_resume: bool, pause: float = 3.0):
    """Run 2 s of tracking, ``pause`` s with no command, then the law again, with its estimates.

    The axis coasts to rest while the reference goes on. Returns the e of every sample after the
    resume, and the time of each.
    """
    plant_config, config, regressor = shipped(case)
    plant, law = ServoPlant(plant_config), AdaptiveController(config, regressor)
    reference, errors = Sinusoid(), []
    resume = round((2.0 + pause) / T)
    for k in range(resume + round(3.0 / T)):
        t = k * T
        if 2.0 / T <= k < resume:
            plant.step(0.0, T, t)
            continue
        if k == resume and engage_on_resume:
            law.engage()
        x, v = plant.measure()
        out = law.update(x, v, *reference(t), T)[0]
        if k >= resume:
            errors.append(out[col("e")])
        if not np.isfinite(out[col("u")]) or abs(out[col("e")]) > 10:
            return np.array(errors), False
        plant.step(out[col("u")], T, t)
    return np.array(errors), True


@pytest.mark.parametrize("case", ["case3", "case4"])
def test_after_a_pause_the_resumed_law_converges_within_two_seconds(case):
    """Check that the resumed law converges within two seconds of the pause's end.

    The axis coasts to rest, metres from where the reference has gone meanwhile (the node test
    pauses for 10 s; here 3 s do the same at less cost without numba).
    """
    plant, config, regressor = shipped(case)
    nominal = rms(simulate(plant, config, regressor, Sinusoid(), 5.0))[0]
    errors, bounded = paused_run(case, engage_on_resume=True)
    assert bounded and np.sqrt(np.mean(errors[2000:] ** 2)) < 3 * nominal
    errors, bounded = paused_run(case, engage_on_resume=False)     # what the node did before
    assert not bounded or np.sqrt(np.mean(errors[2000:] ** 2)) > 1e3 * nominal


def test_the_normalized_step_changes_u_by_less_than_r_for_any_regressor():
    config = ControllerConfig(k1=0.0, gamma=[10.0, 5.0, 1.0, 100.0], adaptation="normalized",
                              mass_min=1e-9)
    rng = np.random.default_rng(7)
    for scale in (1e-2, 1.0, 1e2, 1e4):
        law = AdaptiveController(config, Regressor.named("case3"))
        x, v, xd, vd, ad = rng.normal(size=5) * scale
        before = law.update(x, v, xd, vd, ad, T)[0]     # sets theta^ off 0, then one more step
        theta = law.theta[0].copy()
        out = law.update(x, v, xd, vd, ad, T)[0]
        phi = np.concatenate(([out[col("xr_ddot")]], [np.sign(v), v, abs(v) * v]))
        change = phi @ (law.theta[0] - theta)
        assert abs(change) < abs(out[col("r")]), (scale, change, out[col("r")], before)


def test_the_normalized_step_asks_for_a_floor_under_the_mass_estimate():
    with pytest.raises(ValueError, match="mass_min > 0 with the normalized step"):
        ControllerConfig(gamma=10.0, adaptation="normalized")
    with pytest.raises(ValueError, match="mass_min > 0 with the normalized step"):
        P.controller({"regressor": "case3", "gamma": [10.0], "adaptation": "normalized"})


def test_on_the_limit_neither_the_integral_nor_the_estimates_wind_up():
    """Check that on the limit the integral and the estimates stand still.

    A 0.5 m move in 0.3 s asks for 32 N; the limit is 10 N. Without the freeze the integral term
    reached 1.6 kN and m^ 920 kg, and the axis was 0.15 m off 1.7 s after the move; frozen,
    both stay small and the axis settles.
    """
    config = ControllerConfig(k1=80.0, gamma=10.0, ki=200.0, u_max=10.0)
    run = simulate(PlantConfig(), config, Regressor.named("case3"), Quintic(0.0, 0.5, 0.0, 0.3),
                   2.0)
    u, r, theta = run.u[:, 0], run.r[:, 0], run.theta[:, 0]
    assert np.abs(u).max() == 10.0
    # the freeze itself: the sample after one on the limit, r pushing further, moves nothing
    held = (np.abs(u[:-1]) == 10.0) & (u[:-1] * r[1:] > 0)
    assert held.sum() > 50
    np.testing.assert_array_equal(theta[1:][held], theta[:-1][held])
    np.testing.assert_array_equal(run.u_integral[1:, 0][held], run.u_integral[:-1, 0][held])
    assert np.abs(run.u_integral[:, 0]).max() < 10.0 and theta[:, 0].max() < 2.0
    assert abs(run.e[-1, 0]) < 1e-3


def test_the_region_of_attraction_of_a_law_from_its_grid():
    """Check the region of attraction on a law's grid.

    Engaged, case 3 at 1 kHz converges from every position error; not engaged, only from small
    ones; the paper's RBF gains at 1 kHz from none, not engaged. Engaged in velocity too, its
    start has no x''r = lambda e' of 157 m/s^2 to wind m^ up on, and it converges.
    """
    dx, dv = np.array([0.0, 0.05, 0.5, 1.0]), np.array([0.0, 1.0])
    engaged = region.measure(region.Setting("case3", 1000.0, True, "gradient"), dx, dv, 3.0)
    assert engaged["largest_position_error"] == 1.0 and engaged["converged_share"] == 1.0
    plain = region.measure(region.Setting("case3", 1000.0, False, "gradient"), dx, dv, 3.0)
    assert plain["largest_position_error"] == 0.05
    nn = region.measure(region.Setting("nn", 1000.0, False, "gradient"), dx[:2], dv[:1], 1.0)
    assert nn["largest_position_error"] is None and nn["converged_share"] == 0.0
    nn_engaged = region.measure(region.Setting("nn", 1000.0, True, "gradient"), dx[:2], dv[:1],
                                1.0)
    assert nn_engaged["largest_position_error"] == 0.05
    assert region.largest([True, True, False, True], [0.0, 0.1, 0.2, 0.3]) == 0.1
    text = region.format_table([engaged, plain, nn])
    assert "case3" in text and "none" in text


def test_the_region_settings_vary_the_step_only_where_a_law_adapts():
    chosen = region.settings(("pid", "case3", "lugre_observer"), (1000.0,))
    assert {(s.law, s.adaptation) for s in chosen} == {
        ("pid", "gradient"), ("case3", "gradient"), ("case3", "normalized"),
        ("lugre_observer", "gradient")}
    assert len(chosen) == 8        # and each with engagement and without


def test_study_region_writes_the_table_and_the_figure(tmp_path, capsys):
    from friction_servo_ros.commands.study import main
    assert main(["--region", "--cases", "case3", "nn", "--rate", "1000", "--duration", "2",
                 "--grid", "2", "2", "--output", str(tmp_path), "--json"]) == 0
    printed = __import__("json").loads(capsys.readouterr().out)
    records, margins = printed["region"], printed["delay_margin"]
    assert len(records) == 8 and {r["law"] for r in records} == {"case3", "nn"}
    assert len(margins) == 8 and all(r["delay"] == 0.0 for r in records)
    report = (tmp_path / "region.md").read_text()
    assert "`study --region --rate 1000 --cases case3 nn --grid 2 2`" in report
    assert "| nn | 1000 Hz | no | gradient | 0 ms | none | none | 0% | diverged |" in report
    assert "## The delay margin" in report and "| nn | 1000 Hz | no | gradient | none |" in report
    for name in ("region.png", "delay.png"):
        assert (tmp_path / "figures" / name).stat().st_size > 10_000
    assert main(["--region", "--cases", "nosuch", "--output", str(tmp_path)]) == 2
    assert "nosuch.yaml" in capsys.readouterr().err
