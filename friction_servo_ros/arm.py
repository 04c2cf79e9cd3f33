# SPDX-License-Identifier: Apache-2.0
"""A robot arm from a --params-file: its URDF read once, its plant, its laws, its references.

The file is a ROS 2 one (config/ur5.yaml): ``robot_description`` or
``robot_description_file`` under ``/**``, the plant's, controller's and trajectory's values
over their own tables and the arm's (parameters.TABLES), each joint's under its name. The
joints and their order are the URDF's actuated ones unless ``joints`` names them.
"""
from __future__ import annotations

from dataclasses import replace
import math

from . import parameters as P
from .core.arm_law import ArmLaws, DynamicsConfig
from .core.arm_plant import ArmPlant, Payload
from .core.disturbance import MeasurementNoise
from .core.joint_group import JointLaws
from .core.rigid_body import RigidBody, RobotDescriptionError
from .resources import config_file, read_description

DESCRIPTION_NAMES = ("robot_description", "robot_description_file")


def described(values: dict) -> bool:
    """Whether a node's values describe a robot arm (a URDF) rather than independent axes."""
    return any(values.get(name) for name in DESCRIPTION_NAMES)


def description(values: dict) -> str:
    """Return the URDF text of ``values``: robot_description, else robot_description_file."""
    if values.get("robot_description"):
        return values["robot_description"]
    if values.get("robot_description_file"):
        source = values["robot_description_file"]
        if "://" not in source and not source.startswith("/"):
            source = str(config_file(source))    # a bare name: a shipped file, as --params-file
        return read_description(source)
    raise RobotDescriptionError("an arm needs robot_description (the URDF text) or "
                                "robot_description_file")


def load(path) -> dict[str, dict]:
    """Read an arm's --params-file: {plant, controller, trajectory: values}.

    Every node's values carry the URDF text (``robot_description``) and the joints.
    """
    shared, by_node = P.read_sections(path)
    given = {**shared, **by_node.get("plant", {})}
    text = description(given)
    joints = list(given.get("joints") or []) or list(RigidBody(text).names)
    values = P.load_params_file(path, joints=joints)
    for node in ("plant", "controller"):
        values[node]["robot_description"] = text
    for node in ("plant", "controller", "trajectory"):
        P.validate(P.TABLES[node], values[node])
    return values


def load_params(path) -> dict[str, dict]:
    """Read a --params-file: an arm's as ``load`` reads it (its URDF's joints), else as ROS."""
    shared, by_node = P.read_sections(path)
    if described({**shared, **by_node.get("plant", {})}):
        return load(path)
    return P.load_params_file(path)


def body(values: dict) -> RigidBody:
    """Return the rigid body of a node's values: its joints, gravity and armature."""
    joints = P.joint_names(values)
    armature = [P.joint_values(values, joint).get("armature", 0.0) for joint in joints]
    return RigidBody(description(values), joints, values.get("gravity", P.STANDARD_GRAVITY),
                     armature)


def state_joints(values: dict, body: RigidBody) -> list[str]:
    """Return the joints of an arm's joint_states: ``state_joints``, else every joint of the URDF.

    The locked ones (at 0) come after ``joints``: robot_state_publisher places a link only
    from its joint's position, and a Panda's fingers would be missing from the view.
    """
    if values.get("state_joints"):
        return P.joint_order(values, "state_joints")
    return [*P.joint_names(values), *body.locked]


def plant(values: dict) -> ArmPlant:
    """Return the arm's plant: the URDF's rigid body, each joint's LuGre friction."""
    configs = P.per_joint(P.plant_config, values)
    extras = [joint for joint, config in zip(P.joint_names(values), configs)
              if not config.disturbance.is_zero or config.noise != MeasurementNoise()
              or config.fc_drift]
    if extras:
        raise ValueError(f"the arm's plant has no disturbance, measurement noise or fC drift "
                         f"yet; joints {extras} set some")
    models = {config.friction_model for config in configs}
    if models != {"lugre"}:
        raise ValueError(f"the arm's plant integrates LuGre joints; friction.model "
                         f"{sorted(models - {'lugre'})} is not supported on an arm (a static "
                         "model's stick rule is per axis)")
    v = {**P.defaults(P.TABLES["plant"]), **values}
    position = [P.joint_values(v, joint)["initial_position"] for joint in P.joint_names(v)]
    return ArmPlant(body(v), [config.friction for config in configs],
                    max_substep=v["max_substep"],
                    payload=Payload(v["payload.mass"], v["payload.start"]), position=position)


def laws(values: dict) -> ArmLaws:
    """Return each joint's law with the rigid-body term of ``dynamics``.

    A joint's ``u_max`` of 0 (none given) is its URDF effort limit, where the URDF has one.
    """
    v = {**P.defaults(P.TABLES["controller"]), **values}
    arm = body(v)
    joint_laws = []
    for joint in arm.joints:
        own = P.joint_values(v, joint.name)
        # before the law is built: on the wall clock a u_max of 0 is refused
        if own["u_max"] == 0.0 and math.isfinite(joint.effort) and joint.effort > 0:
            own["u_max"] = joint.effort
        config, regressor = P.controller(own)
        if v["dynamics"] != "none":
            config = replace(config, mass_term=False)
        joint_laws.append((config, regressor))
    dynamics = DynamicsConfig(mode=v["dynamics"], adapt=v["dynamics.adapt"],
                              gamma=tuple(v["dynamics.gamma"]),
                              normalized=any(c.adaptation == "normalized" for c, _ in joint_laws))
    return ArmLaws(JointLaws(joint_laws), arm, dynamics)


def controller_laws(values: dict, running: bool = False):
    """Return the laws of the controller's ``values``: a robot's ArmLaws, else each joint's.

    The joints' (config, regressor) pairs are what validation builds: a JointLaws of them is
    made to run (``running``). A robot's laws are built whole, with its rigid body.
    """
    if described(values):
        return laws(values)
    per_joint = P.per_joint(P.controller, values)
    return JointLaws(per_joint) if running else per_joint


def references(values: dict) -> list:
    """Return each joint's reference profile."""
    return P.per_joint(P.trajectory, values)
