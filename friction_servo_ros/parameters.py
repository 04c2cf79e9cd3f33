# SPDX-License-Identifier: Apache-2.0
"""Every parameter of the three nodes, declared once: name, type, default, range, description.

In the spirit of generate_parameter_library's YAML: the nodes declare and validate from these
tables, the offline study builds the same core objects from the same values, the manual's
parameter page (doc/parameters.md) is generated from them, and the tests check config/*.yaml
against them. Defaults that come from the paper are taken from the named defaults of the core,
so each number is written once. No ROS import here.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
import math
from pathlib import Path

import yaml

from .core.arm_law import ADAPT
from .core.arm_law import DYNAMICS as DYNAMICS_MODES
from .core.controller import (
    ADAPTATIONS,
    ENGAGE_DURATION,
    FOLLOWING_ERROR_LIMIT,
    JOIN_SPEED,
    ROBUST_TERMS,
    SATURATION_TIMEOUT,
    ControllerConfig,
)
from .core.disturbance import Disturbance, MeasurementNoise
from .core.force_profile import ForceProfile
from .core.friction import MODEL_NAMES, FrictionCoefficients
from .core.model_compensation import FEEDFORWARD_VELOCITIES, LAWS, ModelCompensation
from .core.pairing import OTHER_CLOCK
from .core.plant import PlantConfig
from .core.regressors import BASIS_TERMS, NAMED_SETS, RBF_WIDTH_SQ, Regressor
from .core.rigid_body import STANDARD_GRAVITY
from .core.trajectory import PROFILES, ConstantVelocitySweep, Quintic, Sinusoid

DOUBLE, INTEGER, STRING, BOOL, DOUBLES, STRINGS = ("double", "integer", "string", "bool",
                                                   "double_array", "string_array")
INF = math.inf


@dataclass(frozen=True)
class Parameter:
    name: str
    type: str
    default: object
    description: str
    low: float = -INF              # inclusive range of a number (each entry of an array)
    high: float = INF
    choices: tuple = ()            # allowed strings (each entry of a string array)
    read_only: bool = False        # fixed at start-up: a live change makes no sense
    positive: bool = False         # strictly > low
    per_joint: bool = False        # each joint of a group may have its own, <joint>.<name>

    def coerce(self, value):
        """Return ``value`` as this parameter's type where that loses nothing.

        An integer given for a double (``k1:=10``, ``ros2 param set /controller k1 80``,
        ``k1: 10`` in a YAML file) is that number as a double, and so is each integer of a
        double array. Anything else, booleans and strings included, is returned as it is for
        ``check`` to refuse.
        """
        def number(item):
            return float(item) if isinstance(item, int) and not isinstance(item, bool) else item
        if self.type == DOUBLE:
            return number(value)
        if self.type == DOUBLES and isinstance(value, (list, tuple)):
            return [number(item) for item in value]
        return value

    def check(self, value) -> None:
        """Raise ValueError naming the limit when ``value`` is not allowed (after ``coerce``)."""
        items = value if self.type in (DOUBLES, STRINGS) else [value]
        if self.type in (DOUBLES, STRINGS) and not isinstance(value, (list, tuple)):
            raise ValueError(f"{self.name} must be a list, got {value!r}")
        for item in items:
            if self.type in (DOUBLE, INTEGER, DOUBLES):
                wanted = int if self.type == INTEGER else float
                if isinstance(item, bool) or not isinstance(item, wanted):
                    raise ValueError(
                        f"{self.name} must be {'an integer' if wanted is int else 'a number'}"
                        f", got {item!r}"
                    )
                if not math.isfinite(item):
                    raise ValueError(f"{self.name} must be finite, got {item}")
                if item < self.low or item > self.high or (self.positive and item <= self.low):
                    raise ValueError(f"{self.name} = {item} is outside {self.range_text()}")
            elif self.type == BOOL and not isinstance(item, bool):
                raise ValueError(f"{self.name} must be true or false, got {item!r}")
            elif self.type in (STRING, STRINGS) and not isinstance(item, str):
                raise ValueError(f"{self.name} must be a string, got {item!r}")
            elif self.choices and item not in self.choices:
                raise ValueError(f"{self.name} = {item!r} is not one of {', '.join(self.choices)}")

    def range_text(self) -> str:
        """Return the limits in words; empty when there are none (a bool, a free string, ...)."""
        if self.choices:
            return "one of " + ", ".join(self.choices)
        if self.type not in (DOUBLE, INTEGER, DOUBLES) or (self.low == -INF and self.high == INF):
            return ""
        low = "(" if self.positive else "["
        return f"{low}{self.low:g}, {self.high:g}]"


def _p(name, type_, default, description, **limits) -> Parameter:
    return Parameter(name, type_, default, description, **limits)


def _per_joint(table: list[Parameter]) -> list[Parameter]:
    """Mark what a joint of a group may set on its own (its axis, its law, its reference)."""
    return [replace(p, per_joint=True) for p in table]


_F = FrictionCoefficients()
_D = Disturbance()
_N = MeasurementNoise()
_PLANT = PlantConfig()
_C = ControllerConfig()
_MC = ModelCompensation()
_SIN, _QUINTIC, _SWEEP = Sinusoid(), Quintic(), ConstantVelocitySweep()
_NONNEG = {"low": 0.0}
_POS = {"low": 0.0, "positive": True}

# Every node: which rclpy executor spins it (run() in nodes/spin.py reads it).
EXECUTOR = _p("executor", STRING, "events", "rclpy executor: events (the C++ "
              "rclpy.experimental.EventsExecutor of Kilted, 1.4 to 1.6x the lockstep throughput "
              "of three processes here) or single (SingleThreadedExecutor; used anyway where "
              "rclpy has no EventsExecutor).",
              choices=("events", "single"), read_only=True)

JOINT_NAME = _p("joint_name", STRING, "axis", "Name of the simulated joint in every message "
                "(without joints).", read_only=True)
COMMON = [
    EXECUTOR,
    _p("rate", DOUBLE, 1000.0, "Control rate in Hz: one state, reference and command per period.",
       low=1.0, high=100000.0, read_only=True),
    _p("lockstep", BOOL, True, "Sim-time lockstep: the plant publishes /clock and advances one "
       "period per command; false runs the plant on a wall-clock timer.", read_only=True),
    JOINT_NAME,
    _p("frame_id", STRING, "axis", "frame_id of the messages' headers.", read_only=True),
]


JOINTS = _p("joints", STRINGS, [], "The joints of a group, each with its own axis, law or "
            "reference: every parameter marked per joint is then also declared as "
            "<joint>.<name> for each (j2.k1, j2.friction.fc), which starts at the plain <name>'s "
            "value and is the one changed live; the plain names are the joints' defaults, fixed "
            "at start-up. Empty: joint_name alone, with the plain names live.", read_only=True)


def _topic(name, default, what):
    return _p(f"topics.{name}", STRING, default, f"Topic of {what}; remapping works too.",
              read_only=True)


COMMAND_FORMATS = ("joint_state", "float64_multi_array")
COMMAND_FORMAT = _p("command_format", STRING, "joint_state", "Message of the effort command: "
                    "joint_state (sensor_msgs/JointState, stamped: lockstep pairs it with its "
                    "state) or float64_multi_array (std_msgs/Float64MultiArray, one value per "
                    "joint of command_joints, as ros2_control's JointGroupEffortController "
                    "takes; unstamped: lockstep pairs it with the state it follows).",
                    choices=COMMAND_FORMATS, read_only=True)
COMMAND_JOINTS = _p("command_joints", STRINGS, [], "Joints of a float64_multi_array command, "
                    "in the effort controller's order; this joint's entry is the force, the "
                    "others 0. Empty: this joint alone.", read_only=True)
STATE_TOPIC = _topic("state", "joint_states", "the axis state (sensor_msgs/JointState)")
WALL_CLOCK_GC = _p("wall_clock.gc", STRING, "between_ticks", "Without lockstep, when Python's "
                   "garbage collector runs: between_ticks (the start-up's objects frozen, "
                   "automatic collection off, the due collection run right after each plant "
                   "tick or control cycle) or automatic (wherever an allocation triggers it, "
                   "possibly inside one).", choices=("between_ticks", "automatic"),
                   read_only=True)
WALL_CLOCK_PRIORITY = _p("wall_clock.priority", INTEGER, 50, "Without lockstep, the SCHED_FIFO "
                         "real-time priority of the threads on the loop's path (the plant's tick "
                         "and executor threads, the active controller's executor thread, the "
                         "trajectory's timer), 50 as ros2_control's "
                         "thread_priority; 0: the normal scheduler. Refused by the system (no "
                         "rtprio limit): a warning, and the normal scheduler.", low=0, high=99,
                         read_only=True)
COMMAND_TOPIC = _topic("command", "command", "the force command (sensor_msgs/JointState effort)")
REFERENCE_TOPIC = _topic(
    "reference",
    "reference",
    "the reference (trajectory_msgs/JointTrajectory: xd, xd', xd'' per point)",
)

_FRICTION_TEXT = {
    "fc": "Coulomb level fC (6), N", "fs": "static / breakaway level fs (3), (9), (25), N",
    "fv": "viscous coefficient fv (7), (44), N s/m", "fd": "drag coefficient fd (8), N s^2/m^2",
    "fr": "square-root coefficient fr of the LIP model (14), N (s/m)^0.5",
    "ft": "pre-sliding spring ft at zero velocity (5), N/m",
    "vs": "Stribeck velocity x's (9), (25), m/s", "beta": "Stribeck exponent beta of (9)",
    "fs2": "height of the second break of (11)-(12), N",
    "vs2": "width of the second break of (11)-(12), m/s",
    "v10": "velocity offset x'10 of the first break (12), m/s",
    "v20": "velocity offset x'20 of the second break (12), m/s",
    "sigma0": "LuGre bristle stiffness sigma0 (24), N/m",
    "sigma1": "LuGre bristle damping sigma1 (24), N s/m",
}
_POSITIVE_FRICTION = {"vs", "vs2", "beta", "sigma0"}


def _axis_model(mass_text: str, model_text: str) -> list[Parameter]:
    """Declare ``mass``, ``friction.model`` and every ``friction.*`` coefficient.

    The plant simulates them and the model-based laws compensate with them, so an
    identified.yaml sets either.
    """
    return [
        _p("mass", DOUBLE, _PLANT.mass, mass_text, **_POS),
        _p("friction.model", STRING, _PLANT.friction_model, model_text, choices=MODEL_NAMES),
    ] + [
        _p(
            f"friction.{f.name}",
            DOUBLE,
            getattr(_F, f.name),
            _FRICTION_TEXT[f.name] + ".",
            **(
                _POS
                if f.name in _POSITIVE_FRICTION
                else (_NONNEG if f.name not in ("v10", "v20") else {})
            ),
        )
        for f in fields(FrictionCoefficients)
    ]

# --- a robot arm from its URDF (arm.py): the plant's and the controller's, with a robot -------
# Without robot_description(_file) they do nothing.
DESCRIPTION = [
    _p("robot_description", STRING, "", "The robot's URDF text, as robot_state_publisher takes "
       "it. Its actuated joints, in its tree order, are `joints` unless that is given; a "
       "joint's URDF effort limit is its `u_max` unless one is set.", read_only=True),
    _p("robot_description_file", STRING, "", "The URDF as a path, file:// or package:// URI "
       "(through the ament index), where robot_description is empty.", read_only=True),
]
GRAVITY = _p("gravity", DOUBLE, STANDARD_GRAVITY, "A robot's gravity, along -z of its URDF's "
             "root, m/s^2 (0: none); each node's model takes its own.", low=0.0, high=100.0)
ROBOT = DESCRIPTION + [
    GRAVITY,
    _p("armature", DOUBLE, 0.0, "A robot joint's reflected rotor inertia, added to the URDF's "
       "mass matrix (a geared joint's motor side, which a URDF does not describe), kg m^2.",
       low=0.0, high=1000.0, read_only=True, per_joint=True),
]
ARM_PLANT = [
    _p("initial_position", DOUBLE, 0.0, "A robot joint's position at the start of the run, at "
       "rest (the bristles relaxed), rad or m.", read_only=True, per_joint=True),
    _p("payload.mass", DOUBLE, 0.0, "A point mass at a robot's last link's origin (a tool or a "
       "load the controller's model does not know), kg.", low=0.0, high=1000.0),
    _p("payload.start", DOUBLE, 0.0, "When the payload is attached: the first period from "
       "this time of the run on, s.", low=0.0, high=1e6),
]
DYNAMICS = [
    _p("dynamics", STRING, "none", "A robot's rigid-body term beside each joint's law "
       "(arm_law.py): none (each joint's own m^ x''r, the coupling and gravity left to it), "
       "model (M q''r + C q'r + g of the URDF, Slotine & Li) or adaptive (Y pi^ with the "
       "update of (33)).",
       choices=DYNAMICS_MODES),
    _p("dynamics.adapt", STRING, "links", "What dynamics: adaptive learns: links (every link's "
       "ten inertial parameters, from the URDF's) or payload (the last link's additions, "
       "from 0).", choices=ADAPT, read_only=True),
    _p("dynamics.gamma", DOUBLES, [1.0], "diag(Gamma) of the inertial parameters' update: one "
       "value, or ten (m, m cx, m cy, m cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz) for every link.",
       low=0.0, read_only=True),
]
PLANT = COMMON + [
    JOINTS, STATE_TOPIC, COMMAND_TOPIC, COMMAND_FORMAT, COMMAND_JOINTS,
    _p("state_joints", STRINGS, [], "Joints of the published joint_states, in this order, as "
       "a robot's joint_state_broadcaster publishes them: the simulated joint and others at rest "
       "(0). Empty: the simulated joint alone; on an arm, every joint of its URDF, those left out "
       "of joints locked at 0.", read_only=True),
    _topic("friction", "friction", "the true friction force (sensor_msgs/JointState effort)"),
    _p("command_timeout", DOUBLE, 0.5, "Wall time without a command after which the plant "
       "counts a miss and the held command fades; in lockstep it then coasts in real time "
       "(offering its state once per timeout) until a command arrives. On the wall clock also "
       "the longest stall of the machine integrated, as the axis moves on meanwhile, s.",
       low=1e-3, high=60.0),
    _p("command_delay", DOUBLE, _PLANT.command_delay, "The loop's delay, simulated: the "
       "command that answers the state at t_k acts from t_k + command_delay on, the previous "
       "one until then (any delay, several periods too; in lockstep exactly as the offline "
       "core has it). On the wall clock it adds to the real delay, s.", low=0.0, high=10.0,
       read_only=True),
    _p("command_decay", DOUBLE, 0.02, "Time constant with which a held command fades while "
       "commands are missing (sim time), s; 0 holds it unchanged.", **_NONNEG),
    _p("clock_period", DOUBLE, 0.01, "Sim time between /clock messages in lockstep, s; at most "
       "one per cycle. Every message costs each sim-time node a callback, so the clock is "
       "coarser than the cycle by default; stamps carry the exact cycle time.", **_NONNEG,
       read_only=True),
    _p("wait_for_subscribers", INTEGER, 1, "Subscribers the state topic must have before the "
       "run starts, in lockstep or on the wall clock (the controller; 2 with a recorder, so it "
       "misses nothing). On the wall clock, where the trajectory and a viewer subscribe too, "
       "the command topic must also have a publisher (the controller); 0: no wait.",
       low=0, high=100, read_only=True),
    _p("wait_for_nodes", STRINGS, [], "Nodes (name, or /namespace/name) that must be in the "
       "ROS graph before the wall-clock run starts: a viewer, a bridge, a progress watch. Fast "
       "DDS opens a participant's shared-memory port when it first discovers it and may sleep "
       "333 ms there with all the plant's incoming commands held (eProsima/Fast-DDS#6535): "
       "once the run is on, the law faults. Lockstep: unused.", read_only=True),
    _p("wait_for_clock_subscribers", INTEGER, 1, "Subscribers /clock must have before the "
       "lockstep run starts (the trajectory node keeps the reference ahead of /clock; 0 when "
       "a replayed reference drives the run).", low=0, high=100, read_only=True),
    _p("duration", DOUBLE, 0.0, "Sim time after which the plant ends the run and exits, s; "
       "0 runs until stopped.", **_NONNEG),
    _p("wall_clock.timer", STRING, "thread", "Without lockstep, what ticks the plant: thread "
       "(its own thread, sleeping to absolute deadlines t0 + k T) or executor (an rclpy timer, "
       "run between the node's other callbacks).", choices=("thread", "executor"),
       read_only=True),
    WALL_CLOCK_GC, WALL_CLOCK_PRIORITY,
] + _per_joint(_axis_model("Moving mass m of (1), kg.", "Plant friction model (section 2.2).")
               + [
    _p("drift.fc", DOUBLE, _PLANT.fc_drift, "Rate at which the Coulomb level fC drifts over "
       "the run, as temperature moves it: fC(t) = friction.fc + rate t, N/s."),
    _p("zero_velocity_band", DOUBLE, _PLANT.zero_velocity_band,
       "Velocity below which a static-model axis counts as at rest (Karnopp band), m/s.", **_POS),
    _p("max_substep", DOUBLE, _PLANT.max_substep,
       "Longest plant integration sub-step, s; each period takes as many as this needs.",
       low=1e-7, high=1e-2),
    _p("disturbance.constant", DOUBLE, _D.constant, "Constant part of d(t) in (1), N."),
    _p("disturbance.amplitude", DOUBLE, _D.amplitude, "Amplitude of the sinusoid in d(t), N."),
    _p("disturbance.frequency", DOUBLE, _D.frequency, "Frequency of the sinusoid in d(t), Hz.",
       **_NONNEG),
    _p("disturbance.noise_std", DOUBLE, _D.noise_std, "Std of the band-limited noise in d(t), N.",
       **_NONNEG),
    _p("disturbance.noise_bandwidth", DOUBLE, _D.noise_bandwidth,
       "Bandwidth of the disturbance noise, Hz.", **_NONNEG),
    _p("disturbance.seed", INTEGER, _D.seed, "Seed of the disturbance noise.", low=0),
    _p("disturbance.bound", DOUBLE, _D.bound, "Bound b_d on |d(t)|, N; 0 = no clipping.",
       **_NONNEG),
    _p("noise.position_std", DOUBLE, _N.position_std, "Std of position measurement noise, m.",
       **_NONNEG),
    _p("noise.velocity_std", DOUBLE, _N.velocity_std, "Std of velocity measurement noise, m/s.",
       **_NONNEG),
    _p("noise.seed", INTEGER, _N.seed, "Seed of the measurement noise.", low=0),
]) + ROBOT + ARM_PLANT

TRAJECTORY = COMMON + [
    JOINTS,
    REFERENCE_TOPIC,
    STATE_TOPIC,
    WALL_CLOCK_PRIORITY,
    _p(
        "lookahead",
        INTEGER,
        1000,
        "Periods the lockstep reference is published ahead of sim "
        "time, in batches, so the controller never waits for it (it also covers the time this "
        "node needs to discover the plant's /clock); a live change of the reference takes effect "
        "after them.",
        low=1,
        high=1000000,
        read_only=True,
    ),
    _p(
        "wait_for_subscribers",
        INTEGER,
        1,
        "Subscribers the reference must have before the "
        "wall-clock reference starts (the controller; 2 with a recorder), so that the "
        "controller's first cycle meets the reference at its start. Lockstep: unused (the "
        "plant waits).",
        low=0,
        high=100,
        read_only=True,
    ),
    _p(
        "wall_clock.batch",
        INTEGER,
        10,
        "Periods between two wall-clock reference messages; each "
        "holds the points of twice as many periods from the present one, so the controller has "
        "the point of each state. Fewer messages cost the trajectory, the controller and a "
        "recorder less; a live change of the reference applies after the points sent. 1: a "
        "message every period.",
        low=1,
        high=50,
        read_only=True,
    ),  # 100 points a message at most
    _p(
        "start_delay",
        DOUBLE,
        0.5,
        "Wall time between meeting wait_for_subscribers and the start "
        "of the wall-clock reference, s: a subscription the publisher has matched may not yet "
        "have matched the publisher, and drops what comes before. Lockstep: unused.",
        low=0.0,
        high=60.0,
        read_only=True,
    ),
] + _per_joint([
    _p("profile", STRING, "sinusoid", "Reference profile: sinusoid (section 4's), quintic (a "
       "rest-to-rest move) or sweep (constant-velocity levels), each with its own parameters "
       "below.", choices=tuple(PROFILES)),
    _p("sinusoid.amplitude", DOUBLE, _SIN.amplitude, "Amplitude of xd (section 4), m."),
    _p(
        "sinusoid.frequency", DOUBLE, _SIN.frequency, "Frequency of xd (section 4), Hz.", **_NONNEG
    ),
    _p("sinusoid.offset", DOUBLE, _SIN.offset, "Offset of xd, m."),
    _p("sinusoid.phase", DOUBLE, _SIN.phase, "Phase of xd, rad."),
    _p("quintic.start", DOUBLE, _QUINTIC.start, "Start position of the quintic move, m."),
    _p("quintic.end", DOUBLE, _QUINTIC.end, "End position of the quintic move, m."),
    _p("quintic.t0", DOUBLE, _QUINTIC.t0, "Start time of the quintic move, s.", **_NONNEG),
    _p("quintic.duration", DOUBLE, _QUINTIC.duration, "Duration of the quintic move, s.", **_POS),
    _p(
        "sweep.velocities",
        DOUBLES,
        list(_SWEEP.velocities),
        "Velocities held in turn by the constant-velocity sweep, m/s.",
    ),
    _p("sweep.segment", DOUBLE, _SWEEP.segment, "Time each sweep velocity is held at least, s.",
       **_POS),
    _p("sweep.travel", DOUBLE, _SWEEP.travel, "Distance each sweep velocity is held over at "
       "least (a slow level is held longer than sweep.segment to cover it), m.", **_NONNEG),
    _p("sweep.ramp", DOUBLE, _SWEEP.ramp, "Smoothing time of each velocity step, s.", **_POS),
    _p("sweep.start", DOUBLE, _SWEEP.start, "Start position of the sweep, m."),
]) + DESCRIPTION

REGRESSORS = tuple(NAMED_SETS) + ("nn", "custom")

CONTROLLER = (
    COMMON
    + [
        JOINTS,
        STATE_TOPIC,
        REFERENCE_TOPIC,
        COMMAND_TOPIC,
        COMMAND_FORMAT,
        COMMAND_JOINTS,
        WALL_CLOCK_GC,
        WALL_CLOCK_PRIORITY,
        _topic(
            "controller_state",
            "controller_state",
            "every term of the law (sensor_msgs/JointState: name[i] labels position[i])",
        ),
        _p(
            "autostart",
            BOOL,
            True,
            "Configure and activate at start-up, so the controller commands "
            "at once; false leaves it unconfigured for a lifecycle manager (ros2 lifecycle set).",
            read_only=True,
        ),
        _p(
            "max_state_age",
            DOUBLE,
            0.01,
            "Without lockstep, the age (this node's clock less the stamp) beyond which a state "
            "is not answered: after a stall of the controller the states piled up for it "
            "arrive in turn, and the plant holds its command until the answer to a fresh one "
            "instead of running on answers to the past. Older than "
            f"{OTHER_CLOCK:g} s, or stamped ahead, a state is on another clock (a replayed "
            "bag) and is answered. The clocks of the plant and the controller must agree "
            "within it (one host, or synchronised hosts); 0 = answer every state, s.",
            low=0.0,
            high=OTHER_CLOCK,
            read_only=True,
        ),
    ]
    + _per_joint([
        _p(
            "regressor",
            STRING,
            "case1",
            "Friction regressor S of (30): pid (none, section 4.1), case1..case4 (section 4.2), "
            "complete (18), nn (RBF network (20), section 4.3), custom (the list in 'terms').",
            choices=REGRESSORS,
        ),
        _p(
            "terms",
            STRINGS,
            ["coulomb"],
            "Basis terms of the custom regressor.",
            choices=tuple(BASIS_TERMS),
        ),
        _p(
            "nn.nodes_position",
            INTEGER,
            10,
            "RBF centres along position (grid), section 4.3.",
            low=1,
            high=1000,
        ),
        _p(
            "nn.nodes_velocity",
            INTEGER,
            10,
            "RBF centres along velocity (grid), section 4.3.",
            low=1,
            high=1000,
        ),
        _p(
            "nn.position_range",
            DOUBLES,
            [-0.5, 0.5],
            "Position range [low, high] of the RBF grid, m.",
        ),
        _p(
            "nn.velocity_range",
            DOUBLES,
            [-math.pi, math.pi],
            "Velocity range [low, high] of the RBF grid, m/s (what the reference sweeps).",
        ),
        _p("nn.width_sq", DOUBLE, RBF_WIDTH_SQ, "RBF width sigma^2 of (20).", **_POS),
        _p(
            "nn.centres", DOUBLES, [], "Explicit RBF centres as x1, v1, x2, v2, ...; empty = grid."
        ),
        _p(
            "zero_velocity_band",
            DOUBLE,
            Regressor().zero_velocity_band,
            "Width of delta(x') in the stiction term of (18), m/s.",
            **_POS,
        ),
        _p("lambda", DOUBLE, _C.lambda_, "lambda of r = e' + lambda e (26), 1/s.", **_POS),
        _p("k1", DOUBLE, float(_C.k1), "Feedback gain k1 of (30), N s/m.", **_NONNEG),
        _p("ki", DOUBLE, _C.ki, "Integral gain ki of (30), N/m.", **_NONNEG),
        _p(
            "k2",
            DOUBLE,
            _C.k2,
            "Robust gain k2 of (30); Theorem 1 asks k2 >= |d + eps|, N.",
            **_NONNEG,
        ),
        _p(
            "robust",
            STRING,
            _C.robust,
            "Robust term ur: none, sgn, tanh (38)-(41), saturation.",
            choices=ROBUST_TERMS,
        ),
        _p(
            "eps_r",
            DOUBLE,
            _C.eps_r,
            "Boundary-layer width of the tanh / saturation term.",
            **_POS,
        ),
        _p(
            "gamma",
            DOUBLES,
            [float(_C.gamma)],
            "diag(Gamma) of (33) over [m^; P^]: one value for all entries, or one per entry.",
            **_NONNEG,
        ),
        _p("sigma", DOUBLE, _C.sigma, "sigma-modification of (42); 0 gives (33), 1/s.", **_NONNEG),
        _p(
            "theta0",
            DOUBLES,
            [float(_C.theta0)],
            "theta^(0) over [m^; P^]: one value for all entries, or one per entry; used at start "
            "and reset.",
        ),
        _p("u_max", DOUBLE, _C.u_max, "Output limit |u| <= u_max, N: no command beyond it is "
           "published, from any law. 0 = none, allowed only in lockstep: on the wall clock the "
           "controller refuses to run without a limit.", **_NONNEG),
        _p(
            "mass_min",
            DOUBLE,
            _C.mass_min,
            "Lower bound of the projection of the adaptive law's "
            "mass estimate after each step, mass_min <= m^ (a positive mass estimate; not the "
            "paper's law), kg; 0 = none.",
            **_NONNEG,
        ),
        _p(
            "mass_max",
            DOUBLE,
            _C.mass_max,
            "Upper bound of that projection, m^ <= mass_max (no wind-up of m^), kg; 0 = none.",
            **_NONNEG,
        ),
        _p(
            "adaptation",
            STRING,
            _C.adaptation,
            "The theta^ step per sample: gradient (the paper's "
            "(33)/(42)) or normalized, theta^ += T Gamma phi r / (1 + T phi^T Gamma phi), a "
            "different discretisation whose step changes u by less than r for any regressor "
            "and rate (not the paper's law).",
            choices=ADAPTATIONS,
        ),
        _p(
            "engage.duration",
            DOUBLE,
            ENGAGE_DURATION,
            "Time over which the law joins the reference from the measured position at start, "
            "activation and ~/reset: it tracks xd + (x0 - xd0) h(t / duration), h a quintic "
            "from 1 to 0, so the position error starts at 0; 0 = start on the error, s.",
            **_NONNEG,
            read_only=True,
        ),
        _p(
            "engage.speed",
            DOUBLE,
            JOIN_SPEED,
            "The speed of the position's join at most: from farther than engage.speed x "
            "engage.duration / 1.875 off, that join lasts 1.875 |x0 - xd0| / engage.speed "
            "instead of engage.duration, so a law restarted metres away is not asked for tens "
            "of m/s^2; 0 = no bound, m/s (rad/s for a revolute joint).",
            **_NONNEG,
            read_only=True,
        ),
        _p(
            "engage.velocity",
            BOOL,
            True,
            "Join the reference's velocity from the measured one as well, over engage.duration "
            "(a quintic with both boundary conditions), so that r = e' + lambda e starts at 0; "
            "false starts on the velocity error, as section 4 does.",
            read_only=True,
        ),
        _p(
            "following_error_limit",
            DOUBLE,
            FOLLOWING_ERROR_LIMIT,
            "Tracking error |e| at which the law faults, as a drive's following-error fault: "
            "its command is 0 (torque off) and the reason on /diagnostics until ~/reset. A "
            "command that is not finite always faults; 0 = no error limit, m.",
            **_NONNEG,
        ),
        _p(
            "saturation_timeout",
            DOUBLE,
            SATURATION_TIMEOUT,
            "Time the command may stay on +-u_max before the law faults as for a following "
            "error (a drive's stall fault): the time on the limit less the time off it, so that "
            "a loop chattering from limit to limit faults too; 0 = never, s.",
            **_NONNEG,
        ),
        _p(
            "law",
            STRING,
            _MC.law,
            "Friction compensation: adaptive (the paper's S^T P^ with the regressor, Gamma, "
            "sigma, theta0), static_feedforward (the fixed map of friction.model at "
            "feedforward_velocity) or lugre_observer (Canudas de Wit et al. 1995). The "
            "model-based laws use mass and friction.* (an identified.yaml) and no adaptation.",
            choices=LAWS,
        ),
        _p(
            "feedforward_velocity",
            STRING,
            _MC.velocity,
            "Velocity the static feedforward is evaluated at: desired (xd') or measured (x').",
            choices=FEEDFORWARD_VELOCITIES,
        ),
        _p(
            "observer.gain",
            DOUBLE,
            _MC.observer_gain,
            "Gain k_o of the LuGre observer's correction z^' = ... + k_o r.",
            **_POS,
        ),
    ]
    + _axis_model(
        "Model mass of the model-based laws' feedforward m x''r, kg.",
        "Friction model of the model-based laws (lugre for the observer; for the static "
        "feedforward any model, lugre meaning its steady-state curve).",
    ))
    + ROBOT + DYNAMICS
)

FORCE_SOURCE = COMMON + [
    JOINTS, STATE_TOPIC, COMMAND_TOPIC, COMMAND_FORMAT, COMMAND_JOINTS,
] + _per_joint([
    _p("profile.times", DOUBLES, [0.0], "Knot times of the piecewise-linear force u(t), s; a "
       "time given twice is a step. The force is held after the last knot.", **_NONNEG,
       read_only=True),
    _p("profile.forces", DOUBLES, [0.0], "Force at each knot, N.", read_only=True),
]) + [
    # a robot's force source is a torque interface with the arm's own gravity compensation
    replace(DESCRIPTION[0], description="A robot's URDF text: each command then adds the "
            "arm's holding torque C(q, q') q' + g(q) at the measured state, as a "
            "torque-controlled arm's gravity compensation does, so that the profile acts on "
            "friction and inertia alone."),
    DESCRIPTION[1],
    replace(GRAVITY, read_only=True),
]

RUN_TOPICS = [
    "/joint_states",
    "/friction",
    "/reference",
    "/command",
    "/controller_state",
    "/clock",
    "/parameter_events",
    "/rosout",
    "/diagnostics",
    "/robot_description",     # a robot's plant publishes its URDF there, latched
]

RECORDER = [
    EXECUTOR,
    _p("output", STRING, "", "Bag directory to create (must not exist or be empty).",
       read_only=True),
    _p("topics", STRINGS, RUN_TOPICS, "Topics to record, each with the topics below it (a "
       "group controller's /controller_state/<joint>); each is subscribed once it has a "
       "publisher.", read_only=True),
    _p("flush_period", DOUBLE, 0.5, "Wall time between flushes of the bag file to disk, s.",
       low=0.01, high=60.0, read_only=True),
    _p("types", STRINGS, [], "topic=type pairs to subscribe with from the start, over the run's "
       "own (e.g. /command=std_msgs/msg/Float64MultiArray for a group effort command); other "
       "topics take their publishers' type.", read_only=True),
]

REPLAY = [
    EXECUTOR,
    _p("bag", STRING, "", "Bag directory (or .mcap file) to replay.", read_only=True),
    _p("speed", DOUBLE, 1.0, "Replay speed: 2 replays twice as fast as recorded.", low=0.001,
       high=1000.0, read_only=True),
    _p("topics", STRINGS, RUN_TOPICS[:6], "Topics to replay (those in the bag).",
       read_only=True),
    _p("start_delay", DOUBLE, 1.0, "Wall time before the first message, for discovery, s "
       "(counted from when wait_for_subscribers is met).", low=0.0, high=60.0, read_only=True),
    _p("wait_for_subscribers", INTEGER, 0, "Subscriptions every replayed topic must have "
       "before the replay starts (1 to drive a live controller: a replay is over in a blink).",
       low=0, high=100, read_only=True),
    _p("final_ack_timeout", DOUBLE, 5.0, "Wall time to wait, at the end, for subscribers to "
       "acknowledge every reliable message before the node exits, s.", **_NONNEG,
       read_only=True),
]

TABLES = {"plant": PLANT, "trajectory": TRAJECTORY, "controller": CONTROLLER,
          "force_source": FORCE_SOURCE, "recorder": RECORDER, "replay": REPLAY}

# A joint named as the first part of a dotted parameter would make <joint>.<name> ambiguous.
_GROUP_PREFIXES = {p.name.split(".")[0] for table in TABLES.values() for p in table
                   if "." in p.name}


def defaults(table) -> dict:
    return {p.name: p.default for p in table}


def coerce(table, values: dict) -> dict:
    """``values`` with each one given to its parameter's ``coerce``; unknown names kept."""
    known = {p.name: p for p in joint_table(table, values)}
    return {name: known[name].coerce(value) if name in known else value
            for name, value in values.items()}


