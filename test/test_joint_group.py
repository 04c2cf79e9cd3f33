# SPDX-License-Identifier: Apache-2.0
"""A robot's joints under one controller: each joint's law is its own single-axis law.

``JointLaws`` batches the joints' laws by regressor and fixed-model term. Whatever the
batches, each joint must run exactly as the offline core runs that joint alone.
"""
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from friction_servo_ros.core.closed_loop import sample_times, simulate
from friction_servo_ros.core.controller import OUTPUTS, ControllerConfig, E, U
from friction_servo_ros.core.friction import FrictionCoefficients
from friction_servo_ros.core.joint_group import JointLaws
from friction_servo_ros.core.model_compensation import ModelCompensation
from friction_servo_ros.core.plant import PlantConfig, ServoPlant
from friction_servo_ros.core.regressors import Regressor
from friction_servo_ros.core.trajectory import Sinusoid

CONFIG = Path(__file__).resolve().parents[1] / "config"
DURATION, RATE = 0.3, 1000.0
ADAPTIVE = ControllerConfig(k1=10.0, gamma=100.0, engage=0.5)
# Four joints: two on case3 with other gains (one batch), one on the RBF network and one with
# the static feedforward (a batch each), each on its own plant and reference, in mixed order.
JOINTS = [
    (PlantConfig(mass=4.0, friction=FrictionCoefficients(fc=3.0)), Sinusoid(amplitude=0.5),
     ADAPTIVE, Regressor.named("case3")),
    (PlantConfig(mass=0.5), Sinusoid(amplitude=0.2, phase=1.0, offset=0.05),
     replace(ADAPTIVE, k1=30.0), Regressor.rbf_grid(3, 3, (-0.5, 0.5), (-3.0, 3.0))),
    (PlantConfig(mass=1.5), Sinusoid(amplitude=0.3, frequency=1.0),
     replace(ADAPTIVE, k1=50.0, gamma=10.0), Regressor.named("case3")),
    (PlantConfig(), Sinusoid(), replace(ADAPTIVE, gamma=0.0, theta0=1.0,
                                        compensation=ModelCompensation(law="static_feedforward")),
     Regressor()),
]


def run_group(joints, duration=DURATION, change=None):
    """Run every joint's plant under one JointLaws, as the controller node does per cycle.

    ``change(k, laws)`` may return new laws at sample k (a live change). Returns (K, N, OUTPUTS).
    """
    t, period = sample_times(duration, RATE)
    plants = [ServoPlant(plant) for plant, *_ in joints]
    laws = JointLaws([(config, regressor) for *_, config, regressor in joints])
    references = [np.stack(profile(t), axis=1) for _, profile, *_ in joints]   # (K, 3) each
    out = np.empty((t.size, len(joints), len(OUTPUTS)))
    for k in range(t.size):
        if change is not None:
            laws = change(k, laws) or laws
        x, v = (np.concatenate(m) for m in zip(*(plant.measure() for plant in plants)))
        reference = np.stack([r[k] for r in references], axis=1)          # (3, N)
        out[k] = laws.update(x, v, reference, period)
        for plant, u in zip(plants, out[k, :, U]):
            plant.step(u, period, t[k])
    return out, laws


def test_each_joint_of_a_group_runs_bit_for_bit_as_the_core_runs_it_alone():
    out, laws = run_group(JOINTS)
    assert len(laws.batches) == 3
    for j, (plant, profile, config, regressor) in enumerate(JOINTS):
        alone = simulate(plant, config, regressor, profile, DURATION, RATE)
        np.testing.assert_array_equal(out[:, j], alone.outputs[:, 0])
        np.testing.assert_array_equal(laws.theta(j), alone.theta[-1, 0])
        assert laws.labels(j) == alone.labels


def test_resetting_one_joint_leaves_the_others_as_they_were():
    def reset_joint_2(k, laws):
        if k == 150:
            laws.reset(2)
    out, _ = run_group(JOINTS, change=reset_joint_2)
    nominal, _ = run_group(JOINTS)
    for j in (0, 1, 3):
        np.testing.assert_array_equal(out[:, j], nominal[:, j])
    assert not np.array_equal(out[150:, 2], nominal[150:, 2])
    np.testing.assert_array_equal(out[:150, 2], nominal[:150, 2])
    # reset, joint 2 engaged again from where it was: no position error at that sample
    assert out[150, 2, E] == 0.0 and nominal[150, 2, E] != 0.0


def test_a_live_change_that_moves_a_joint_to_another_batch_keeps_every_other_law():
    """Joint 2 leaves the case3 batch for the RBF network's; its m^ and integral go with it."""
    changed = list(JOINTS)
    changed[2] = (*JOINTS[2][:3], JOINTS[1][3])

    def switch(k, laws):
        if k == 100:
            new = JointLaws([(config, regressor) for *_, config, regressor in changed])
            before = laws.theta(2)[0]
            new.carry_from(laws)
            assert new.theta(2)[0] == before and new.where[2][0] is new.where[1][0]
            return new
    out, laws = run_group(JOINTS, change=switch)
    nominal, _ = run_group(JOINTS)
    for j in (0, 1, 3):
        np.testing.assert_array_equal(out[:, j], nominal[:, j])
    assert [list(joints) for joints, _ in laws.batches] == [[0], [1, 2], [3]]


def test_an_empty_group_is_refused():
    with pytest.raises(ValueError, match="at least one joint"):
        JointLaws([])


def test_the_offline_study_runs_each_joint_of_a_group_case_alone(tmp_path):
    from friction_servo_ros import parameters as P
    from friction_servo_ros.core.metrics import run_metrics
    from friction_servo_ros.study import load_study, run_offline

    study = tmp_path / "study.yaml"
    study.write_text("duration: 0.5\ncases:\n"
                     f"  - {{case: six, params: {CONFIG / 'six_joints.yaml'}}}\n")
    duration, (case,) = load_study(study)
    records = run_offline(case, duration)
    values = P.load_params_file(CONFIG / "six_joints.yaml")
    joints = values["controller"]["joints"]
    assert [r["case"] for r in records] == [f"six/{joint}" for joint in joints]
    for record, joint in zip(records, joints):
        control, regressor = P.controller(P.joint_values(values["controller"], joint))
        alone = simulate(P.plant_config(P.joint_values(values["plant"], joint)), control,
                         regressor, P.trajectory(P.joint_values(values["trajectory"], joint)),
                         duration, RATE)
        assert record["k1"] == control.k1
        assert record["rms_e"] == run_metrics(alone, 0)["rms_e"]
