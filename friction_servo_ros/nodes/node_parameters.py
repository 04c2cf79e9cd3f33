# SPDX-License-Identifier: Apache-2.0
"""The parameter tables on a node: declared, widened, validated live, applied between cycles.

Each is declared with its descriptor.
"""
from __future__ import annotations

from dataclasses import replace
import threading

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import (
    InvalidParameterTypeException,
    ParameterUninitializedException,
)
from rclpy.parameter import Parameter

from .. import parameters as P
from ..arm import DESCRIPTION_NAMES, described, description

_TYPES = {P.DOUBLE: ParameterType.PARAMETER_DOUBLE, P.INTEGER: ParameterType.PARAMETER_INTEGER,
          P.STRING: ParameterType.PARAMETER_STRING, P.BOOL: ParameterType.PARAMETER_BOOL,
          P.DOUBLES: ParameterType.PARAMETER_DOUBLE_ARRAY,
          P.STRINGS: ParameterType.PARAMETER_STRING_ARRAY}
_RCLPY_TYPES = {P.DOUBLES: Parameter.Type.DOUBLE_ARRAY, P.STRINGS: Parameter.Type.STRING_ARRAY}
# An integer given for a double is that number: people type k1:=10 and `ros2 param set
# /controller k1 80`, and the CLI sends those as INTEGER. rclpy refuses a value of another type
# than a statically typed parameter's, so the nodes widen it first.
_WIDENED = {(P.DOUBLE, Parameter.Type.INTEGER): Parameter.Type.DOUBLE,
            (P.DOUBLES, Parameter.Type.INTEGER_ARRAY): Parameter.Type.DOUBLE_ARRAY}
_INT_LIMIT = 2 ** 62


def descriptor(p: P.Parameter) -> ParameterDescriptor:
    """Return the rcl_interfaces descriptor ``ros2 param describe`` shows for a table entry."""
    d = ParameterDescriptor(name=p.name, type=_TYPES[p.type], description=p.description,
                            read_only=p.read_only, additional_constraints=p.range_text())
    if p.type == P.DOUBLE:
        d.floating_point_range = [
            FloatingPointRange(from_value=float(p.low), to_value=float(p.high), step=0.0)
        ]
    elif p.type == P.INTEGER:
        d.integer_range = [IntegerRange(from_value=int(max(p.low, -_INT_LIMIT)),
                                        to_value=int(min(p.high, _INT_LIMIT)), step=0)]
    return d


def widened(p: P.Parameter, given: Parameter) -> Parameter:
    """Return ``given`` as a value of ``p``'s declared type, where widening an integer does.

    An integer (array) given for a double (array) is widened; anything else is unchanged, for
    rclpy and the table to accept or refuse.
    """
    kind = _WIDENED.get((p.type, given.type_))
    return given if kind is None else Parameter(given.name, kind, p.coerce(plain(given.value)))


def declare(node, table) -> tuple[list, dict]:
    """Declare every parameter of ``table`` on ``node``; return (the table, the values in force).

    The table is ``table`` as ``P.joint_table`` makes it for the node's ``joints``: the plain
    names first, then each joint's ``<joint>.<name>`` from the plain values.
    """
    # A robot's description comes first: its URDF's actuated joints are the default joints.
    robot = [p for p in table if p.name in DESCRIPTION_NAMES]
    for p in robot:
        _declare_widened(node, p)
    described = robot_joints(current_values(node, robot)) if robot else []
    joints = [replace(p, default=described) if described else p
              for p in table if p.name == "joints"]
    for p in joints:
        _declare_widened(node, p)
    first = {p.name for p in robot + joints}
    plain = P.joint_table(table, current_values(node, joints))[:len(table)]
    for p in plain:
        if p.name not in first:
            _declare_widened(node, p)
    full = P.joint_table(table, current_values(node, plain))
    for p in full[len(plain):]:
        _declare_widened(node, p)
    return full, current_values(node, full)


