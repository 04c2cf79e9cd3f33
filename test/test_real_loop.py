# SPDX-License-Identifier: Apache-2.0
"""What a real loop has and lockstep did not, in the core: a delay, a limit and a drive's faults.

The command delay (command_hold.py) against the plant stepped by hand, the laws' delay margin
from section 4's start, and the safety of every sample (controller.py): no command beyond
u_max, a following-error fault, a fault on a command pinned at its limit, one on a command that
is not finite; each commands 0 from its sample on, until ``reset``.
"""
from dataclasses import replace

import numpy as np
import pytest

from friction_servo_ros import parameters as P
from friction_servo_ros import region
from friction_servo_ros.core import metrics
from friction_servo_ros.core.closed_loop import simulate
from friction_servo_ros.core.command_hold import CommandDelay, DelayLine
from friction_servo_ros.core.controller import (
    FAULTS,
    OUTPUTS,
    AdaptiveController,
    ControllerConfig,
)
from friction_servo_ros.core.plant import PlantConfig, ServoPlant
from friction_servo_ros.core.regressors import Regressor
from friction_servo_ros.core.trajectory import Sinusoid
from friction_servo_ros.resources import config_file
from friction_servo_ros.study import load_study

T = 1e-3
PAPER = load_study()[1][0].controller_changes     # section 4's law: no limit, no velocity engage


def shipped(case: str, **changes):
    """(plant, controller config, regressor) of config/<case>.yaml, with changes by node."""
    values = P.load_params_file(config_file(f"{case}.yaml"))
    config, regressor = P.controller({**values.get("controller", {}),
                                      **changes.get("controller", {})})
    plant = P.plant_config({**values.get("plant", {}), **changes.get("plant", {})})
    return plant, config, regressor


def fault_name(code: float) -> str:
    return FAULTS[int(code) - 1]


def last_second_rms(run) -> float:
    return metrics.last_second_rms(run.t, run.e[:, 0])


# --- the delay ---------------------------------------------------------------------------------

def test_a_delay_is_counted_in_whole_periods_and_a_switch_on_the_sub_step_grid():
    assert CommandDelay.of(0.0, 1_000_000, 10) == (0, 0.0)
    assert CommandDelay.of(1e-3, 1_000_000, 10) == (1, 0.0)
    assert CommandDelay.of(2.5e-3, 1_000_000, 10) == (2, 5.0)
    periods, switch = CommandDelay.of(0.37e-3, 1_000_000, 10)
    assert periods == 0 and switch == pytest.approx(3.7, abs=1e-12)
    for bad in (-1e-3, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="command_delay"):
            CommandDelay.of(bad, 1_000_000, 10)
    with pytest.raises(ValueError, match="command_delay"):
        PlantConfig(command_delay=-1e-3)


def test_the_delay_line_gives_the_commands_of_n_and_n_plus_one_samples_ago():
    line = DelayLine(CommandDelay(2, 0.0), 0.0)
    pairs = [line.send(float(k + 1)) for k in range(5)]
    assert pairs == [(0.0, 0.0), (0.0, 0.0), (0.0, 1.0), (1.0, 2.0), (2.0, 3.0)]


