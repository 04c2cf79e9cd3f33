# SPDX-License-Identifier: Apache-2.0
"""Every field of the configurations reaches the compiled kernels, on both paths into them.

The kernels take bundles (the law's gain rows, its model, the plant batch), so a field that a
bundle forgets would be silently ignored. Each field below is changed alone; the run through
``simulate`` (the offline loop) and through ``AdaptiveController`` (the nodes' path) must both
change. A field without an entry in FIELDS fails the coverage test: a new gain, coefficient or
option comes with the case that shows it reaches the kernel.
"""
from dataclasses import fields, replace

import numpy as np
import pytest

from friction_servo_ros.core.closed_loop import simulate
from friction_servo_ros.core.controller import AdaptiveController, ControllerConfig
from friction_servo_ros.core.disturbance import Disturbance, MeasurementNoise
from friction_servo_ros.core.friction import FrictionCoefficients
from friction_servo_ros.core.model_compensation import ModelCompensation
from friction_servo_ros.core.plant import PlantConfig
from friction_servo_ros.core.regressors import Regressor
from friction_servo_ros.core.trajectory import Sinusoid

DURATION = 0.3     # s: through xd' = 0 at 0.25 s, where the zero-velocity bands act
REFERENCE = Sinusoid(offset=0.02)      # off the axis at the start: something to engage from
# Everything on, so that each gain has something to act on: the integral, the robust term,
# leakage, a nonzero theta^(0); a boundary layer wide enough not to saturate tanh.
CONTROLLER = ControllerConfig(k1=30.0, ki=5.0, k2=0.5, eps_r=1.0, gamma=1.0, sigma=0.1, theta0=0.5)
REGRESSOR = Regressor.named("case3")
PLANT = PlantConfig()
SF = ModelCompensation(law="static_feedforward")
COMPLETE = ModelCompensation(law="static_feedforward", model="complete",
                             friction=FrictionCoefficients(ft=10.0))
STICKING = PlantConfig(friction_model="stiction")
WITH_STICTION = Regressor(terms=("stiction", "coulomb"))
RBF = Regressor.rbf_grid(3, 3, (-0.5, 0.5), (-3.0, 3.0))

# (config class, field): [(the base it is changed on, the changed value)]
FIELDS = {
    (ControllerConfig, "lambda_"): [(CONTROLLER, 40.0)],
    (ControllerConfig, "k1"): [(CONTROLLER, 40.0)],
    (ControllerConfig, "ki"): [(CONTROLLER, 10.0)],
    (ControllerConfig, "k2"): [(CONTROLLER, 1.0)],
    (ControllerConfig, "robust"): [(CONTROLLER, "sgn"), (CONTROLLER, "saturation")],
    (ControllerConfig, "eps_r"): [(CONTROLLER, 2.0)],
    (ControllerConfig, "gamma"): [(CONTROLLER, 2.0)],
    (ControllerConfig, "sigma"): [(CONTROLLER, 0.5)],
    (ControllerConfig, "theta0"): [(CONTROLLER, 0.7)],
    (ControllerConfig, "u_max"): [(CONTROLLER, 2.0)],
    (ControllerConfig, "adaptation"): [(replace(CONTROLLER, mass_min=0.1), "normalized")],
    (ControllerConfig, "mass_min"): [(CONTROLLER, 2.0)],
    (ControllerConfig, "mass_max"): [(CONTROLLER, 0.1)],
    (ControllerConfig, "engage"): [(CONTROLLER, 0.5), (replace(CONTROLLER, engage=0.5), 0.1)],
    (ControllerConfig, "engage_velocity"): [(replace(CONTROLLER, engage=0.5), True)],
    # 1 cm/s: slower than the 0.5 s join from REFERENCE's 1-2 cm
    (ControllerConfig, "engage_speed"): [(replace(CONTROLLER, engage=0.5), 0.01)],
    (ControllerConfig, "error_limit"): [(CONTROLLER, 0.01)],
    (ControllerConfig, "saturation_time"): [(replace(CONTROLLER, u_max=2.0), 0.01)],
    (ControllerConfig, "compensation"): [(CONTROLLER, SF)],
    (ControllerConfig, "mass_term"): [(CONTROLLER, False)],
    (ModelCompensation, "law"): [(ModelCompensation(), "lugre_observer"), (SF, "lugre_observer")],
    (ModelCompensation, "model"): [(SF, "coulomb")],
    (ModelCompensation, "friction"): [(SF, FrictionCoefficients(fc=2.0))],
    (ModelCompensation, "velocity"): [(SF, "measured")],
    (ModelCompensation, "observer_gain"): [(replace(SF, law="lugre_observer"), 0.5)],
    (ModelCompensation, "zero_velocity_band"): [(COMPLETE, 0.5)],
    (Regressor, "terms"): [(REGRESSOR, ("coulomb", "viscous", "lip"))],
    (Regressor, "centres"): [(RBF, RBF.centres + 0.1)],
    (Regressor, "width_sq"): [(RBF, 1.0)],
    (Regressor, "zero_velocity_band"): [(WITH_STICTION, 0.5)],
    (PlantConfig, "mass"): [(PLANT, 1.5)],
    (PlantConfig, "friction_model"): [(PLANT, "coulomb")],
    (PlantConfig, "friction"): [(PLANT, FrictionCoefficients(fc=2.0))],
    (PlantConfig, "disturbance"): [(PLANT, Disturbance(constant=0.5))],
    (PlantConfig, "noise"): [(PLANT, MeasurementNoise(position_std=1e-4))],
    (PlantConfig, "max_substep"): [(PLANT, 5e-4)],
    (PlantConfig, "zero_velocity_band"): [(STICKING, 0.05)],
    (PlantConfig, "fc_drift"): [(PLANT, 5.0)],
    # a delay of 2.5 periods: whole periods and a switch inside one
    (PlantConfig, "command_delay"): [(PLANT, 2.5e-3)],
}
CASES = [
    (cls, name, base, value) for (cls, name), pairs in FIELDS.items() for base, value in pairs
]


