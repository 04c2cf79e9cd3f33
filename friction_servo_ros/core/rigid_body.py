# SPDX-License-Identifier: Apache-2.0
"""A robot's rigid-body dynamics from its URDF, by Pinocchio: read once, checked, one place.

    M(q) q'' + C(q, q') q' + g(q) = tau - f                                   (the arm of (1))

The URDF text is all a node hands over (``robot_description``); joint names, their order,
limits and the links' inertia come from it here and nowhere else. Pinocchio (Carpentier et al.
2019) computes the dynamics: recursive Newton-Euler for tau, the composite-rigid-body
algorithm for M, and the joint-torque regressor Y with tau = Y(q, q', q'') pi for the links'
inertial parameters pi (ten per link: m, m c, the inertia at the joint frame).

The Slotine-Li term M(q) a + C(q, q') w + g(q) that the lifted law needs has the Christoffel
C, whose C(q, v) w is symmetric in v and w. Polarising h(v) = C(q, v) v gives
C(q, v) w = (h(v + w) - h(v - w)) / 4, so the term is RNEA(q, 0, a) + (RNEA(q, v + w, 0) -
RNEA(q, v - w, 0)) / 4 (gravity cancels in the difference), and its regressor the same
combination of Y: three calls of what Pinocchio has, no Coriolis matrix to form.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from types import ModuleType
from typing import Any
import xml.etree.ElementTree as ElementTree

import numpy as np

# Pinocchio takes a quarter of a second to import, and every node imports this module's
# constants (parameters.py); it comes in with the first robot read.
pin: Any = None

# A moving body's principal moments may fall below 0 by this much of the largest, plus the
# floor (kg m^2): a URDF's rounding, and a frame link's inertia of 0 written with a residue.
INERTIA_ROUNDING = 1e-6
INERTIA_FLOOR = 1e-12
# M(q)'s largest eigenvalue over its smallest, at most: past it, solving for q'' loses all but
# a few of a double's digits (an iCub's neck: 1.5e17).
MAX_MASS_CONDITION = 1e12


def _pinocchio() -> ModuleType:
    global pin
    if pin is None:
        import pinocchio
        pin = pinocchio
    return pin

# What the plant integrates: one coordinate per joint. A continuous joint's is its angle, which
# Pinocchio's configuration holds as (cos q, sin q).
SUPPORTED_TYPES = ("revolute", "continuous", "prismatic", "fixed")
INERTIAL_PARAMETERS = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
STANDARD_GRAVITY = 9.80665      # m/s^2, along -z of the URDF's root


class RobotDescriptionError(ValueError):
    """A URDF this plant cannot take; the message says which element and why."""


@dataclass(frozen=True)
class Joint:
    """One actuated joint as the URDF gives it."""

    name: str
    type: str           # revolute, continuous or prismatic
    effort: float       # the URDF's effort limit, N m or N; inf where it gives none
    velocity: float     # rad/s or m/s; inf where it gives none
    lower: float        # position limits; -inf, inf for a continuous joint
    upper: float
    # the URDF's <dynamics friction damping>: the plant does not simulate them (each joint's
    # friction is its own LuGre model), and says so
    friction: float = 0.0
    damping: float = 0.0


@dataclass(frozen=True)
class _Checked:
    """What one pass over a URDF's XML found, besides what Pinocchio reads."""

    robot: ElementTree.Element
    types: dict[str, str]                           # each joint's URDF type
    mimics: dict[str, str]                          # each mimic joint's leader
    dynamics: dict[str, tuple[float, float]]        # <dynamics friction damping>, where given
    coupled: frozenset[str]                         # joined by <mimic>: leaders and followers


