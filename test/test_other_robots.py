# SPDX-License-Identifier: Apache-2.0
"""Robots the package was not written for: example-robot-data's URDFs, as their makers wrote them.

Each is given to the plant the way a user does: a --params-file naming the file, nothing else.

Vendors' URDFs give frame links (a Panda's link8, a UR's ee_link, a Kinova's root) mass 0 and
inertia 0, a force sensor a point mass, a finger a thin rod, and a quadruped's base moments
that break the triangle inequality. Pinocchio takes them all, and so must the plant: it refused
every one of these, for "mass 0.0" or an inertia "not positive definite". What it
must refuse is what it cannot integrate, and it must name the joints.
"""
from __future__ import annotations

from pathlib import Path
import sysconfig

import numpy as np
import pytest

from friction_servo_ros import arm
from friction_servo_ros.core import arm_plant
from friction_servo_ros.core.arm_loop import simulate_arm
from friction_servo_ros.core.rigid_body import RigidBody, RobotDescriptionError


def robots() -> Path:
    """Return example-robot-data's robots directory.

    By the ament index on a ROS install, else in the prefix its PyPI wheel installs to (cmeel's,
    which is not on AMENT_PREFIX_PATH).
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        return Path(get_package_share_directory("example-robot-data")) / "robots"
    except (PackageNotFoundError, ValueError, KeyError, OSError):
        return (Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share"
                / "example-robot-data" / "robots")


ROBOTS = robots()

# (file, the arm joints a user drives: the URDF's actuated ones less a gripper's mimic fingers)
ARMS = {
    "panda": ("panda_description/urdf/panda.urdf",          # link8: mass 0; mimic fingers
              [f"panda_joint{i}" for i in range(1, 8)]),
    "ur10": ("ur_description/urdf/ur10_robot.urdf",         # ee_link: mass 0
             ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
              "wrist_2_joint", "wrist_3_joint"]),
    "kinova": ("kinova_description/robots/kinova.urdf",     # a massless root link
               None),
    "talos_left_arm": ("talos_data/robots/talos_left_arm.urdf",   # a point-mass F/T sensor
                       None),
    "finger_edu": ("finger_edu_description/robots/finger_edu.urdf",   # a thin rod
                   None),
    "anymal": ("anymal_b_simple_description/robots/anymal.urdf",  # triangle inequality broken
               None),
}


def params_file(tmp_path, urdf: Path) -> Path:
    path = tmp_path / "robot.yaml"
    path.write_text(f"/**:\n  ros__parameters:\n    robot_description_file: {urdf}\n")
    return path


def run_as_given(tmp_path, relative: str, duration: float):
    """Return the plant of one of the URDFs, under the defaults, and its run offline."""
    values = arm.load(params_file(tmp_path, ROBOTS / relative))
    plant = arm.plant(values["plant"])
    return plant, simulate_arm(plant, arm.laws(values["controller"]),
                               arm.references(values["trajectory"]), duration=duration)


def test_example_robot_data_is_there():
    """The others would not fail without it, they would not run: say so."""
    assert (ROBOTS / ARMS["panda"][0]).is_file(), f"example-robot-data is not in {ROBOTS}"


@pytest.mark.parametrize("name", list(ARMS))
def test_a_vendors_arm_is_taken_as_written_and_runs_within_its_limits(name, tmp_path):
    relative, expected = ARMS[name]
    plant, run = run_as_given(tmp_path, relative, duration=0.1)
    body = plant.body
    if expected is not None:
        assert list(body.names) == expected
    # Untuned, the default gains may not hold an arm against its gravity: a joint's following
    # error may trip its fault (torque off), which is the safe outcome. Nothing may blow up.
    assert np.isfinite(run.x).all() and np.isfinite(run.v).all()
    # no command past the URDF's effort limit, each joint's u_max
    limits = np.array([joint.effort for joint in body.joints])
    assert np.all(np.abs(run.u) <= limits), name


def test_an_arms_joint_states_hold_its_locked_joints_for_the_viewers(tmp_path):
    """robot_state_publisher places a link only from its joint's position in joint_states.

    The Panda's fingers, coupled by <mimic>, are locked at 0: without them RViz and Foxglove
    showed the arm without its hand. They come after the driven joints, and state_joints
    still orders the message as the user asks.
    """
    values = arm.load(params_file(tmp_path, ROBOTS / ARMS["panda"][0]))["plant"]
    body = arm.body(values)
    fingers = ["panda_finger_joint1", "panda_finger_joint2"]
    assert list(body.locked) == fingers
    assert arm.state_joints(values, body) == ARMS["panda"][1] + fingers
    chosen = ["panda_finger_joint1", *ARMS["panda"][1]]
    assert arm.state_joints({**values, "state_joints": chosen}, body) == chosen


# Those of example-robot-data's URDFs the plant refuses, and why: each for a reason of its own.
REFUSED = {
    "allegro_hand_description/urdf/allegro_left_hand.urdf": "without a dot",    # joint_0.0
    "allegro_hand_description/urdf/allegro_right_hand.urdf": "without a dot",
    "hector_description/robots/quadrotor_base.urdf": "no actuated joint",
    "iris_description/robots/iris_simple.urdf": "no actuated joint",
    "icub_description/robots/icub.urdf": "move no mass in some direction",
    "romeo_description/urdf/romeo_laas_small.urdf": "negative principal moment",
    "ur_description/urdf/ur3.urdf": "not a valid URDF",                # no robot name
}


def test_every_urdf_of_example_robot_data_is_taken_or_refused_with_its_reason(tmp_path):
    """62 of 69 taken; the old checks took 16."""
    refused = {}
    found = sorted(ROBOTS.rglob("*.urdf"))
    for path in found:
        try:
            arm.plant(arm.load(params_file(tmp_path, path))["plant"])
        except (RobotDescriptionError, ValueError) as error:
            refused[str(path.relative_to(ROBOTS))] = str(error)
    assert sorted(refused) == sorted(REFUSED), f"{len(found) - len(refused)} of {len(found)}"
    for relative, reason in REFUSED.items():
        assert reason in refused[relative], (relative, refused[relative])


def test_a_part_fixed_to_the_ground_is_not_checked():
    """Tiago's antennas have an inertia no body has; they sit on the base, which never moves."""
    body = RigidBody((ROBOTS / "tiago_description/robots/tiago_no_hand.urdf").read_text())
    assert "arm_1_joint" in body.names


