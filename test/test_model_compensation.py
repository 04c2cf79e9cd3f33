# SPDX-License-Identifier: Apache-2.0
"""The model-based laws: the static feedforward and the LuGre observer of Canudas de Wit et al."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from friction_servo_ros import parameters as P
from friction_servo_ros.core.closed_loop import sample_times, simulate
from friction_servo_ros.core.controller import OUTPUTS, AdaptiveController, carry_over
from friction_servo_ros.core.friction import FrictionCoefficients, friction_curve
from friction_servo_ros.core.model_compensation import observer_step
from friction_servo_ros.core.plant import PlantConfig, ServoPlant

C = FrictionCoefficients()


@pytest.mark.parametrize("v,r", [(0.0, 0.2), (1e-5, -0.01), (3e-4, 0.05), (0.3, 0.0), (-2.0, 1.0)])
def test_the_observer_step_is_the_exact_solution_over_the_period(v, r):
    ko, period, z0 = 0.7, 1e-3, 3e-6
    g = C.fc + (C.fs - C.fc) * math.exp(-(v / C.vs) ** 2)
    exact = solve_ivp(lambda t, z: v - C.sigma0 * abs(v) * z / g + ko * r, (0, period), [z0],
                      method="Radau", rtol=1e-12, atol=1e-16).y[0, -1]
    z1, z_dot = observer_step(z0, v, r, period, ko, C.as_array())
    assert z1 == pytest.approx(exact, rel=1e-7, abs=1e-15)
    assert z_dot == pytest.approx(v - C.sigma0 * abs(v) * z1 / g + ko * r, rel=1e-9, abs=1e-12)


def test_the_observer_is_stable_where_an_explicit_step_is_not():
    # sliding at 0.3 m/s the observer's rate is sigma0 |v| / g = 3e4 1/s: an explicit Euler step
    # at 1 kHz multiplies the error by 1 - 30 each period
    z, v = 1e-3, 0.3
    for _ in range(100):
        z, _ = observer_step(z, v, 0.0, 1e-3, 0.1, C.as_array())
    assert z == pytest.approx(
        C.fc / C.sigma0, rel=1e-12
    )  # the steady sliding deflection g / sigma0


def model_law(law, **values):
    return P.controller({"law": law, **values})


def test_a_model_based_law_has_the_mass_feedforward_fixed_and_no_adaptation():
    config, regressor = model_law("lugre_observer", mass=1.3, regressor="case3", gamma=[10.0])
    law = AdaptiveController(config, regressor)
    assert law.labels == ("m",)
    for _ in range(50):
        law.update(0.0, 0.1, 0.01, 0.2, 3.0, 1e-3)
    assert law.theta[0].tolist() == [1.3]


def test_the_static_feedforward_is_the_model_s_map_at_the_desired_or_the_measured_velocity():
    values = {"friction.model": "tustin", "friction.fc": 0.8, "friction.fs": 1.4}
    model = FrictionCoefficients(fc=0.8, fs=1.4)
    for velocity, expected in (("desired", 0.2), ("measured", -0.05)):
        # the reference's own xd', not the engaged one, which starts at the measured x'
        law = AdaptiveController(*model_law("static_feedforward", feedforward_velocity=velocity,
                                            **values, **{"engage.velocity": False}))
        out = law.update(0.0, -0.05, 0.0, 0.2, 0.0, 1e-3)[0]
        assert out[OUTPUTS.index("u_friction")] == friction_curve("tustin", expected, model)


@pytest.mark.parametrize("values,message", [
    ({"law": "lugre_observer", "friction.model": "tustin"}, "friction.model must be lugre"),
    ({"law": "static_feedforward", "feedforward_velocity": "planned"}, "feedforward velocity"),
    ({"law": "observer"}, "unknown law"),
])
def test_an_inconsistent_model_based_law_is_refused_with_the_reason(values, message):
    with pytest.raises(ValueError, match=message):
        P.controller(values)


def nominal_observer_loop(z_hat0: float, duration: float = 2.0):
    """Run the nominal plant under the observer law with the true model, the observer off."""
    config, regressor = model_law("lugre_observer", k1=80.0)
    law = AdaptiveController(config, regressor)
    law.observer[:] = z_hat0
    plant = ServoPlant(PlantConfig())
    reference = P.trajectory({})
    t, period = sample_times(duration, 1000.0)
    estimate, truth = [], []
    for tk in t:
        x, v = plant.measure()
        xd, vd, ad = reference(tk)
        out = law.update(x, v, float(xd), float(vd), float(ad), period)[0]
        plant.step(out[OUTPUTS.index("u")], period, tk)
        estimate.append(out[OUTPUTS.index("u_friction")])
        truth.append(plant.friction[0])   # over the period the estimate was made for
    return t, np.array(estimate), np.array(truth)


def test_the_observer_estimate_converges_to_the_true_friction_on_the_nominal_plant():
    t, estimate, truth = nominal_observer_loop(z_hat0=2e-5)    # 2 N of bristle force off
    gap = np.abs(estimate - truth)
    assert gap[0] > 1.0
    last = t >= 1.0
    # Over the last second within 1 % of the friction's RMS in 95 % of the samples; the rest
    # are the reversals, where sigma1 z' spikes the true friction to 4 N for a sample or two
    # and the estimate follows a sample later.
    assert np.percentile(gap[last], 95) < 0.01 * np.sqrt(np.mean(truth[last] ** 2))
    assert np.mean(gap[last] > 0.1) < 0.01


def test_the_offline_loop_runs_the_model_based_laws_as_the_sample_by_sample_controller():
    config, regressor = model_law("lugre_observer", k1=30.0, **{"friction.fc": 1.2})
    run = simulate(PlantConfig(), config, regressor, P.trajectory({}), 0.3)
    law = AdaptiveController(config, regressor)
    plant = ServoPlant(PlantConfig())
    for k, tk in enumerate(run.t):
        x, v = plant.measure()
        out = law.update(x, v, run.xd[k], run.vd[k], run.ad[k], run.t[1])[0]
        plant.step(out[OUTPUTS.index("u")], run.t[1], tk)
        assert out.tolist() == run.outputs[k, 0].tolist()


def test_a_live_switch_to_a_model_based_law_takes_the_model_s_mass_and_keeps_the_bristles():
    adaptive = AdaptiveController(*P.controller({"regressor": "case3", "gamma": [10.0]}))
    for _ in range(20):
        adaptive.update(0.0, 0.1, 0.01, 0.2, 3.0, 1e-3)
    assert adaptive.theta[0, 0] != 0.0
    adaptive.observer[:] = 4e-6
    observer = AdaptiveController(*model_law("lugre_observer", mass=1.4))
    carry_over(adaptive, observer)
    assert observer.theta[0].tolist() == [1.4]
    assert observer.observer.tolist() == [[4e-6]] and observer.integral == adaptive.integral
    back = AdaptiveController(*P.controller({"regressor": "case1", "gamma": [0.1]}))
    carry_over(observer, back)
    assert back.theta[0, 0] == 1.4          # the model's mass: a good start for m^