def validate(table, values: dict) -> None:
    """Check names, types and ranges; raise ValueError naming the parameter and its limit.

    A group's ``<joint>.<name>`` entries are checked as their plain ``<name>`` is.
    """
    known = {p.name: p for p in joint_table(table, values)}
    for name, value in values.items():
        if name not in known:
            raise ValueError(f"unknown parameter {name!r}")
        known[name].check(value)


# --- a group of joints: <joint>.<name> over the plain names ----------------------------------

def joint_names(values: dict) -> list[str]:
    """Return the joints of a node's values: ``joints``, or ``joint_name`` alone.

    A joint's name must not contain a dot, nor be the first part of a parameter's name
    (``friction``, ``nn``...): ``<joint>.<name>`` would then be ambiguous.
    """
    joints = list(values.get("joints") or []) or [values.get("joint_name", JOINT_NAME.default)]
    bad = [j for j in joints if not j or "." in j or j in _GROUP_PREFIXES]
    if bad or len(set(joints)) != len(joints):
        raise ValueError(f"joints {joints} must be distinct names without a dot and other than "
                         f"{', '.join(sorted(_GROUP_PREFIXES))}")
    return joints


def joint_table(table, values: dict) -> list[Parameter]:
    """Return ``table`` as a node with ``values`` declares it.

    With ``joints`` given, each per-joint entry is there once more for every joint, as
    ``<joint>.<name>`` with the plain value of ``values`` (else the default) as its default;
    the plain entry is then the joints' default, read-only. Otherwise ``table`` itself.
    """
    if not values.get("joints") or not any(p.name == "joints" for p in table):
        return list(table)
    joints = joint_names(values)
    own = [p for p in table if p.per_joint]
    plain = [replace(p, read_only=True) if p.per_joint else p for p in table]
    return plain + [replace(p, name=f"{joint}.{p.name}", per_joint=False,
                            default=values.get(p.name, p.default))
                    for joint in joints for p in own]


