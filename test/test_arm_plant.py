# SPDX-License-Identifier: Apache-2.0
"""The arm from its URDF: the rigid body against closed forms, the integrator against LSODA.

The two-link arm (config/two_link.urdf) has a closed form (arm_oracle.py), independent of
Pinocchio; the UR5 (config/ur5.urdf) is the six-axis arm of the study, checked by the
properties every rigid body has.
"""
from __future__ import annotations

from pathlib import Path
import re

import arm_oracle as oracle
import numpy as np
import pytest

from friction_servo_ros import parameters as P
from friction_servo_ros.core.arm_plant import ArmPlant, Payload
from friction_servo_ros.core.friction import FrictionCoefficients
from friction_servo_ros.core.rigid_body import RigidBody, RobotDescriptionError
from friction_servo_ros.resources import read_description

CONFIG = Path(__file__).resolve().parents[1] / "config"
TWO_LINK = (CONFIG / "two_link.urdf").read_text()
UR5 = (CONFIG / "ur5.urdf").read_text()
G = 9.80665
NONE = FrictionCoefficients(fc=0.0, fs=0.0, fv=0.0, sigma0=0.0, sigma1=0.0)


def two_link_friction() -> list[dict]:
    """Each joint's LuGre coefficients as config/two_link.yaml gives them."""
    plant = P.load_params_file(CONFIG / "two_link.yaml")["plant"]
    defaults = FrictionCoefficients()
    return [{name: plant[f"{joint}.friction.{name}"] if f"{joint}.friction.{name}" in plant
             else getattr(defaults, name) for name in FrictionCoefficients.names()}
            for joint in ("shoulder", "elbow")]


def random_states(count, size, seed=3):
    rng = np.random.default_rng(seed)
    return [tuple(rng.uniform(-2.0, 2.0, size) for _ in range(3)) for _ in range(count)]