def _check_urdf(text: str) -> _Checked:
    """Refuse what the plant cannot integrate, naming the element."""
    try:
        robot = ElementTree.fromstring(text)
    except ElementTree.ParseError as error:
        raise RobotDescriptionError(f"the robot description is not XML: {error}") from None
    if robot.tag != "robot":
        raise RobotDescriptionError(f"the robot description's root is <{robot.tag}>, "
                                    "not a URDF's <robot>")
    # urdfdom skips elements it does not know: a xacro file would be built without its
    # macros and includes, a part of the robot. xacro's output keeps only the namespace.
    unexpanded = next((e.tag.split("}")[1] for e in robot.iter()
                       if e.tag.startswith("{") and "xacro" in e.tag.split("}")[0]), None)
    if unexpanded:
        raise RobotDescriptionError(
            f"the robot description is xacro, not URDF yet (<xacro:{unexpanded}>): expand it "
            "first, `xacro my_arm.urdf.xacro > my_arm.urdf`, as robot_state_publisher's "
            "launch files do")
    types: dict[str, str] = {}
    mimics: dict[str, str] = {}
    dynamics: dict[str, tuple[float, float]] = {}
    # The robot's own children only: <transmission> and <ros2_control> name joints in <joint>
    # elements of their own, as every URDF generated for ros2_control or Gazebo has them.
    for joint in robot.findall("joint"):
        name, kind = joint.get("name", ""), joint.get("type", "")
        types[name] = kind
        if kind not in SUPPORTED_TYPES:
            raise RobotDescriptionError(
                f"joint {name!r} is {kind!r}: the arm's plant takes "
                f"{', '.join(SUPPORTED_TYPES)} joints (a fixed one joins its links)")
        mimic = joint.find("mimic")
        if mimic is not None:
            mimics[name] = mimic.get("joint", "")
        described = joint.find("dynamics")
        if described is not None:
            try:
                dynamics[name] = (float(described.get("friction", 0.0)),
                                  float(described.get("damping", 0.0)))
            except ValueError:
                raise RobotDescriptionError(f"joint {name!r}: <dynamics> friction and damping "
                                            "must be numbers") from None
    for link in robot.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        name = link.get("name", "")
        try:
            mass = float(inertial.find("mass").get("value"))  # type: ignore[union-attr, arg-type]
            i = inertial.find("inertia")
            ixx, ixy, ixz, iyy, iyz, izz = (float(i.get(k))  # type: ignore[union-attr, arg-type]
                                            for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))
        except (AttributeError, TypeError, ValueError):
            raise RobotDescriptionError(f"link {name!r}: <inertial> needs a <mass value> and "
                                        "an <inertia> with all six entries") from None
        # A vendor's URDF gives its frames (a flange, a massless root) mass 0 and inertia 0, a
        # sensor a point mass, a finger a thin rod, and some links moments that break the
        # triangle inequality: Pinocchio takes them all. What the integration needs, that the
        # bodies the joints move have no negative moment, is checked on them (RigidBody).
        if not (math.isfinite(mass) and mass >= 0):
            raise RobotDescriptionError(f"link {name!r} has mass {mass}: a link's mass "
                                        "must be 0 or more")
        if not all(map(math.isfinite, (ixx, ixy, ixz, iyy, iyz, izz))):
            raise RobotDescriptionError(f"link {name!r}: its inertia must be finite")
    return _Checked(robot, types, mimics, dynamics, frozenset(mimics) | set(mimics.values()))


def braked(text: str, positions: dict[str, float]) -> str:
    """Return the URDF ``text`` with the joints of ``positions`` held there, as on their brakes.

    Each becomes a fixed joint whose origin takes in its motion: a revolute or continuous
    joint's rotation about its axis by its angle, a prismatic one's travel along it. The arm
    that is left moves as the whole one does with those joints braked, coupling and all
    (identify drives one joint so, the others braked, as one does on a real arm).
    """
    from scipy.spatial.transform import Rotation
    checked = _check_urdf(text)
    robot, types = checked.robot, checked.types
    unknown = [name for name in positions if types.get(name) not in ("revolute", "continuous",
                                                                        "prismatic")]
    if unknown:
        raise RobotDescriptionError(f"no moving joint {unknown} in the robot description to "
                                    "brake")
    for joint in robot.findall("joint"):
        name = joint.get("name", "")
        if name not in positions:
            continue
        origin = joint.find("origin")
        if origin is None:
            origin = ElementTree.SubElement(joint, "origin")
        xyz, rpy = ([float(c) for c in origin.get(key, "0 0 0").split()] for key in ("xyz", "rpy"))
        axis_element = joint.find("axis")
        axis = np.array([float(c) for c in (axis_element.get("xyz", "1 0 0")
                                            if axis_element is not None else "1 0 0").split()])
        axis /= np.linalg.norm(axis)
        frame = Rotation.from_euler("xyz", rpy)     # URDF rpy: fixed axes x, then y, then z
        if types[name] == "prismatic":
            xyz = list(np.asarray(xyz) + frame.apply(axis * positions[name]))
        else:
            rpy = list((frame * Rotation.from_rotvec(axis * positions[name])).as_euler("xyz"))
        origin.set("xyz", " ".join(repr(float(c)) for c in xyz))
        origin.set("rpy", " ".join(repr(float(c)) for c in rpy))
        joint.set("type", "fixed")
        for moving in ("axis", "limit", "dynamics", "safety_controller", "calibration"):
            for element in joint.findall(moving):
                joint.remove(element)
    return ElementTree.tostring(robot, encoding="unicode")


