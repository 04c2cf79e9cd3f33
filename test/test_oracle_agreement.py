# SPDX-License-Identifier: Apache-2.0
"""The sampled core against the continuous-time loop (scipy LSODA) for every section-4 case.

The oracle (test/oracle.py) owns its friction, regressor, reference and law and gets only the
parameter values, so a slip in the package's code shows as a gap here rather than cancelling
out. Compared: e and u by their RMS values, and theta^ sample by sample (the relative RMS of the
difference), each over the whole run and over the last second.
"""
import numpy as np
import pytest

from friction_servo_ros import parameters as P
from friction_servo_ros.core.closed_loop import simulate
from friction_servo_ros.resources import config_file
from friction_servo_ros.study import load_study

from oracle import oracle_run

DURATION, CASES = load_study()


def paper_law(case) -> bool:
    """Tell the paper's gradient step; the normalised one is another discretisation."""
    return case.node_parameters()["controller"].get("adaptation", "gradient") == "gradient"


RUNS = [(case, k1) for case in CASES if paper_law(case) for k1 in case.runs()]
NODES = ("plant", "controller", "trajectory")
AGREEMENT = 0.20        # the sampled law at its default rate, against the continuous one


def full_values(file_values: dict, **controller) -> dict:
    """Every parameter's value per node: the table's defaults, then the file, then overrides."""
    return {n: {**P.defaults(P.TABLES[n]), **file_values.get(n, {}),
                **(controller if n == "controller" else {})} for n in NODES}


def core_run(values: dict, duration: float, rate: float):
    control, regressor = P.controller(values["controller"])
    return simulate(P.plant_config(values["plant"]), control, regressor,
                    P.trajectory(values["trajectory"]), duration, rate)


def rms(a) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


def gaps(run, oracle, every: int = 1) -> dict:
    """Return the relative gaps of e, u (RMS values) and theta^ (sample by sample).

    They are over the run and the last second; ``every`` picks the core's samples at the
    oracle's times.
    """
    e, u, theta = run.e[::every, 0], run.u[::every, 0], run.theta[::every, 0]
    last = oracle.t >= oracle.t[-1] + (oracle.t[1] - oracle.t[0]) - 1.0
    out = {}
    for window, pick in (("run", slice(None)), ("last 1 s", last)):
        out[f"e {window}"] = abs(rms(e[pick]) - rms(oracle.e[pick])) / rms(oracle.e[pick])
        out[f"u {window}"] = abs(rms(u[pick]) - rms(oracle.u[pick])) / rms(oracle.u[pick])
        if theta.shape[1] > 1 or np.any(oracle.theta):
            out[f"theta {window}"] = rms(theta[pick] - oracle.theta[pick]) / rms(
                oracle.theta[pick]
            )
    return out


def compare(values: dict, duration: float, rate: float):
    """(gaps at the default rate, gaps at four times the rate) against the oracle at ``rate``."""
    oracle = oracle_run(values, duration, sample_rate=rate)
    at_default = core_run(values, duration, rate)
    assert not at_default.diverged[0]
    return gaps(at_default, oracle), gaps(core_run(values, duration, 4 * rate), oracle, every=4)


def assert_agrees_and_converges(at_default: dict, faster: dict) -> None:
    assert max(at_default.values()) < AGREEMENT, at_default
    # Closer at four times the rate; a gap already below 1 % may only stay below it.
    worse = {
        k: (at_default[k], faster[k]) for k in faster if faster[k] >= max(at_default[k], 0.01)
    }
    assert not worse, worse


@pytest.mark.parametrize("case,k1", RUNS, ids=[f"{c.case}-{k or ''}" for c, k in RUNS])
def test_core_agrees_with_the_continuous_loop_and_converges_with_rate(case, k1):
    values = full_values(case.node_parameters(), **({"k1": float(k1)} if k1 else {}))
    at_default, faster = compare(values, DURATION, values["controller"]["rate"])
    assert_agrees_and_converges(at_default, faster)
    if values["controller"]["regressor"] != "pid":
        assert {"theta run", "theta last 1 s"} <= set(at_default)


def test_the_paper_rbf_gains_diverge_at_1khz_which_is_why_nn_runs_faster():
    nn = next(c for c in CASES if c.case == "nn")
    values = full_values(nn.node_parameters())
    rate = values["controller"]["rate"]
    assert rate > 1000.0
    assert core_run(values, 0.05, 1000.0).diverged[0]
    assert not core_run(values, 0.05, rate).diverged[0]


