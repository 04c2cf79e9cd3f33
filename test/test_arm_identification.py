# SPDX-License-Identifier: Apache-2.0
"""Friction identification on an arm, with its gravity and coupling present.

The static sweep runs every joint at once under a stiff loop with the URDF's inverse dynamics
in it; the force experiment drives each joint alone, the others braked, through a force source
that adds the arm's holding torque (a torque interface with gravity compensation). The fits
see each command less that holding torque. The truth of the "mass" is the joint's own
inertia M_jj (armature in) at the start pose.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from friction_servo_ros import identify as I
from friction_servo_ros import parameters as P
from friction_servo_ros.commands import identify as command_identify
from friction_servo_ros.core import identification as ID
from friction_servo_ros.core.friction import friction_curve
from friction_servo_ros.core.rigid_body import RigidBody, RobotDescriptionError, braked

CONFIG = Path(__file__).resolve().parents[1] / "config"
UR5 = (CONFIG / "ur5.urdf").read_text()
TWO_LINK = (CONFIG / "two_link.urdf").read_text()
# the sweep that lets a harmonic-drive joint's bristles settle: fs / sigma0 is 1.4 mrad on the
# UR5, and the default 2 mm over 2e-4 m/s, tuned for a 1e4 N/m axis, left the slow plateaus
# half-loaded (wrist_1's Gaussian fit 2300 % off)
UR5_SWEEP = ["--lowest", "2e-3", "--travel", "0.02"]
TWO_LINK_SWEEP = ["--lowest", "1e-3", "--travel", "0.01"]
# the issue's: the static map within 5 %, sigma0 and sigma1 within 15 %, per joint
MAP_BOUND, DYNAMIC_BOUND = 0.05, 0.15


@pytest.mark.parametrize("urdf", [UR5, TWO_LINK], ids=["ur5", "two-link"])
def test_a_braked_arm_moves_as_the_whole_arm_does_with_those_joints_held(urdf):
    """Braking rewrites the URDF; the joint left free sees the whole arm's M_jj and torque."""
    full = RigidBody(urdf, armature=0.2)
    rng = np.random.default_rng(5)
    pose = rng.uniform(-2.0, 2.0, full.size)
    for j, name in enumerate(full.names):
        held = {other: float(pose[i]) for i, other in enumerate(full.names) if i != j}
        alone = RigidBody(braked(urdf, held), [name], armature=0.2)
        for q, v in rng.uniform(-2.0, 2.0, (3, 2)):
            at = pose.copy()
            at[j] = q
            motion = np.zeros(full.size)
            motion[j] = v
            assert alone.mass_matrix([q])[0, 0] == pytest.approx(full.mass_matrix(at)[j, j],
                                                                 rel=1e-12, abs=1e-12)
            assert alone.holding_torque([q], [v])[0] == pytest.approx(
                full.holding_torque(at, motion)[j], rel=1e-12, abs=1e-12)


def test_braking_a_joint_the_urdf_lacks_or_a_fixed_one_is_refused_by_name():
    with pytest.raises(RobotDescriptionError, match="no moving joint \\['wrist'\\]"):
        braked(TWO_LINK, {"wrist": 0.0})
    with pytest.raises(RobotDescriptionError, match="not XML"):
        braked("<robot", {"elbow": 0.0})


def test_the_rigid_body_comes_off_a_recording_and_leaves_the_friction():
    """A command of f plus the holding torque over each period gives the fits f, to rounding."""
    body = RigidBody(TWO_LINK)
    t = np.arange(200) * 1e-3
    q = np.stack([0.3 * np.sin(2 * t), 1.0 - t], axis=1)
    v = np.stack([0.6 * np.cos(2 * t), -np.ones_like(t)], axis=1)
    friction = np.stack([np.sign(v[:, 0]) * 1.2, 0.4 * np.ones_like(t)], axis=1)
    u = friction + np.array([body.holding_torque(qk, vk, 1e-3) for qk, vk in zip(q, v)])
    signals = {name: ID.Signals(t, q[:, j], v[:, j], u[:, j]) for j, name in enumerate(body.names)}
    left = ID.without_rigid_body(signals, body)
    for j, name in enumerate(body.names):
        assert np.allclose(left[name].u, friction[:, j], rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="not the arm's"):
        ID.without_rigid_body({"elbow": signals["elbow"], "shoulder": signals["shoulder"]}, body)


def test_a_profile_less_a_large_torque_is_held_to_rounding_and_found_whole():
    """(p + tau) - tau is p only to an ulp of tau: the runs and the ramp must still be found."""
    profile = ID.dynamic_profile(3.0)
    t = np.arange(0.0, profile.end, 1e-3)
    p = profile(t)
    tau = 40.0 + 7.0 * np.sin(3.0 * t)
    rounded = (p + tau) - tau
    assert np.any(rounded != p)
    assert ID.constant_runs(rounded) == ID.constant_runs(p)
    assert ID.find_ramp(rounded) == ID.find_ramp(p)


def truth_errors(plant: dict, identified: Path) -> dict:
    """{joint: {name: relative error}}: the static map's worst over 1e-3..1, the rest each."""
    found = P.load_params_file(identified)["plant"]
    inertia = I.arm_inertia(plant)
    speeds = np.geomspace(1e-3, 1.0, 200)
    errors = {}
    for joint in P.joint_names(found):
        mine = P.plant_config(I.joint_plant(found, joint)).friction
        true_values = I.truth(I.joint_plant(plant, joint), inertia[joint])
        true = P.plant_config(true_values).friction
        curve = friction_curve("lugre", speeds, true)
        errors[joint] = {
            "map": float(np.max(np.abs(friction_curve("lugre", speeds, mine) - curve) / curve)),
            **{name: abs(getattr(mine, name) / getattr(true, name) - 1.0)
               for name in ("sigma0", "sigma1")},
            "mass": abs(found[f"{joint}.mass"] / true_values["mass"] - 1.0),
        }
    return errors