def joint_values(values: dict, joint: str) -> dict:
    """Return one joint's values under the plain names: its ``<joint>.<name>`` over them."""
    prefix = f"{joint}."
    own = {name[len(prefix):]: value for name, value in values.items() if name.startswith(prefix)}
    return {**values, **own, "joint_name": joint}


def per_joint(build, values: dict) -> list:
    """Return ``build``'s object for each joint of ``values``, in joint order."""
    return [build(joint_values(values, joint)) for joint in joint_names(values)]


# --- from parameter values to core objects; these also catch inconsistent combinations -------

def _friction(v: dict) -> FrictionCoefficients:
    return FrictionCoefficients(**{f.name: float(v[f"friction.{f.name}"])
                                   for f in fields(FrictionCoefficients)})


def joint_order(v: dict, key: str) -> list[str]:
    """Return the joints of ``key`` (command_joints, state_joints), checked to hold ours.

    Those are ``joints``, or ``joint_name``; just them where the list is empty.
    """
    ours = joint_names(v)
    joints = list(v[key]) or ours
    missing = [j for j in ours if j not in joints]
    if missing or len(set(joints)) != len(joints):
        which = f"joint_name {ours[0]!r}" if not v.get("joints") else f"every joint of {ours}"
        raise ValueError(f"{key} {joints} must name {which}, each joint once")
    return joints