def test_the_normalized_step_holds_the_rbf_gains_at_1khz():
    """Check that the normalised step holds the RBF gains at 1 kHz.

    The paper's step diverges there (above); the normalised one stays bounded and tracks. It is
    not compared with the continuous law: its factor 1 / (1 + T phi^T Gamma phi) tends to 1
    only in proportion to T, and at 20 kHz it still divides the start's step by 100.
    """
    normalized = next(c for c in CASES if c.case == "nn_normalized")
    values = full_values(normalized.node_parameters())
    assert values["controller"]["rate"] == 1000.0
    run = core_run(values, DURATION, 1000.0)
    assert not run.diverged[0]
    last = run.t >= DURATION - 1.0
    assert rms(run.e[last, 0]) < 2e-3
    assert run.theta[:, 0, 0].min() >= values["controller"]["mass_min"]


# Features off the section-4 path, each on case 3 (the node tests run the same configurations).
FEATURE_BASE = "case3.yaml"
MODEL_OFF = {"mass": 0.8, "friction.fc": 0.7, "friction.fs": 1.05, "friction.fv": 0.3,
             "friction.sigma0": 2e5}
FEATURES = {
    "ki": {"controller": {"ki": 200.0}},
    "k2": {"controller": {"k2": 2.0, "robust": "tanh"}},
    "sigma": {"controller": {"sigma": 0.5}},
    "u_max": {"controller": {"u_max": 400.0}},       # clips the start's 1026 N
    "disturbance": {"plant": {"disturbance.constant": 0.3, "disturbance.amplitude": 0.5,
                              "disturbance.frequency": 2.0}},
    # starting near x = 0: case 3's sampled mass adaptation does not survive a large initial error
    "sinusoid": {"trajectory": {"sinusoid.amplitude": 0.3, "sinusoid.frequency": 0.8,
                                "sinusoid.offset": 0.06, "sinusoid.phase": -0.2}},
    # finer than the default: a coarser sub-step's own error would not shrink with the rate
    "max_substep": {"plant": {"max_substep": 5e-5}},
    # moving in the last second, so that its error there is not all but zero
    "quintic": {"trajectory": {"profile": "quintic", "quintic.start": -0.1, "quintic.end": 0.3,
                               "quintic.t0": 3.7, "quintic.duration": 1.2}},
    # fC rising by 30 % over the run, as a warming axis's does
    "fc_drift": {"plant": {"drift.fc": 0.06}},
    # The model-based laws (k1 = 80 of case 3) with a model that is off, as after a change of
    # the axis: with the true model the continuous loop's error vanishes, so there is no error
    # for the sampled one to agree with in relative terms.
    "lugre_observer": {"controller": {"law": "lugre_observer", **MODEL_OFF}},
    "static_feedforward": {"controller": {"law": "static_feedforward", **MODEL_OFF}},
}
FEATURE_DURATION = 5.0      # as section 4: the last second is past the adaptation transient


def feature_file_values(feature: str) -> dict:
    """Return the base case's parameter file with the feature's values over it, per node.

    The law runs as the study runs it (config/study.yaml's ``controller``): the paper's.
    """
    values = P.load_params_file(config_file(FEATURE_BASE))
    values["controller"] = {**values["controller"], **CASES[0].controller_changes}
    return {n: {**values.get(n, {}), **FEATURES[feature].get(n, {})} for n in NODES}


@pytest.mark.parametrize("feature", FEATURES)
def test_each_feature_off_the_section_4_path_agrees_with_the_oracle(feature):
    values = full_values(feature_file_values(feature))
    at_default, faster = compare(values, FEATURE_DURATION, values["controller"]["rate"])
    if feature == "u_max":
        # The anti-windup freeze is decided once a sample, in the oracle too (oracle.py): the
        # core at four times the rate decides it more often, and so does not come closer.
        assert max(at_default.values()) < AGREEMENT, at_default
    else:
        assert_agrees_and_converges(at_default, faster)
    # and the feature changes the run: it is not a parameter the core ignores
    base = full_values(feature_file_values("ki"), ki=0.0)
    plain = core_run(base, FEATURE_DURATION, values["controller"]["rate"])
    featured = core_run(values, FEATURE_DURATION, values["controller"]["rate"])
    assert not np.array_equal(plain.e, featured.e)