@pytest.mark.parametrize("delay,pieces", [(2e-3, (0.0, 1.0)), (2.5e-3, (0.5, 0.5))])
def test_the_loop_s_plant_takes_each_command_a_delay_after_its_sample(delay, pieces):
    """Replay a delayed run's commands into a plant stepped by hand: the same motion, bit for bit.

    Over period k the command of sample k - n - 1 acts for the switch's share of the period and
    that of sample k - n for the rest (n whole periods); before the first sample, 0.
    """
    plant, config, regressor = shipped("case3", plant={"command_delay": delay})
    run = simulate(plant, config, regressor, Sinusoid(), 0.5)
    u = run.u[:, 0]
    axis = ServoPlant(replace(plant, command_delay=0.0))
    n = int(delay // T + 1e-9)
    first, second = pieces
    x = []
    for k, t in enumerate(run.t):
        x.append(axis.x[0])
        earlier, now = (u[j] if j >= 0 else 0.0 for j in (k - n - 1, k - n))
        if first:
            axis.step(earlier, first * T, t)
        axis.step(now, second * T, t + first * T)
    np.testing.assert_array_equal(np.array(x), run.x[:, 0])
    undelayed = simulate(replace(plant, command_delay=0.0), config, regressor, Sinusoid(), 0.5)
    assert not np.array_equal(undelayed.x, run.x)


@pytest.mark.slow     # tens of seconds without numba
def test_a_delay_off_the_sub_step_grid_splits_the_sub_step_it_falls_in():
    """A switch 3.7 sub-steps in is neither 3 nor 4; a finer plant agrees with it, not those."""
    plant, config, regressor = shipped("case3")

    def position(delay, **change):
        return simulate(replace(plant, command_delay=delay, **change), config, regressor,
                        Sinusoid(), 0.3).x[:, 0]
    exact = position(0.37e-3)
    fine = position(0.37e-3, max_substep=1e-6)
    for rounded in (0.3e-3, 0.4e-3):
        assert np.abs(exact - fine).max() < 0.05 * np.abs(position(rounded) - fine).max()


@pytest.mark.slow     # 80 s of sim time: tens of seconds without numba
@pytest.mark.parametrize("case", ["case1", "case2", "case3", "case4"])
def test_the_paper_cases_engaged_converge_with_a_delay_of_two_periods(case):
    """The issue's target: from section 4's start at 1 kHz, shipped (engaged), delay 0 to 2 T."""
    plant, config, regressor = shipped(case)
    nominal = simulate(plant, config, regressor, Sinusoid(), 5.0)
    assert not nominal.diverged[0]
    for delay in (1e-3, 1.5e-3, 2e-3):
        run = simulate(replace(plant, command_delay=delay), config, regressor, Sinusoid(), 5.0)
        assert not run.diverged[0], (case, delay)
        assert last_second_rms(run) < 3 * last_second_rms(nominal), (case, delay)
        assert np.abs(run.u).max() <= config.u_max


@pytest.mark.slow     # tens of seconds without numba
def test_the_delay_margin_of_case_3_is_larger_engaged_than_from_the_paper_s_start():
    """Engaging the velocity is what takes case 3 past one period of delay at 1 kHz."""
    steps = np.arange(0, 3.01, 0.5)
    engaged = region.delay_margin(region.Setting("case3", 1000.0, True, "gradient"), steps, 3.0)
    plain = region.delay_margin(region.Setting("case3", 1000.0, False, "gradient"), steps, 3.0)
    assert engaged["largest_delay_periods"] == 3.0 == engaged["largest_bounded_delay_periods"]
    assert plain["largest_delay_periods"] == 1.0 == plain["largest_bounded_delay_periods"]
    assert engaged["largest_delay"] == pytest.approx(3e-3)
    text = region.format_margins([engaged, plain])
    assert "3 ms (3+ T)" in text and "1 ms (1 T)" in text


# Where a law that faulted behind 10 ms can be brought back (test_nodes_live resets it there):
# at case 3's own gains that delay is past its margin, from any state.
RECOVERY_STARTS = [(0.0, 0.0), (0.3, 0.5), (-0.4, -1.0), (0.5, 1.5), (0.1, -2.0)]


def test_behind_10_ms_case_3_recovers_from_any_state_at_lambda_5_and_not_at_its_own():
    plant, config, regressor = shipped("case3", plant={"command_delay": 0.01})
    gentle = replace(config, lambda_=5.0)
    for start in RECOVERY_STARTS:
        assert simulate(plant, config, regressor, Sinusoid(), 6.0, initial=start).diverged[0]
        run = simulate(plant, gentle, regressor, Sinusoid(), 6.0, initial=start)
        assert not run.diverged[0] and not run.fault.any(), start
        assert last_second_rms(run) < 1e-3, start


# --- the safety of every sample ----------------------------------------------------------------

def test_no_command_beyond_u_max_leaves_a_loop_that_is_unstable():
    """A gain of 500 N s/m behind 10 ms of delay: unlimited, the command reaches 1e300 N.

    Limited to 100 N, the loop chatters from limit to limit, never beyond it, until the
    saturation fault (time on the limit less the time off it) stops it; then it commands 0.
    """
    plant, config, regressor = shipped("case3", plant={"command_delay": 10e-3},
                                       controller={**PAPER, "k1": 500.0, "u_max": 100.0,
                                                   "following_error_limit": 0.0})
    run = simulate(plant, config, regressor, Sinusoid(), 2.0)
    u, fault = run.u[:, 0], run.fault[:, 0]
    assert np.abs(u).max() == 100.0 and run.diverged[0]
    first = np.flatnonzero(fault)[0]
    assert fault_name(fault[first]) == "saturation"
    assert np.all(u[first:] == 0.0) and np.all(fault[first:] == fault[first])
    on_limit = np.abs(u[:first]) == 100.0
    assert not on_limit.all()                      # it left the limit now and then
    # but stood on it (the faulting sample too) 0.25 s more than off it
    assert (on_limit.sum() + 1) - (first - on_limit.sum()) >= round(0.25 / T)
    unlimited = simulate(plant, replace(config, u_max=0.0, saturation_time=0.0), regressor,
                         Sinusoid(), 2.0)
    assert np.nanmax(np.abs(unlimited.u)) > 1e6 and unlimited.diverged[0]


def test_a_following_error_fault_trips_within_milliseconds_of_a_divergence():
    """The paper's case 3 at two periods of delay diverges: the 5 cm fault stops it at once."""
    plant, config, regressor = shipped("case3", plant={"command_delay": 2e-3}, controller=PAPER)
    run = simulate(plant, replace(config, error_limit=0.05), regressor, Sinusoid(), 2.0)
    e, fault = run.e[:, 0], run.fault[:, 0]
    first = np.flatnonzero(fault)[0]
    assert fault_name(fault[first]) == "following_error"
    assert abs(e[first]) >= 0.05 and np.all(np.abs(e[:first]) < 0.05)
    assert np.all(run.u[first:, 0] == 0.0)
    np.testing.assert_array_equal(run.theta[first:, 0], run.theta[first:first + 1, 0].repeat(
        run.t.size - first, axis=0))
    assert np.isfinite(run.x).all()           # torque off: the axis coasts, nothing overflows
    # without the fault the same run goes on to metres
    free = simulate(plant, replace(config, error_limit=0.0), regressor, Sinusoid(), 2.0)
    assert np.nanmax(np.abs(free.e)) > 1.0


def test_a_command_that_is_not_finite_faults_and_reset_clears_the_fault():
    law = AdaptiveController(ControllerConfig(k1=10.0, gamma=1.0, u_max=5.0),
                             Regressor.named("case1"))
    law.theta[0, 1] = np.nan
    out = law.update(0.0, 0.0, 0.01, 0.0, 0.0, T)[0]
    assert out[OUTPUTS.index("u")] == 0.0 and fault_name(out[OUTPUTS.index("fault")]) == \
        "not_finite"
    again = law.update(0.0, 0.0, 0.01, 0.0, 0.0, T)[0]
    assert again[OUTPUTS.index("u")] == 0.0 and again[OUTPUTS.index("fault")] > 0
    law.engage()                                   # a pause's resume does not clear a fault
    assert law.update(0.0, 0.0, 0.01, 0.0, 0.0, T)[0][OUTPUTS.index("fault")] > 0
    law.reset()
    out = law.update(0.0, 0.0, 0.01, 0.0, 0.0, T)[0]
    assert out[OUTPUTS.index("fault")] == 0.0 and out[OUTPUTS.index("u")] != 0.0
    # an infinite command faults too, though the clamp would have made it +-u_max
    law.theta[0, 1] = np.inf
    out = law.update(0.0, 0.1, 0.01, 0.0, 0.0, T)[0]
    assert out[OUTPUTS.index("u")] == 0.0 and fault_name(out[OUTPUTS.index("fault")]) == \
        "not_finite"


def test_the_wall_clock_refuses_a_law_without_a_limit_and_bad_limits_are_refused():
    with pytest.raises(ValueError, match="u_max = 0 .* on the wall clock"):
        P.controller({"lockstep": False, "u_max": 0.0})
    config, _ = P.controller({"lockstep": False, "u_max": 100.0})
    assert config.u_max == 100.0 and config.saturation_time == P.defaults(P.CONTROLLER)[
        "saturation_timeout"]
    table = {p.name: p for p in P.CONTROLLER + P.PLANT}
    for name, bad in (("u_max", -1.0), ("u_max", float("nan")), ("u_max", float("inf")),
                      ("command_delay", -1e-3), ("command_delay", float("nan"))):
        with pytest.raises(ValueError, match=name):
            table[name].check(bad)
    assert table["command_delay"].read_only