def plant_config(values: dict) -> PlantConfig:
    v = {**defaults(PLANT), **values}
    joint_order(v, "command_joints"), joint_order(v, "state_joints")
    friction = _friction(v)
    disturbance = Disturbance(**{f.name: v[f"disturbance.{f.name}"] for f in fields(Disturbance)})
    noise = MeasurementNoise(**{f.name: v[f"noise.{f.name}"] for f in fields(MeasurementNoise)})
    return PlantConfig(mass=v["mass"], friction_model=v["friction.model"], friction=friction,
                       disturbance=disturbance, noise=noise, max_substep=v["max_substep"],
                       zero_velocity_band=v["zero_velocity_band"], fc_drift=v["drift.fc"],
                       command_delay=v["command_delay"])


def trajectory(values: dict):
    v = {**defaults(TRAJECTORY), **values}
    name = v["profile"]
    cls = PROFILES[name]
    args = {f.name: v[f"{name}.{f.name}"] for f in fields(cls)}
    if name == "sweep":
        args["velocities"] = tuple(args["velocities"])
    return cls(**args)


def regressor(values: dict) -> Regressor:
    v = {**defaults(CONTROLLER), **values}
    band = v["zero_velocity_band"]
    if v["regressor"] == "custom":
        return Regressor(terms=tuple(v["terms"]), zero_velocity_band=band)
    if v["regressor"] != "nn":
        return Regressor.named(v["regressor"], band)
    if v["nn.centres"]:
        if len(v["nn.centres"]) % 2:
            raise ValueError("nn.centres needs pairs x, v: its length must be even")
        return Regressor(centres=v["nn.centres"], width_sq=v["nn.width_sq"])
    for key in ("nn.position_range", "nn.velocity_range"):
        if len(v[key]) != 2 or not v[key][0] <= v[key][1]:
            raise ValueError(f"{key} must be [low, high] with low <= high, got {v[key]}")
    return Regressor.rbf_grid(v["nn.nodes_position"], v["nn.nodes_velocity"],
                              v["nn.position_range"], v["nn.velocity_range"], v["nn.width_sq"])


