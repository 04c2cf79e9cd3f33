# SPDX-License-Identifier: Apache-2.0
"""The paper's law lifted to the arm (core/arm_law.py) and the study on the UR5 (config/arm.yaml).

The joints' laws run in two parts around the rigid-body term; with nothing added they are the
joint group's laws bit for bit. The model term is the URDF's Slotine-Li torque; the adaptive
one learns a payload. The study's targets are the issue's, measured here on every joint.
"""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from friction_servo_ros import arm, arm_study
from friction_servo_ros.core.arm_law import ArmLaws, DynamicsConfig
from friction_servo_ros.core.arm_loop import simulate_arm
from friction_servo_ros.core.arm_plant import ArmPlant
from friction_servo_ros.core.controller import FAULT_OUT, OUTPUTS, U_DYNAMICS, U_MASS, U
from friction_servo_ros.core.friction import FrictionCoefficients
from friction_servo_ros.core.joint_group import JointLaws
from friction_servo_ros.resources import config_file

T = 1e-3
NONE = FrictionCoefficients(fc=0.0, fs=0.0, fv=0.0, sigma0=0.0, sigma1=0.0)


def ur5_values():
    return arm.load(config_file("ur5.yaml"))


def test_with_no_rigid_body_term_the_arms_laws_are_the_joint_groups_bit_for_bit():
    """Terms + finish (the split law) against update, sample by sample, through a fault.

    Random states far from the references drive some joints onto their limits and one past
    its following error, so the clamp, anti-windup and the fault are in the comparison.
    """
    values = ur5_values()
    controller = {**values["controller"], "dynamics": "none"}
    split = arm.laws(controller)
    whole = arm.laws(controller).laws
    rng = np.random.default_rng(5)
    n = split.body.size
    limits = np.array([j.effort for j in split.body.joints])
    seen = {"limited": 0, "faulted": 0, "running": 0}
    for k in range(400):
        q, v = rng.normal(0.0, 0.02, n), rng.normal(0.0, 0.5, n)
        reference = tuple(rng.normal(0.0, 0.02 * (k / 100) ** 2, n) for _ in range(3))
        a = split.update(q, v, reference, T)
        b = whole.update(q, v, reference, T)
        assert np.array_equal(a, b), k
        seen["limited"] += int(np.sum(np.abs(b[:, U]) == limits))
        seen["faulted"] += int(np.sum(b[:, FAULT_OUT] != 0))
        seen["running"] += int(np.sum(b[:, FAULT_OUT] == 0))
    assert min(seen.values()) > 0, seen        # every path was taken


def test_the_model_term_is_the_urdfs_slotine_li_torque_and_replaces_the_joints_mass_term():
    values = ur5_values()
    laws = arm.laws({**values["controller"], "dynamics": "model"})
    q = np.array([0.1, -1.0, 1.2, -1.0, 0.2, 0.0])
    v = np.array([0.3, -0.2, 0.1, 0.4, -0.5, 0.6])
    reference = (q + 0.001, v + 0.01, np.ones(6))
    out = laws.update(q, v, reference, T)
    vr = v + out[:, OUTPUTS.index("r")]
    expected = laws.body.slotine_li(q, v, vr, out[:, OUTPUTS.index("xr_ddot")])
    assert np.allclose(out[:, U_DYNAMICS], expected, rtol=1e-12, atol=1e-12)
    assert np.all(out[:, U_MASS] == 0.0)


def test_with_the_arm_known_and_no_friction_the_model_term_tracks_from_an_offset():
    """Computed torque on a frictionless UR5, the arm starting 0.2 rad off at every joint.

    With M q''r + C q'r + g exact, r obeys M r' + (C + K) r = 0: the error dies out, and the
    last second's is tiny against the law without the term (dynamics: none, its m^ learning)
    on every joint that gravity or the coupling loads.
    """
    values = ur5_values()
    values["plant"] = {**values["plant"], **{f"{j}.initial_position": values["plant"][
        f"{j}.initial_position"] + 0.2 for j in values["plant"]["joints"]}}
    errors = {}
    for mode in ("model", "none"):
        controller = {**values["controller"], "dynamics": mode, "regressor": "pid",
                      **{f"{j}.gamma": [10.0] for j in values["controller"]["joints"]}}
        body = arm.body(values["plant"])
        plant = ArmPlant(body, [NONE] * body.size, max_substep=1e-3,
                         position=arm.plant(values["plant"]).q)
        run = simulate_arm(plant, arm.laws(controller), arm.references(values["trajectory"]),
                           3.0)
        assert not run.diverged.any(), mode
        errors[mode] = np.sqrt(np.mean(run.e[run.t >= 2.0] ** 2, axis=0))
    assert np.all(errors["model"] < 1e-5), errors["model"]
    # wrist_3 carries neither gravity nor much coupling: there the two are alike
    assert np.all(errors["model"][:5] < errors["none"][:5] / 10), errors