def _declare_widened(node, p: P.Parameter) -> None:
    try:
        _declare(node, p)
    except InvalidParameterTypeException:
        # rclpy refused the override's type. rclpy runs no pre-set callback at declaration
        # and has no public view of the overrides, so read it through a dynamically typed
        # declaration, and declare again with it widened where an integer stands for a double.
        node.declare_parameter(p.name, None, ParameterDescriptor(dynamic_typing=True))
        given = node.get_parameter(p.name)
        node.undeclare_parameter(p.name)
        value = widened(p, given)
        if value is given:
            raise
        node.declare_parameter(p.name, value.value, descriptor(p), ignore_override=True)


def _declare(node, p: P.Parameter) -> None:
    if p.type in _RCLPY_TYPES and not p.default:
        # An empty list says nothing of its type: declare by type, then give the default
        # (before the descriptor turns read-only, which would refuse it).
        writable = descriptor(p)
        writable.read_only = False
        node.declare_parameter(p.name, _RCLPY_TYPES[p.type], writable)
        try:
            node.get_parameter(p.name)      # given by --params-file or -p
        except ParameterUninitializedException:
            node.set_parameters([Parameter(p.name, _RCLPY_TYPES[p.type], [])])
        node.set_descriptor(p.name, descriptor(p))
    else:
        node.declare_parameter(p.name, p.default, descriptor(p))


def robot_joints(values: dict) -> list[str]:
    """Return the actuated joints of the URDF ``values`` name, none without one.

    A URDF that cannot be read or taken raises RobotDescriptionError (a ValueError) with the
    reason, before anything else is declared.
    """
    if not described(values):
        return []
    from ..core.rigid_body import RigidBody
    return list(RigidBody(description(values)).names)


def plain(value):
    """Return a parameter value as the tables take it: rclpy's arrays become lists."""
    return value if isinstance(value, (bool, int, float, str)) else list(value)


def current_values(node, table) -> dict:
    return {p.name: plain(node.get_parameter(p.name).value) for p in table}


class ParameterGate:
    """Validates live changes against the table and a builder, and holds them until applied.

    ``builder(values)`` builds the node's core objects and raises ValueError on an inconsistent
    combination, so a change is accepted only if the node could run with it. Accepted changes
    wait in ``pending`` until the node takes them at the start of its next cycle.
    """

    def __init__(self, node, table, builder, build: bool = True):
        """Declare the table on ``node``; ``build=False`` leaves building to ``rebuild()``.

        A lifecycle node builds in configure: then a bad combination in a --params-file fails
        that, not the start.
        """
        self._table, self.values = declare(node, table)
        self._by_name = {p.name: p for p in self._table}
        self._builder = builder
        self.pending: dict = {}
        # a wall-clock tick takes changes in its own thread while the executor accepts them
        self._lock = threading.Lock()
        self.built = self._build(self.values) if build else None   # raises on a bad file
        node.add_pre_set_parameters_callback(self._widen)
        node.add_on_set_parameters_callback(self._on_set)

    def _widen(self, changes):
        return [
            widened(self._by_name[c.name], c) if c.name in self._by_name else c for c in changes
        ]

    def _build(self, values):
        P.validate(self._table, values)
        return self._builder(values)

    def _on_set(self, changes) -> SetParametersResult:
        # Parameters outside the table (use_sim_time, qos overrides...) belong to rclpy.
        update = {c.name: plain(c.value) for c in changes if c.name in self._by_name}
        if not update:
            return SetParametersResult(successful=True, reason="")
        with self._lock:
            try:
                self._build({**self.values, **self.pending, **update})
            except ValueError as error:
                return SetParametersResult(successful=False, reason=str(error))
            self.pending.update(update)
        return SetParametersResult(successful=True, reason="")

    def rebuild(self):
        """Take what is pending and build from all values; raises ValueError with the reason."""
        with self._lock:
            values = {**self.values, **self.pending}
            self.built = self._build(values)
            self.values, self.pending = values, {}
            return self.built

    def take(self):
        """Return (changed names, new values, built objects), or None when nothing is pending."""
        if not self.pending:
            return None
        with self._lock:
            changed, self.pending = self.pending, {}
            self.values = {**self.values, **changed}
            self.built = self._builder(self.values)
            return set(changed), self.values, self.built


def use_sim_time(node) -> None:
    """Lockstep runs on the plant's /clock: switch the node's clock to it."""
    result = node.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])[0]
    if not result.successful:
        raise RuntimeError(f"cannot switch to sim time: {result.reason}")