def controller(values: dict) -> tuple[ControllerConfig, Regressor]:
    """Return the law of the controller's values.

    A model-based law keeps the mass feedforward as theta^ = [m] fixed at ``mass``, with no
    regressor and no adaptation.
    """
    v = {**defaults(CONTROLLER), **values}
    joint_order(v, "command_joints")
    if not v["lockstep"] and not v["u_max"] > 0:
        raise ValueError("u_max = 0 (no limit) on the wall clock: a real loop's command needs "
                         "the axis's limit; set u_max > 0 (N)")
    compensation = ModelCompensation(
        law=v["law"],
        model=v["friction.model"],
        friction=_friction(v),
        velocity=v["feedforward_velocity"],
        observer_gain=v["observer.gain"],
        zero_velocity_band=v["zero_velocity_band"],
    )
    adaptive = v["law"] == "adaptive"
    s = regressor(v) if adaptive else Regressor()
    config = ControllerConfig(lambda_=v["lambda"], k1=v["k1"], ki=v["ki"], k2=v["k2"],
                              robust=v["robust"], eps_r=v["eps_r"],
                              gamma=list(v["gamma"]) if adaptive else 0.0, sigma=v["sigma"],
                              theta0=list(v["theta0"]) if adaptive else v["mass"],
                              u_max=v["u_max"], adaptation=v["adaptation"],
                              mass_min=v["mass_min"] if adaptive else 0.0,
                              mass_max=v["mass_max"] if adaptive else 0.0,
                              engage=v["engage.duration"], engage_speed=v["engage.speed"],
                              engage_velocity=v["engage.velocity"],
                              error_limit=v["following_error_limit"],
                              saturation_time=v["saturation_timeout"] if v["u_max"] > 0 else 0.0,
                              compensation=compensation)
    config.batch_arrays(s.size + 1, 1)   # raises if gamma or theta0 do not fit the regressor
    return config, s


