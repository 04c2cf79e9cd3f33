# SPDX-License-Identifier: Apache-2.0
"""Friction identification from the sampled signals alone, on plants whose truth is known."""
import numpy as np
import pytest

from friction_servo_ros import identify as I
from friction_servo_ros import parameters as P
from friction_servo_ros.core import identification as ID
from friction_servo_ros.core.force_profile import ForceProfile, ProfileBuilder
from friction_servo_ros.core.friction import friction_curve
from friction_servo_ros.core.plant import ServoPlant

NOISE = {"noise.position_std": 1e-6, "noise.velocity_std": 1e-4, "noise.seed": 3}
STATIC = ("fc", "fs", "vs", "fv")


def relative_errors(plant: dict, mass=None, result=None):
    """Return the identification of ``plant`` (or ``result``, its own) and its errors."""
    result = result or I.identify_offline(plant, mass)[0]
    found, true = result.parameters(), I.truth(plant)
    # relative errors; absolute for a parameter that is zero (two_breaks' v10)
    return result, {k: abs(v - true[k]) / (abs(true[k]) or 1.0) for k, v in found.items()
                    if not isinstance(v, str)}


@pytest.mark.parametrize("plant,static_bound,dynamic_bound", [
    ({}, 0.02, 0.10),               # the targets, noise-free
    (NOISE, 0.10, 0.30),            # and with 1e-6 m, 1e-4 m/s of noise
], ids=["noise-free", "noisy"])
def test_the_default_lugre_axis_is_identified_within_the_targets(
    plant, static_bound, dynamic_bound, nominal_identification
):
    result, errors = relative_errors(plant, result=None if plant else nominal_identification[0])
    assert result.model == "lugre"
    assert result.ranking[0].model == "gaussian"     # LuGre's steady state is the Gaussian map
    assert max(errors[f"friction.{k}"] for k in STATIC) < static_bound, errors
    assert max(errors["friction.sigma0"], errors["friction.sigma1"]) < dynamic_bound, errors
    assert errors["mass"] < 0.01
    assert 0.95 * 1.5 < result.presliding.breakaway <= 1.5 * I.ID.RAMP_TOP


def test_each_settled_plateau_measures_the_steady_friction_at_its_velocity(
    nominal_identification
):
    result, _ = nominal_identification
    true = P.plant_config({}).friction
    for p in result.plateaus:
        steady = friction_curve("lugre", p.velocity, true)
        assert p.force == pytest.approx(steady, rel=2e-4), p


def test_pre_sliding_is_read_with_the_gaussian_rest_level_whichever_map_ranks_first(
    nominal_identification
):
    """LuGre's steady state is the Gaussian map, so its fs is the rest level of the ramp.

    On soft bristles BIC once ranked two_breaks first, whose rest level is about fC; the ramp
    read with it gave sigma0 24 % high. Here a Coulomb map at the Gaussian's fC ranks first.
    """
    nominal, (static, dynamic) = nominal_identification
    gaussian = nominal.lugre_source
    coulomb = ID.StaticFit("coulomb", {"fc": gaussian.values["fc"]}, {"fc": 0.0}, 0.0, 0.0, 0.0,
                           len(nominal.plateaus))
    ranked = ID.Identification(nominal.mass, True, nominal.plateaus, [coulomb, gaussian])
    result = ID.add_dynamic(ranked, static, dynamic)
    assert result.parameters()["friction.sigma0"] == nominal.parameters()["friction.sigma0"]
    assert result.presliding.level == ID.rest_level(gaussian)


@pytest.mark.parametrize(
    "plant",
    [
        {"friction.model": "tustin"},
        {"friction.model": "exponential", "friction.beta": 1.5},
        {
            "friction.model": "two_breaks",
            "friction.fs2": 0.3,
            "friction.vs2": 0.05,
            "friction.v20": 0.1,
        },
        {**NOISE, "friction.model": "tustin"},
    ],
    ids=["tustin", "exponential", "two_breaks", "tustin-noisy"],
)
def test_on_a_static_model_the_ranking_names_the_true_model_first(plant):
    result, errors = relative_errors(plant)
    assert result.ranking[0].model == plant["friction.model"]
    assert result.model == plant["friction.model"]      # and no pre-sliding: not LuGre
    assert result.presliding.sigma0 is None and result.ring is None
    assert max(errors.values()) < 0.02, errors


def test_a_given_mass_is_used_and_the_fits_do_not_weigh_the_axis():
    result, _ = relative_errors({"mass": 2.0}, mass=2.0)
    assert result.mass == 2.0 and result.mass_given


def test_identified_parameters_are_a_params_file_for_the_plant_and_the_model_based_laws(tmp_path):
    result, _ = I.identify_offline({"friction.fc": 1.2, "mass": 1.5})
    path = I.write_identified(tmp_path / I.IDENTIFIED, result, "a test")
    values = P.load_params_file(path)
    assert values["plant"]["friction.model"] == "lugre"
    assert values["plant"]["friction.fc"] == pytest.approx(1.2, rel=0.01)
    assert values["controller"]["mass"] == pytest.approx(1.5, rel=0.01)
    P.validate(P.PLANT, values["plant"])
    P.validate(P.CONTROLLER, values["controller"])
    config, _ = P.controller({**values["controller"], "law": "lugre_observer"})
    assert config.compensation.friction.sigma0 == values["controller"]["friction.sigma0"]