def test_the_two_link_rigid_body_is_its_closed_form():
    body = RigidBody(TWO_LINK, gravity=G)
    assert body.names == ("shoulder", "elbow")
    assert [j.effort for j in body.joints] == [40.0, 20.0]
    for q, v, a in random_states(20, 2):
        expected = oracle.mass_matrix(q) @ a + oracle.bias(q, v, G)
        assert np.allclose(body.inverse_dynamics(q, v, a), expected, rtol=1e-6, atol=1e-9)
        assert np.allclose(body.mass_matrix(q), oracle.mass_matrix(q), rtol=1e-6)
        assert body.energy(q, v) == pytest.approx(oracle.energy(q, v, G), rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("urdf", [TWO_LINK, UR5], ids=["two_link", "ur5"])
def test_the_slotine_li_term_and_its_regressor(urdf):
    """M a + C(q, v) w + g: at w = v it is RNEA; Y pi is it; and M' - 2 C is skew.

    The skew symmetry, w^T (M'(q) - 2 C(q, v)) w = 0 for every w, is what the lifted law's
    Lyapunov argument needs; M' is M's derivative along v, by central differences.
    """
    body = RigidBody(urdf, gravity=G)
    pi = body.inertial_parameters()
    for q, v, a in random_states(10, body.size):
        assert np.allclose(body.slotine_li(q, v, v, a), body.inverse_dynamics(q, v, a),
                           rtol=1e-9, atol=1e-9)
        w = np.roll(a, 1)
        assert np.allclose(body.slotine_li_regressor(q, v, w, a) @ pi,
                           body.slotine_li(q, v, w, a), rtol=1e-9, atol=1e-9)
        step = 1e-6
        m_dot = (body.mass_matrix(q + step * v) - body.mass_matrix(q - step * v)) / (2 * step)
        c_w = body.slotine_li(q, v, w, np.zeros(body.size)) - body.inverse_dynamics(
            q, np.zeros(body.size), np.zeros(body.size))     # C(q, v) w
        assert abs(w @ m_dot @ w - 2 * w @ c_w) < 1e-6 * (1 + abs(w @ m_dot @ w))


def test_the_ur5_has_urs_masses_and_the_effort_limits_of_ur_description():
    body = RigidBody(UR5)
    assert body.names == ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                          "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
    assert [j.effort for j in body.joints] == [150.0] * 3 + [28.0] * 3
    assert body.inertial_parameters()[0::10].sum() == pytest.approx(
        3.7 + 8.393 + 2.33 + 1.219 + 1.219 + 0.1879)
    # stretched out horizontally the shoulder holds everything beyond it
    zero = np.zeros(6)
    assert body.inverse_dynamics(zero, zero, zero)[1] == pytest.approx(-53.8, abs=0.1)


def test_a_payload_adds_its_point_mass_at_the_last_link():
    body = RigidBody(TWO_LINK, gravity=G)
    zero = np.zeros(2)
    before = body.inverse_dynamics(zero, zero, zero)
    body.set_payload(2.0)
    after = body.inverse_dynamics(zero, zero, zero)
    # at the tip, 0.9 m from the shoulder and 0.4 m from the elbow
    assert after - before == pytest.approx([2.0 * G * 0.9, 2.0 * G * 0.4])
    body.set_payload(0.0)
    assert np.array_equal(body.inverse_dynamics(zero, zero, zero), before)


def test_without_friction_or_input_the_arm_keeps_its_energy():
    """10 s of the two-link arm swinging under gravity: energy within 1e-5 of itself."""
    body = RigidBody(TWO_LINK, gravity=G)
    plant = ArmPlant(body, [NONE, NONE], position=[0.3, -0.5], velocity=[2.0, -3.0])
    e0 = plant.energy()
    drift = 0.0
    for _ in range(10000):
        plant.step(np.zeros(2), 1e-3)
        drift = max(drift, abs(plant.energy() - e0))
    assert drift < 1e-5 * abs(e0), drift / e0


def test_with_lugre_at_both_joints_the_arm_is_the_closed_forms_lsoda_solution():
    """5 s through sticking, breakaway and reversals: within 1e-6 rad, sample by sample.

    The arm hangs down and swings under torques that hold for 50 ms each and change at random,
    so both joints stick and slip; the closed form by LSODA at tight tolerances, sampled at
    every period, is the reference. (Swinging over the top, the double pendulum is chaotic
    and any two solutions part.)
    """
    friction = two_link_friction()
    rng = np.random.default_rng(11)
    hold, intervals, period = 0.05, 100, 1e-3
    torques = [rng.uniform(-1.5, 1.5, 2) * [2.0, 1.0] for _ in range(intervals)]
    hanging = (-np.pi / 2, 0.0)
    samples = round(hold / period)
    expected = oracle.solve(lambda k: torques[k], hold, intervals, friction, G, hanging, samples)
    plant = ArmPlant(RigidBody(TWO_LINK, gravity=G),
                     [FrictionCoefficients(**c) for c in friction], position=hanging)
    q = []
    for k in range(intervals * samples):
        plant.step(torques[k // samples], period)
        q.append(plant.q.copy())
    error = np.abs(np.array(q) - expected[:, :2])
    swing = np.ptp(expected[:, :2], axis=0)
    reversals = np.sum(np.diff(np.sign(expected[:, 2:4]), axis=0) != 0, axis=0)
    stuck = np.mean(np.abs(expected[:, 2:4]) < 1e-3, axis=0)
    assert np.all(swing > 0.1) and np.all(reversals > 20) and np.all(stuck > 0.01), (
        swing, reversals, stuck)
    assert error.max() < 1e-6, error.max()


def test_the_integrator_is_of_second_order():
    """Halving the sub-step quarters the error against a fine run: TR-BDF2 as for the axis."""
    friction = [FrictionCoefficients(**c) for c in two_link_friction()]

    def final(substep):
        plant = ArmPlant(RigidBody(TWO_LINK, gravity=G), friction, max_substep=substep)
        for k in range(200):
            plant.step(oracle.bias(np.zeros(2), np.zeros(2), G) + [2.0, np.sin(k / 20)], 1e-3)
        return plant.q
    fine = final(1e-5)
    errors = [np.max(np.abs(final(h) - fine)) for h in (4e-4, 2e-4, 1e-4)]
    assert errors[1] < errors[0] / 3 and errors[2] < errors[1] / 3, errors


# --- bad robot descriptions ---------------------------------------------------------------------

def _edit(old: str, new: str) -> str:
    assert old in TWO_LINK
    return TWO_LINK.replace(old, new, 1)


def _massless(mass: str) -> str:
    """Return the two-link arm with a lower link of ``mass`` and no inertia (a point at 0.2 m)."""
    return _edit('<mass value="1.2"/>', f'<mass value="{mass}"/>').replace(
        'ixx="0.0006" ixy="0" ixz="0" iyy="0.016" iyz="0" izz="0.016"',
        'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"', 1)


@pytest.mark.parametrize("urdf, reason", [
    ("<robot name='x'><link name='a'>", "not XML"),
    ("<robot name='x'><link name='a'/></robot>", "no actuated joint"),
    (_edit('name="elbow" type="revolute"', 'name="elbow" type="floating"'),
     "joint 'elbow' is 'floating'"),
    (_edit('name="elbow" type="revolute"', 'name="elbow" type="planar"'),
     "joint 'elbow' is 'planar'"),
    (_edit('<mass value="1.2"/>', '<mass value="-1.2"/>'), "link 'lower_link' has mass -1.2"),
    (_edit('iyy="0.016"', 'iyy="-0.016"'),
     "the links ['lower_link', 'tip'] that joint 'elbow' moves have an inertia with a negative"),
    (_edit('iyy="0.016"', 'iyy="nan"'), "link 'lower_link': its inertia must be finite"),
    (_massless("0.0"), "move no mass in some direction: the mass matrix is singular"),
    # positive, but 2e13 times below the shoulder's: q'' would be noise
    (_massless("1e-12"), "move no mass in some direction: the mass matrix is singular"),
    (_edit('<child link="lower_link"/>', '<child link="nowhere"/>'), "not a valid URDF"),
    ("<html><body/></html>", "not a URDF's <robot>"),
    (TWO_LINK.replace("<robot ", '<robot xmlns:xacro="http://www.ros.org/wiki/xacro" ', 1)
     .replace("</robot>", '<xacro:include filename="gripper.xacro"/></robot>'),
     "is xacro, not URDF yet (<xacro:include>): expand it first"),
], ids=["truncated", "no_joint", "floating", "planar", "negative_mass", "not_psd", "nan",
        "massless_link", "nearly_massless_link", "dangling", "not_urdf", "xacro"])
def test_a_bad_urdf_is_refused_with_its_reason(urdf, reason):
    with pytest.raises(RobotDescriptionError, match=re.escape(reason)):
        RigidBody(urdf)


def test_a_joint_the_urdf_lacks_is_refused_by_name():
    with pytest.raises(RobotDescriptionError, match="it lacks \\['wrist'\\]"):
        RigidBody(TWO_LINK, joints=["shoulder", "wrist"])


def test_a_subset_of_joints_locks_the_others_and_a_mixed_chain_is_taken():
    """A continuous and a prismatic joint beside a revolute and fixed ones all work."""
    mixed = _edit('name="elbow" type="revolute"', 'name="elbow" type="continuous"')
    mixed = mixed.replace('<limit effort="20" velocity="6.0" lower="-3.1416" upper="3.1416"/>',
                          '<limit effort="20" velocity="6.0"/>')
    body = RigidBody(mixed, gravity=G)
    assert body.joints[1].type == "continuous" and body.joints[1].lower == -np.inf
    q, v, a = random_states(1, 2)[0]
    expected = oracle.mass_matrix(q) @ a + oracle.bias(q, v, G)
    assert np.allclose(body.inverse_dynamics(q, v, a), expected, rtol=1e-6)
    slider = _edit('name="elbow" type="revolute"', 'name="elbow" type="prismatic"')
    assert RigidBody(slider).joints[1].type == "prismatic"
    shoulder_only = RigidBody(TWO_LINK, joints=["shoulder"], gravity=G)
    q1 = np.array([0.4])
    expected = oracle.bias(np.array([0.4, 0.0]), np.zeros(2), G)[0]
    assert shoulder_only.inverse_dynamics(q1, [0.0], [0.0])[0] == pytest.approx(expected)


def test_a_description_file_is_read_by_path_and_refused_with_its_reason(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(TWO_LINK)
    assert read_description(str(path)) == TWO_LINK
    assert read_description(f"file://{path}") == TWO_LINK
    with pytest.raises(RobotDescriptionError, match="cannot read the robot description"):
        read_description(str(tmp_path / "missing.urdf"))
    with pytest.raises(RobotDescriptionError, match="no package 'no_such_package'"):
        read_description("package://no_such_package/arm.urdf")
    assert read_description("package://friction_servo_ros/config/ur5.urdf") == UR5


def test_a_payload_is_attached_at_its_start():
    body = RigidBody(TWO_LINK, gravity=G)
    plant = ArmPlant(body, [NONE, NONE], payload=Payload(mass=1.5, start=0.01))
    for _ in range(10):
        plant.step(np.zeros(2), 1e-3)
    assert body.payload_mass == 0.0
    plant.step(np.zeros(2), 1e-3)
    assert body.payload_mass == 1.5
    with pytest.raises(ValueError, match="payload.mass"):
        Payload(mass=-1.0)


def test_a_urdf_that_xacro_wrote_keeps_its_namespace_and_is_taken():
    """The output of xacro declares xmlns:xacro on <robot>: only its elements are refused."""
    declared = TWO_LINK.replace("<robot ", '<robot xmlns:xacro="http://wiki.ros.org/xacro" ', 1)
    assert declared != TWO_LINK and RigidBody(declared).names == ("shoulder", "elbow")


def as_xacro_writes_it(urdf: str) -> str:
    """``urdf`` with what a URDF generated for ros2_control and Gazebo carries beside the arm.

    As ur_description's xacro output has them: a <transmission> and a <ros2_control> block
    naming each joint in <joint> elements of their own, <gazebo> references, each joint's
    <dynamics damping friction>, meshes by package:// URI and a world link fixed to the base
    (where it has none).
    """
    joints = RigidBody(urdf).names
    blocks = [f'<transmission name="{j}_trans">'
              '<type>transmission_interface/SimpleTransmission</type>'
              f'<joint name="{j}"><hardwareInterface>hardware_interface/EffortJointInterface'
              f'</hardwareInterface></joint><actuator name="{j}_motor"><mechanicalReduction>101'
              '</mechanicalReduction></actuator></transmission>' for j in joints]
    blocks.append('<ros2_control name="arm" type="system"><hardware><plugin>'
                  'mock_components/GenericSystem</plugin></hardware>'
                  + "".join(f'<joint name="{j}"><command_interface name="effort"/>'
                            '<state_interface name="position"/></joint>' for j in joints)
                  + "</ros2_control>")
    blocks.append('<gazebo reference="base_link"><selfCollide>true</selfCollide></gazebo>')
    if '<link name="world"/>' not in urdf:
        blocks.append('<link name="world"/><joint name="world_joint" type="fixed">'
                      '<parent link="world"/><child link="base_link"/></joint>')
    text = urdf.replace("<axis ", '<dynamics damping="0.1" friction="0.2"/><axis ')
    text = text.replace("<visual>", '<visual><geometry><mesh filename='
                        '"package://ur_description/meshes/ur5/visual/base.dae"/></geometry>', 1)
    return text.replace("</robot>", "\n".join(blocks) + "\n</robot>")


@pytest.mark.parametrize("urdf", [UR5, TWO_LINK], ids=["ur5", "two-link"])
def test_a_urdf_with_transmissions_ros2_control_and_gazebo_tags_is_the_same_arm(urdf):
    """Their <joint> elements name joints, they are none: the arm is the URDF's without them."""
    full = as_xacro_writes_it(urdf)
    plain, tagged = RigidBody(urdf, gravity=G), RigidBody(full, gravity=G)
    assert full.count("<joint ") >= urdf.count("<joint ") + 2 * plain.size
    assert full.count("<dynamics ") == plain.size and "package://" in full
    assert tagged.names == plain.names
    assert [j.effort for j in tagged.joints] == [j.effort for j in plain.joints]
    # the URDF's own friction and damping are read, and not simulated (the plant says so)
    assert {(j.friction, j.damping) for j in tagged.joints} == {(0.2, 0.1)}
    for q, v, a in random_states(3, plain.size):
        np.testing.assert_allclose(tagged.inverse_dynamics(q, v, a),
                                   plain.inverse_dynamics(q, v, a), rtol=1e-12, atol=1e-12)


GRIPPER = TWO_LINK.replace("</robot>", "".join(
    f'<link name="finger_{side}"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" '
    f'ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>'
    f'<joint name="finger_joint{i}" type="prismatic"><parent link="lower_link"/>'
    f'<child link="finger_{side}"/><origin xyz="0.4 0 0"/><axis xyz="0 {sign}1 0"/>'
    f'<limit effort="20" velocity="0.2" lower="0" upper="0.04"/>'
    + ('<mimic joint="finger_joint1"/>' if i == 2 else "") + "</joint>"
    for i, side, sign in ((1, "left", ""), (2, "right", "-"))) + "</robot>")


def test_an_arm_with_a_mimic_gripper_runs_its_other_joints_and_refuses_the_coupled_ones():
    """A gripper's second finger mimics the first, as a Panda's does: the arm runs without it.

    By default the fingers are locked (the joints a controller can drive); named, refused.
    """
    with pytest.raises(RobotDescriptionError,
                       match=r"\['finger_joint1', 'finger_joint2'\] are coupled by <mimic> "
                             r"\(finger_joint2 mimics finger_joint1\).*leave them out"):
        RigidBody(GRIPPER, joints=["shoulder", "elbow", "finger_joint1", "finger_joint2"])
    with pytest.raises(RobotDescriptionError, match=r"\['finger_joint2'\] are coupled"):
        RigidBody(GRIPPER, joints=["shoulder", "elbow", "finger_joint2"])
    arm = RigidBody(GRIPPER, gravity=G)
    # the fingers locked at 0, their 0.2 kg at the elbow link's end: the two-link arm with
    # that point mass added
    heavier = _edit('<mass value="1.2"/>', '<mass value="1.4"/>').replace(
        '<origin xyz="0.2 0 0"/><mass value="1.4"/>',
        f'<origin xyz="{(1.2 * 0.2 + 0.2 * 0.4) / 1.4!r} 0 0"/><mass value="1.4"/>')
    assert heavier.count('<mass value="1.4"/>') == 1 and "0.22857" in heavier
    q = np.array([0.3, -0.7])
    assert arm.names == ("shoulder", "elbow")
    assert arm.inverse_dynamics(q, np.zeros(2), np.zeros(2)) == pytest.approx(
        RigidBody(heavier, gravity=G).inverse_dynamics(q, np.zeros(2), np.zeros(2)), rel=1e-9)