def test_the_adaptive_term_learns_the_payload_and_never_a_negative_mass():
    definition = arm_study.load_arm_study("arm.yaml")
    case = next(c for c in definition.cases if c.case == "case3-adaptive")
    record, run = arm_study.run_case(definition, case, "payload")
    assert run.pi.shape[1] == 10 and np.all(run.pi[:, 0] >= 0.0)
    start = definition.payload["start"]
    # without one, the friction's misfit at the reversals moves m^ by tenths of a kilogram
    before = (run.t >= 1.0) & (run.t < start)
    assert np.mean(run.pi[before, 0]) < 0.3 and np.max(run.pi[before, 0]) < 0.6
    soon = np.flatnonzero(run.pi[:, 0] > 0.75 * definition.payload["mass"])[0]
    assert start <= run.t[soon] < start + 0.25
    assert run.pi[-1, 0] == pytest.approx(definition.payload["mass"], rel=0.05)


def test_a_bad_dynamics_is_refused_by_name():
    with pytest.raises(ValueError, match="unknown dynamics 'rigid'"):
        DynamicsConfig(mode="rigid")
    with pytest.raises(ValueError, match="dynamics.gamma must be 1 or 10"):
        DynamicsConfig(mode="adaptive", gamma=(1.0, 2.0))
    values = ur5_values()
    laws = arm.laws(values["controller"])
    first = laws.laws.where[0][0]
    with pytest.raises(ValueError, match="5 joint laws for the 6 joints"):
        ArmLaws(JointLaws([(first.config, first.regressor)] * 5), laws.body, DynamicsConfig())


@pytest.mark.slow
def test_the_ur5_study_meets_its_targets_joint_by_joint():
    """The issue's targets for dynamics: adaptive with case 3 at every joint, per joint.

    Against no friction compensation (pid with the URDF's arm): 10x. Against the anchor with
    its coefficients 30 % off: 2x. Against dynamics: none: 3x on the four joints gravity and
    the coupling load; the wrist's last two joints carry neither (their axes vertical and
    their mass on them at this pose), and there the two laws are alike (within 1.5x).
    After the payload: back within 2x of the nominal error 2 s on.
    """
    definition = arm_study.load_arm_study("arm.yaml")
    rms = {}
    for case in definition.cases:
        for condition in definition.conditions(case):
            record, _ = arm_study.run_case(definition, case, condition)
            assert not record["diverged"], (case.case, condition)
            rms[case.case, condition] = np.array(record["rms_e_last1s"])
    adaptive = rms["case3-adaptive", "nominal"]
    assert np.all(rms["pid", "nominal"] >= 10 * adaptive)
    assert np.all(rms["anchor", "off"] >= 2 * adaptive)
    assert np.all(rms["case3", "nominal"][:4] >= 3 * adaptive[:4])
    assert np.all(rms["case3", "nominal"][4:] >= adaptive[4:] / 1.5)
    assert np.all(rms["case3-adaptive", "payload"] <= 2 * adaptive)


def test_on_the_wall_clock_the_urdf_s_effort_limits_are_the_arm_s_u_max(tmp_path):
    """u_max 0 is the URDF's effort limit, on the wall clock too, where 0 would be refused.

    The start-up check of ``experiment`` takes it the same way; a joint the URDF gives no
    limit is still refused there, by the rule of the wall clock.
    """
    from friction_servo_ros.commands.experiment import check_parameters
    values = arm.load(config_file("ur5.yaml"))
    wall = {**values["controller"], "lockstep": False}
    assert arm.laws(wall).u_max.tolist() == [150.0] * 3 + [28.0] * 3
    document = yaml.safe_load(config_file("ur5.yaml").read_text())
    document["/**"]["ros__parameters"]["lockstep"] = False
    params = tmp_path / "ur5-wall-clock.yaml"
    params.write_text(yaml.safe_dump(document))
    check_parameters(arm.load_params(params))       # as experiment checks the file
    unlimited = wall["robot_description"].replace('effort="28"', 'effort="0"', 1)
    assert unlimited != wall["robot_description"]
    with pytest.raises(ValueError, match="u_max = 0 \\(no limit\\) on the wall clock"):
        arm.laws({**wall, "robot_description": unlimited})