def force_profile(values: dict) -> ForceProfile:
    v = {**defaults(FORCE_SOURCE), **values}
    return ForceProfile(tuple(v["profile.times"]), tuple(v["profile.forces"]))


# --- ROS 2 parameter files, read without ROS -----------------------------------------------

def load_params_file(path, joints=None) -> dict[str, dict]:
    """Read a ``--params-file`` YAML: {node name: {parameter: value}}, ``/**`` merged in.

    Nested keys are flattened with dots, as ROS 2 does (``friction: {fc: 1}`` is ``friction.fc``).
    ``joints``, where given, are every node's joints (a robot's, from its URDF).
    """
    shared, by_node = read_sections(path)
    # As in ROS, a wildcard value reaches only the nodes that declare that parameter (a
    # group's <joint>.<name> too).
    out = {}
    for node, table in TABLES.items():
        own = by_node.get(node, {})
        if joints is not None:
            own = {**own, "joints": list(joints)}
        declared = {p.name for p in joint_table(table, {**shared, **own})}
        out[node] = coerce(table, {**{k: v for k, v in shared.items() if k in declared}, **own})
    return out


def read_sections(path) -> tuple[dict, dict[str, dict]]:
    """Return a --params-file's ``/**`` values and its nodes', each flattened, as written."""
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as error:
        raise ValueError(f"cannot read parameter file {path}: {error}") from error
    by_node: dict[str, dict] = {}
    for key, section in document.items():
        if not isinstance(section, dict) or "ros__parameters" not in section:
            raise ValueError(f"{path}: section {key!r} has no ros__parameters")
        by_node[str(key).strip("/")] = _flatten(section["ros__parameters"])
    return by_node.pop("**", {}), by_node


