"""The sampled core against the continuous-time loop (scipy LSODA) for every section-4 case."""
import numpy as np
import pytest

from friction_servo_ros import parameters
from friction_servo_ros.core.closed_loop import simulate
from friction_servo_ros.core.metrics import run_metrics, tracking_metrics
from friction_servo_ros.study import load_study
from oracle import oracle_run

DURATION, CASES = load_study()
RUNS = [(case, k1) for case in CASES for k1 in case.runs()]


def setup(case, k1):
    values = case.node_parameters()
    control, regressor = parameters.controller({**values["controller"], **({"k1": k1} if k1 else {})})
    rate = values["controller"].get("rate", parameters.defaults(parameters.CONTROLLER)["rate"])
    return (parameters.plant_config(values["plant"]), control, regressor,
            parameters.trajectory(values["trajectory"]), rate)


def gap(core, oracle):
    """Largest relative difference of the two RMS figures."""
    return max(abs(core[k] - oracle[k]) / oracle[k] for k in ("rms_e", "rms_e_last1s"))


@pytest.mark.parametrize("case,k1", RUNS, ids=[f"{c.case}-{k or ''}" for c, k in RUNS])
def test_core_agrees_with_the_continuous_loop_and_converges_with_rate(case, k1):
    plant, control, regressor, reference, rate = setup(case, k1)
    t, e, u, _ = oracle_run(plant, control, regressor, reference, DURATION, sample_rate=1000.0)
    oracle = tracking_metrics(t, e, u, np.zeros((t.size, 0)))
    at_default = run_metrics(simulate(plant, control, regressor, reference, DURATION, rate))
    faster = run_metrics(simulate(plant, control, regressor, reference, DURATION, 4 * rate))
    assert not at_default["diverged"]
    assert gap(at_default, oracle) < 0.20, (at_default, oracle)
    # Closer at four times the rate; a gap already below 1 % may only stay below it.
    assert gap(faster, oracle) < max(gap(at_default, oracle), 0.01), (faster, at_default, oracle)


def test_the_paper_rbf_gains_diverge_at_1khz_which_is_why_nn_runs_faster():
    nn = next(c for c in CASES if c.case == "nn")
    plant, control, regressor, reference, rate = setup(nn, None)
    assert rate > 1000.0
    assert simulate(plant, control, regressor, reference, 0.05, 1000.0).diverged[0]
    assert not simulate(plant, control, regressor, reference, 0.05, rate).diverged[0]