def test_a_closed_loop_run_is_not_mistaken_for_either_experiment():
    values, duration = I.static_experiment({})
    sine = I.run_static_offline({**values, "trajectory": {}}, 3.0)   # the paper's sinusoid
    with pytest.raises(ValueError, match="plateaus"):
        ID.identify_static(sine)
    with pytest.raises(ValueError, match="no force ramp"):
        ID.fit_presliding(sine, 1.5, 1e-3)


def test_signals_with_nan_or_unordered_stamps_are_refused():
    t = np.arange(20) * 1e-3
    with pytest.raises(ValueError, match="NaN"):
        ID.Signals(t, np.where(t > 0.01, np.nan, 0.0), t, t)
    with pytest.raises(ValueError, match="increase"):
        ID.Signals(t[::-1], t, t, t)


def test_a_force_profile_ramps_steps_and_holds():
    profile = ProfileBuilder().hold(0.1).ramp_to(2.0, 1.0).step_to(-1.0).hold(0.5).build()
    assert profile(np.array([0.0, 0.05, 0.6, 1.1, 1.3, 9.0])).tolist() == [0.0, 0.0, 1.0, -1.0,
                                                                           -1.0, -1.0]
    assert profile(1.0999999) == pytest.approx(2.0, rel=1e-6)
    for times, forces, message in (
        ((0.0, 1.0), (0.0,), "as many"),
        ((0.0, 0.5, 0.2), (0, 1, 2), "never"),
        ((0.0, 1.0, 1.0, 1.0), (0, 1, 2, 3), "at most twice"),
        ((0.0, 1.0), (0.0, float("nan")), "finite"),
    ):
        with pytest.raises(ValueError, match=message):
            ForceProfile(times, forces)


def test_the_dynamic_profile_is_scaled_by_the_rest_level_and_ends_at_rest():
    profile = ID.dynamic_profile(2.0)
    forces = np.array(profile.forces)
    assert forces.max() == pytest.approx(ID.PULSE_LEVEL * 2.0)
    assert profile.forces[-1] == 0.0
    small = forces[(forces != 0) & (np.abs(forces) < 2.0 / 2)]      # below half the rest level
    step = round(ID.STEP_LEVEL * 2.0, 12)
    assert set(np.round(small, 12)) == {step, -step} and small.size == 4 * ID.STEP_REPEATS


def test_lugre_s_step_responses_are_the_plant_s():
    """Check that the ring model the fit uses is the simulated axis's response.

    Hysteresis and all: at 0.02 G, and at ten times that, near the experiment's 0.25 G, where
    the bristles bend further.
    """
    mass, sigma0, zeta = 0.7, 2.0e5, 0.1
    values = {"mass": mass, "friction.sigma0": sigma0, "friction.fv": 0.4,
              "friction.sigma1": 2 * zeta * np.sqrt(sigma0 * mass) - 0.4}
    config = P.plant_config(values)
    c = config.friction
    forces = np.array([0.02, -0.2]) * c.fs
    p = (0.5 * np.log(sigma0 / mass), zeta, -np.log(sigma0))
    x, v = ID.lugre_responses(np.repeat(forces[:, None], 60, axis=1), 1e-3, p,
                              {"fc": c.fc, "fs": c.fs, "vs": c.vs, "fv": c.fv})
    for row, force in enumerate(forces):
        plant, states = ServoPlant(config), []
        for _ in range(61):
            states.append((plant.x[0], plant.v[0]))
            plant.step(force, 1e-3)
        states = np.array(states)
        scale = np.max(np.abs(states), axis=0)
        # within the plant's own integration error: TR-BDF2 at 1e-4 s against Runge-Kutta 4
        np.testing.assert_allclose(x[row], states[:, 0], atol=1e-3 * scale[0])
        np.testing.assert_allclose(v[row], states[:, 1], atol=1e-3 * scale[1])


def test_the_ring_fit_recovers_an_exact_second_order_axis_and_sigma1_leaves_out_sigma2():
    """Simulate m x'' + (sigma1 + sigma2) x' + sigma0 x = u under small steps.

    Sampled with a zero-order hold by scipy.signal: the fit must return its decay rate, and
    sigma1 what is not sigma2.
    """
    from scipy import signal
    m, sigma0, damping, fv, period = 1.3, 8e4, 180.0, 50.0, 1e-3
    system = signal.cont2discrete((np.array([[0.0, 1.0], [-sigma0 / m, -damping / m]]),
                                   np.array([[0.0], [1 / m]]), np.eye(2), np.zeros((2, 1))),
                                  period, method="zoh")
    profile = ProfileBuilder().hold(0.05)
    for _ in range(5):
        for sign in (1.0, -1.0):
            # held until this slower ring has died out: the fit starts each step from rest
            profile.step_to(sign * 0.1).hold(0.2).step_to(0.0).hold(0.2)
    t = np.arange(int(round(profile.build().end / period))) * period
    u = profile.build()(t)
    _, _, state = signal.dlsim(system, u, t)
    ring = ID.fit_bristle_ring(ID.Signals(t, state[:, 0], state[:, 1], u), level=1.0)
    assert ring.steps == 10
    assert 2 * m * ring.decay_rate == pytest.approx(damping, rel=1e-6)
    assert m * ring.omega ** 2 == pytest.approx(sigma0, rel=1e-6)
    static = ID.StaticFit("gaussian", {"fc": 1.0, "fs": 1.5, "vs": 1e-3, "fv": fv}, {}, 0.0, 0.0,
                          0.0, 1)
    result = ID.Identification(
        m, True, [], [static], ID.Presliding(sigma0, 0.0, 1.5, (0, 1), 1.5), ring
    )
    assert result.sigma1 == pytest.approx(damping - fv, rel=1e-6)