def write_params_file(path, values: dict, comment: str = "") -> Path:
    """Write a --params-file of ``values`` ({node: {dotted name: value}}), nested as ROS does.

    A node named ``/**`` reaches every node. A name below one that is a parameter itself
    (``dynamics.adapt`` beside ``dynamics``) is written flat, dots and all, which rcl reads
    the same: nested, the value and the group would share one key.
    """
    document = {}
    for node, flat in values.items():
        section = document.setdefault(node, {}).setdefault("ros__parameters", {})
        for name, value in flat.items():
            *groups, leaf = name.split(".")
            if any(".".join(groups[:i]) in flat for i in range(1, len(groups) + 1)):
                section[name] = value
                continue
            target = section
            for group in groups:
                target = target.setdefault(group, {})
            target[leaf] = value
    path = Path(path)
    header = "".join(f"# {line}\n" if line else "#\n" for line in comment.splitlines())
    path.write_text(header + yaml.dump(document, Dumper=_NoAliases, sort_keys=False))
    return path


class _NoAliases(yaml.SafeDumper):
    """A value shared by two nodes written out twice: rcl's parser refuses YAML aliases."""

    def ignore_aliases(self, data):
        return True


def _flatten(tree: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def markdown(node: str) -> str:
    """Return the manual's table of one node's parameters (doc/parameters.md, ``reference``)."""
    def shown(value):
        if isinstance(value, list):
            return "[" + ", ".join(shown(v) for v in value) + "]"
        if isinstance(value, bool):
            return str(value).lower()
        if isinstance(value, float):
            return f"{value:g}"
        return str(value)
    rows = ["| parameter | type | default | range | description |", "|---|---|---|---|---|"]
    for p in TABLES[node]:
        flags = (" (read-only)" if p.read_only else "") + (" (per joint)" if p.per_joint else "")
        limits = f"`{p.range_text()}`" if p.range_text() else ""
        # a <joint>.<name> in the text is no HTML tag: escaped, or the page drops it
        text = p.description.replace("<", "&lt;").replace(">", "&gt;")
        rows.append(f"| `{p.name}` | {p.type} | `{shown(p.default)}` | {limits} | "
                    f"{text}{flags} |")
    return "\n".join(rows)


NODES = {"plant": "plant_node", "trajectory": "trajectory_node", "controller": "controller_node",
         "force_source": "force_source_node", "recorder": "recorder_node",
         "replay": "replay_node"}


def reference() -> str:
    """Return the manual's parameter page, doc/parameters.md, from these tables.

    A test keeps the page equal to it; ``python -m friction_servo_ros.parameters >
    doc/parameters.md`` writes it.
    """
    lines = ["# Parameters", "",
             "Every parameter of every node: its type, default, range and whether it is "
             "read-only (fixed at start-up; `ros2 param set` refuses it). Generated from "
             "`friction_servo_ros/parameters.py`, where each is declared once; do not edit by "
             "hand. `servo_loop` runs the plant, trajectory and controller nodes with their "
             "own tables.", "",
             "A parameter marked *per joint* may differ between the joints of a group "
             "(`joints`): it is then also declared as `<joint>.<name>` for each joint, starting "
             "at the plain `<name>`'s value and changed live, while the plain name is the "
             "joints' default, fixed at start-up. A `--params-file` sets a joint's value "
             "nested (`j2: {k1: 80.0}`) or dotted (`j2.k1: 80.0`), as ros2_controllers' "
             "`gains.<joint>.p`.", ""]
    for node, executable in NODES.items():
        lines += [f"## `{node}` ({executable})", "", markdown(node), ""]
    return "\n".join(lines)


if __name__ == "__main__":
    print(reference(), end="")