def test_every_field_of_every_configuration_has_a_case():
    for cls in (ControllerConfig, ModelCompensation, Regressor, PlantConfig):
        given = {f.name for f in fields(cls) if f.init}
        missing = given - {name for c, name in FIELDS if c is cls}
        assert not missing, f"{cls.__name__} fields with no case here: {sorted(missing)}"


def configured(cls, base, **change):
    """(plant, controller, regressor) with ``change`` applied to the ``cls`` part of ``base``."""
    plant, controller, regressor = PLANT, CONTROLLER, REGRESSOR
    changed = replace(base, **change)
    if cls is PlantConfig:
        plant = changed
    elif cls is Regressor:
        regressor = changed
        controller = replace(controller, gamma=1.0, theta0=0.5)
    elif cls is ModelCompensation:
        controller = replace(controller, compensation=changed)
    else:
        controller = changed
    return plant, controller, regressor


def through_simulate(plant, controller, regressor):
    run = simulate(plant, controller, regressor, REFERENCE, DURATION)
    return np.concatenate([run.outputs.ravel(), run.theta.ravel(), run.x.ravel()])


def through_the_controller(controller, regressor, period=1e-3):
    """Run the nodes' path: AdaptiveController.update on a fixed sequence of states."""
    law = AdaptiveController(controller, regressor)
    t = np.arange(round(DURATION / period)) * period
    x, v = 0.4 * np.sin(2 * np.pi * t) + 0.01, 0.4 * 2 * np.pi * np.cos(2 * np.pi * t)
    xd, vd, ad = REFERENCE(t)
    out = [law.update(x[k], v[k], xd[k], vd[k], ad[k], period)[0] for k in range(t.size)]
    return np.concatenate([np.ravel(out), law.theta.ravel()])


@pytest.mark.parametrize("cls,name,base,value", CASES,
                         ids=[f"{c.__name__}.{n}={v!r:.20}" for c, n, _, v in CASES])
def test_a_changed_field_changes_the_kernels_result(cls, name, base, value):
    before, after = configured(cls, base), configured(cls, base, **{name: value})
    assert not np.array_equal(through_simulate(*before), through_simulate(*after)), \
        f"{cls.__name__}.{name} does not reach the offline loop"
    if cls is not PlantConfig:
        assert not np.array_equal(through_the_controller(*before[1:]),
                                  through_the_controller(*after[1:])), \
            f"{cls.__name__}.{name} does not reach AdaptiveController"