def _build(text: str):
    """Return Pinocchio's model of ``text``, and what the check found.

    A mimic joint is built as a joint of its own (Pinocchio's default), to be locked.
    """
    checked = _check_urdf(text)
    _pinocchio()
    try:
        return pin.buildModelFromXML(text), checked
    except (ValueError, RuntimeError) as error:
        # urdfdom has written its reason (the element and line) to stderr already
        raise RobotDescriptionError(f"the robot description is not a valid URDF: {error}") \
            from None


class RigidBody:
    """The dynamics of a URDF's actuated joints, with gravity and a payload at the last link.

    Parameters
    ----------
    description
        The URDF text (what ``robot_description`` carries).
    joints
        The joints to actuate, in the order the caller uses; by default the URDF's actuated
        joints in its tree order, those coupled by <mimic> left out. Joints left out are
        locked at zero.
    gravity
        Its magnitude, m/s^2, along -z of the root link; 0 for none.
    armature
        Each joint's reflected rotor inertia (kg m^2, or kg for a prismatic joint), added to
        M's diagonal: a geared joint's motor side, which a URDF does not describe. One value
        for all joints or one per joint.
    """

    def __init__(self, description: str, joints: list[str] | None = None,
                 gravity: float = STANDARD_GRAVITY, armature=0.0):
        full, checked = _build(description)
        types, mimics = checked.types, checked.mimics
        self.description = description      # the URDF text, as robot_description carries it
        actuated = [full.names[j] for j in range(1, full.njoints)]
        if not actuated:
            raise RobotDescriptionError("the robot description has no actuated joint")
        # by default the joints a controller can drive: a gripper's mimic-coupled fingers are
        # left locked, as a Panda's are for its seven arm joints
        joints = list(joints) if joints else [
            name for name in actuated if name not in checked.coupled]
        missing = [name for name in joints if name not in actuated]
        if missing or len(set(joints)) != len(joints):
            raise RobotDescriptionError(
                f"joints {joints} must be distinct actuated joints of the robot description, "
                f"which has {actuated}" + (f"; it lacks {missing}" if missing else ""))
        coupled = [name for name in joints if name in checked.coupled]
        if coupled:
            pairs = ", ".join(f"{a} mimics {b}" for a, b in mimics.items())
            raise RobotDescriptionError(
                f"joints {coupled} are coupled by <mimic> ({pairs}): a coupled joint has no "
                "actuator of its own; leave them out with `joints` (they are then locked at 0)")
        # at 0, Pinocchio's neutral: still the robot's joints, which a viewer needs to place
        # every link (robot_state_publisher leaves a link of a joint it is not given out)
        self.locked = tuple(name for name in actuated if name not in joints)
        locked = [full.getJointId(name) for name in self.locked]
        self.model = (pin.buildReducedModel(full, locked, pin.neutral(full)) if locked
                      else full)
        self.data = self.model.createData()
        self.names = tuple(joints)
        # where each of ``joints`` sits in Pinocchio's q and q' (its tree order)
        ids = [self.model.getJointId(name) for name in joints]
        self._idx_q = np.array([self.model.joints[i].idx_q for i in ids])
        self._idx_v = np.array([self.model.joints[i].idx_v for i in ids])
        self._continuous = np.array([types[name] == "continuous" for name in joints])
        self._identity = (not self._continuous.any()
                          and np.array_equal(self._idx_v, np.arange(len(ids))))
        self.size = len(joints)
        self.joints = tuple(self._joint(name, types[name], i,
                                        checked.dynamics.get(name, (0.0, 0.0)))
                            for name, i in zip(joints, ids))
        self.gravity = gravity
        armature = np.broadcast_to(np.asarray(armature, dtype=float), (self.size,))
        if not (np.all(np.isfinite(armature)) and np.all(armature >= 0)):
            raise ValueError(f"armature must be finite and >= 0, got {list(armature)}")
        self.model.armature[self._idx_v] = armature
        self.armature = armature.copy()
        self._links = [self.model.inertias[i].copy() for i in range(self.model.njoints)]
        self._tip = max(range(self.model.njoints), key=self._depth)
        # the payload sits at the origin of the last link the URDF hangs on the last joint (a
        # flange or tool0 frame, joined to it by fixed joints)
        bodies = [f for f in self.model.frames
                  if f.parentJoint == self._tip and f.type == pin.FrameType.BODY]
        self._flange = bodies[-1].placement.translation.copy() if bodies else np.zeros(3)
        self.payload_mass = 0.0
        self._check_bodies()
        moments, directions = np.linalg.eigh(self.mass_matrix(np.zeros(self.size)))
        if not moments[0] > moments[-1] / MAX_MASS_CONDITION:
            # an iCub's neck: its head and neck links are point masses, of inertia 0
            share = np.abs(directions[:, 0])
            most = [joints[i] for i in np.argsort(share)[::-1] if share[i] > 0.1]
            raise RobotDescriptionError(
                f"joints {most} move no mass in some direction: the mass matrix is singular "
                f"({moments[0]:.3g} against {moments[-1]:.3g} at q = 0); give them an "
                "armature, or leave them out with `joints`")

    def _check_bodies(self) -> None:
        """Refuse a moving body with a negative principal moment: M(q) may then be indefinite.

        A body is the links a joint moves, joined by fixed joints and locked ones, as Pinocchio
        merges them; a part fixed to the ground never moves and is not checked.
        """
        for i in range(1, self.model.njoints):
            moments = np.linalg.eigvalsh(self.model.inertias[i].inertia)
            if moments[0] < -(INERTIA_ROUNDING * abs(moments).max() + INERTIA_FLOOR):
                links = [f.name for f in self.model.frames
                         if f.parentJoint == i and f.type == pin.FrameType.BODY]
                raise RobotDescriptionError(
                    f"the links {links} that joint {self.model.names[i]!r} moves have an "
                    f"inertia with a negative principal moment ({moments[0]:.3g} kg m^2 about "
                    "their centre of mass): no rigid body's, and the mass matrix may lose "
                    "its definiteness")

    def _depth(self, joint: int) -> int:
        depth = 0
        while joint:
            joint, depth = self.model.parents[joint], depth + 1
        return depth

    def _joint(self, name: str, kind: str, i: int, dynamics: tuple[float, float]) -> Joint:
        m = self.model
        v, q = m.joints[i].idx_v, m.joints[i].idx_q
        bounded = kind != "continuous"
        return Joint(name, kind, float(m.effortLimit[v]), float(m.velocityLimit[v]),
                     float(m.lowerPositionLimit[q]) if bounded else -math.inf,
                     float(m.upperPositionLimit[q]) if bounded else math.inf, *dynamics)

    @property
    def gravity(self) -> float:
        return -float(self.model.gravity.linear[2])

    @gravity.setter
    def gravity(self, value: float) -> None:
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"gravity must be finite and >= 0 (m/s^2), got {value}")
        self.model.gravity.linear = np.array([0.0, 0.0, -float(value)])

    def set_payload(self, mass: float) -> None:
        """Put a point mass of ``mass`` kg at the origin of the last link."""
        if not (math.isfinite(mass) and mass >= 0):
            raise ValueError(f"payload.mass must be finite and >= 0 (kg), got {mass}")
        point = pin.Inertia(float(mass), self._flange, np.zeros((3, 3)))
        self.model.inertias[self._tip] = self._links[self._tip] + point
        self.payload_mass = float(mass)

    # --- the configuration: the plant's one coordinate per joint, Pinocchio's q -------------
    def configuration(self, q) -> np.ndarray:
        """Pinocchio's q for the joints' coordinates ``q`` (in ``names`` order)."""
        q = np.asarray(q, dtype=float)
        if self._identity:
            return q
        out = pin.neutral(self.model)
        for k, (iq, continuous) in enumerate(zip(self._idx_q, self._continuous)):
            if continuous:
                out[iq], out[iq + 1] = math.cos(q[k]), math.sin(q[k])
            else:
                out[iq] = q[k]
        return out

    def _tangent(self, v) -> np.ndarray:
        if self._identity:
            return np.asarray(v, dtype=float)
        out = np.zeros(self.model.nv)
        out[self._idx_v] = v
        return out

    def _ours(self, tau) -> np.ndarray:
        return tau if self._identity else tau[self._idx_v]

    # --- dynamics ------------------------------------------------------------------------
    def rnea(self, q, v, a) -> np.ndarray:
        """``inverse_dynamics`` into Pinocchio's buffer, which its next call overwrites.

        For the integrator's inner loop, where a copy per call is a fifth of the cost.
        """
        if self._identity:
            return pin.rnea(self.model, self.data, q, v, a)
        return pin.rnea(self.model, self.data, self.configuration(q), self._tangent(v),
                        self._tangent(a))[self._idx_v]

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """Tau = M(q) a + C(q, v) v + g(q), by RNEA."""
        return np.array(self.rnea(np.asarray(q, dtype=float), np.asarray(v, dtype=float),
                                  np.asarray(a, dtype=float)))

    def holding_torque(self, q, v, period: float = 0.0) -> np.ndarray:
        """C(q, v) v + g(q): the torque that keeps the motion (q, v) from accelerating.

        A torque-controlled arm's own gravity compensation adds such a term to the command.
        Held over the next ``period`` s, as a sampled command is, it is taken where the joints
        are half-way through it, q + v period / 2: at the sample itself it lags by half a
        period, and a joint sliding through gravity at 1 rad/s read its friction 0.5 % low.
        """
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        return self.inverse_dynamics(q + 0.5 * period * v, v, np.zeros(self.size))

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """Q'' = M(q)^-1 (tau - C(q, v) v - g(q)), by the articulated-body algorithm."""
        if self._identity:
            return pin.aba(self.model, self.data, q, v, tau).copy()
        return np.linalg.solve(self.mass_matrix(q), tau - self.rnea(q, v, np.zeros(self.size)))

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) (Pinocchio's Python crba fills both triangles)."""
        m = pin.crba(self.model, self.data, self.configuration(q))
        return m.copy() if self._identity else m[np.ix_(self._idx_v, self._idx_v)]

    def energy(self, q, v) -> float:
        """Kinetic plus potential energy, J (the potential's zero at the root's height)."""
        qp, vp = self.configuration(q), self._tangent(v)
        return float(pin.computeKineticEnergy(self.model, self.data, qp, vp)
                     + pin.computePotentialEnergy(self.model, self.data, qp))

    def slotine_li(self, q, v, w, a) -> np.ndarray:
        """M(q) a + C(q, v) w + g(q), with the Christoffel C (see the module's text)."""
        qp, m, d = self.configuration(q), self.model, self.data
        v, w, a = self._tangent(v), self._tangent(w), self._tangent(a)
        zero = np.zeros(m.nv)
        tau = pin.rnea(m, d, qp, zero, a).copy()
        tau += 0.25 * (pin.rnea(m, d, qp, v + w, zero) - pin.rnea(m, d, qp, v - w, zero))
        return self._ours(tau)

    def slotine_li_regressor(self, q, v, w, a) -> np.ndarray:
        """Y with slotine_li(q, v, w, a) = Y pi + armature a, pi the links' (n, 10 L).

        The armature is no link's parameter: a known motor side, outside the regressor.
        """
        qp, m, d = self.configuration(q), self.model, self.data
        v, w, a = self._tangent(v), self._tangent(w), self._tangent(a)
        zero = np.zeros(m.nv)
        y = pin.computeJointTorqueRegressor(m, d, qp, zero, a).copy()
        y += 0.25 * pin.computeJointTorqueRegressor(m, d, qp, v + w, zero)
        y -= 0.25 * pin.computeJointTorqueRegressor(m, d, qp, v - w, zero)
        return y if self._identity else y[self._idx_v]

    def inertial_parameters(self) -> np.ndarray:
        """Pi of every link as the model holds them now (payload included), (10 L,)."""
        return np.concatenate([self.model.inertias[i].toDynamicParameters()
                               for i in range(1, self.model.njoints)])

    @property
    def payload_columns(self) -> slice:
        """Where the last link's ten parameters sit in pi and in Y's columns."""
        start = 10 * (self._tip - 1)
        return slice(start, start + 10)