@pytest.mark.slow
def test_the_coupled_ur5_is_identified_within_the_targets_at_every_joint(tmp_path, capsys):
    assert command_identify.main(["--params-file", str(CONFIG / "ur5.yaml"), "--offline",
                                  *UR5_SWEEP, "--output", str(tmp_path)]) == 0
    plant = I.plant_values(CONFIG / "ur5.yaml")
    errors = truth_errors(plant, tmp_path / I.IDENTIFIED)
    assert list(errors) == P.joint_names(plant)
    for joint, error in errors.items():
        assert error["map"] < MAP_BOUND, (joint, error)
        assert max(error["sigma0"], error["sigma1"]) < DYNAMIC_BOUND, (joint, error)
        assert error["mass"] < 0.02, (joint, error)
    report = (tmp_path / I.REPORT).read_text()
    assert "# Friction identification of wrist_3_joint of " in report
    assert "N m/rad" in report and "kg m^2" in report and " N/m" not in report
    # identified.yaml is a --params-file of the arm's joints, its friction for the plant
    values = P.load_params_file(tmp_path / I.IDENTIFIED)
    assert values["plant"]["joints"] == P.joint_names(plant)
    P.validate(P.TABLES["plant"], values["plant"])


def test_a_subset_of_an_arm_s_joints_is_identified_with_the_others_braked(tmp_path):
    """--joints elbow: the shoulder braked at its start pose, the elbow's truth the same."""
    plant = I.plant_values(CONFIG / "two_link.yaml")
    alone = I.braked_joints(plant, ["elbow"])
    assert P.joint_names(alone) == ["elbow"]
    assert I.arm_inertia(alone)["elbow"] == pytest.approx(I.arm_inertia(plant)["elbow"])
    with pytest.raises(ValueError, match="no joint wrist"):
        I.braked_joints(plant, ["wrist"])


def test_a_joint_s_units_are_its_urdf_type_s():
    """A prismatic joint's figures are in N and m, a revolute one's in N m and rad."""
    slider = TWO_LINK.replace('name="elbow" type="revolute"', 'name="elbow" type="prismatic"')
    assert slider != TWO_LINK
    assert I.joint_units(slider, ["shoulder", "elbow"]) == {"shoulder": I.ROTARY,
                                                            "elbow": I.LINEAR}
    assert I.joint_units(None, ["axis"]) == {"axis": I.LINEAR}


# a short sweep for the run through the nodes: the elbow's slowest plateau at vs / 2
QUICK_SWEEP = {"velocities": ID.static_velocities(5e-3), "travel": 0.005}


def joint_values(path) -> dict:
    """{joint: its identified values under the plain names} of an identified.yaml."""
    values = P.load_params_file(path)["plant"]
    return {joint: I.joint_plant(values, joint) for joint in P.joint_names(values)}


@pytest.mark.ros
def test_identify_on_an_arm_through_the_nodes_is_the_core_s_and_its_bags_give_it_again(
        tmp_path):
    """The elbow of the two-link arm, the shoulder braked: sweep, force source, fits.

    Through the nodes (composed, lockstep) each experiment is the core's run bit for bit, so
    the identification is too, on the samples the recordings hold (the plant's last state
    one more). The recorded bags alone, each with its /robot_description, give it again.
    """
    from ros_harness import command
    params = CONFIG / "two_link.yaml"
    output = tmp_path / "nodes"
    done = command("identify", "--params-file", params, "--joints", "elbow", "--composed",
                   "--lowest", str(QUICK_SWEEP["velocities"][0]), "--travel",
                   str(QUICK_SWEEP["travel"]), "--output", output, timeout=900)
    assert done.returncode == 0, done.stdout + done.stderr
    found = joint_values(output / I.IDENTIFIED)
    plant = I.braked_joints(I.plant_values(params), ["elbow"])
    period = 1.0 / P.defaults(P.PLANT)["rate"]
    core = I.identify_experiments(
        plant, lambda name, values, duration, force_source=False:
        I.run_arm_offline(values, duration + period, force_source), **QUICK_SWEEP)
    assert found == {"elbow": P.coerce(P.PLANT, core["elbow"][0].parameters())}
    true = I.truth(I.joint_plant(plant, "elbow"), I.arm_inertia(plant)["elbow"])
    for name in ("fc", "fs", "vs", "fv"):
        assert found["elbow"][f"friction.{name}"] == pytest.approx(true[f"friction.{name}"],
                                                                  rel=MAP_BOUND)
    for name in ("sigma0", "sigma1"):
        assert found["elbow"][f"friction.{name}"] == pytest.approx(true[f"friction.{name}"],
                                                                  rel=DYNAMIC_BOUND)
    assert (output / "dynamic-elbow" / "bag").is_dir() and not (output / "dynamic").exists()
    again = command("identify", "--bags", output / "dynamic-elbow" / "bag",
                    output / "static" / "bag", "--joints", "--output", tmp_path / "bags",
                    timeout=600)
    assert again.returncode == 0, again.stderr
    assert joint_values(tmp_path / "bags" / I.IDENTIFIED) == found