@pytest.mark.parametrize("relative, reason", [
    # its head and neck links are point masses: the neck moves nothing in some direction
    ("icub_description/robots/icub.urdf",
     "move no mass in some direction: the mass matrix is singular"),
    # a moving body with a negative principal moment, merged from its links
    ("romeo_description/urdf/romeo_laas_small.urdf",
     "that joint 'LHipPitch_joint' moves have an inertia with a negative principal moment"),
], ids=["icub", "romeo_laas_small"])
def test_a_vendors_robot_the_plant_cannot_integrate_is_refused_naming_the_joints(relative,
                                                                                reason):
    with pytest.raises(RobotDescriptionError, match=reason) as refused:
        RigidBody((ROBOTS / relative).read_text())
    if "icub" in relative:
        assert "neck_yaw" in str(refused.value) and "armature" in str(refused.value)


HUMAN = "human_description/robots/human.urdf"


# 36 joints in many sub-steps: 3 s with numba, minutes of pure Python without it (make colcon)
@pytest.mark.slow
def test_a_falling_humanoid_is_integrated_in_halved_sub_steps_never_to_nan(tmp_path):
    """Check that a human model under the untuned default law stays finite.

    Its joints fault (torque off) and its limbs fall and swing. In some sub-steps Newton did
    not converge, as the Jacobian leaves the rigid body's linearisation out, and the state went
    NaN at 0.515 s (after 219 s of wall time, every stage at its iteration limit). Such a
    sub-step is now done as two halves.
    """
    plant, run = run_as_given(tmp_path, HUMAN, duration=0.6)
    assert np.isfinite(run.x).all() and np.isfinite(run.v).all()
    assert plant.halvings > 0


@pytest.mark.slow
def test_a_sub_step_that_halving_cannot_save_ends_the_run_with_the_reason(tmp_path,
                                                                         monkeypatch):
    monkeypatch.setattr(arm_plant, "MAX_HALVINGS", 0)
    with pytest.raises(arm_plant.IntegrationError, match="does not converge at t = .* s even "
                       "in sub-steps of .*lower max_substep"):
        run_as_given(tmp_path, HUMAN, duration=0.6)
