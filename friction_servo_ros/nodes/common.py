"""What the three nodes share: parameters from the tables, stamps, QoS, message checks, counters.

Nothing here knows about friction or control; it is the ROS glue around ``parameters.py``.
"""
from __future__ import annotations

from collections import Counter, deque
import math
import signal
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.duration import Duration
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterUninitializedException,
)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from .. import parameters as P

# Lockstep traffic must not be dropped: reliable, and deep. The loop itself has one message in
# flight, but a keep-last writer drops the oldest sample when its history is full, acknowledged
# or not, so a recorder or monitor that falls behind loses messages beyond the depth: 1000 is
# a second of slack at 1 kHz (at 50, a test observer lost NN controller states once the
# loop ran faster).
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
# The reference is published ahead of time, so a subscriber that joins late (a controller that
# starts after the trajectory, or is restarted) must still get what was sent: transient local,
# and deep enough to hold the whole lookahead (at least one point per message).
REFERENCE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Without lockstep only the newest sample matters: a backlog would be a delay in the loop.
LATEST_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
DIAGNOSTICS_PERIOD = 1.0        # s of wall time between /diagnostics messages
WARN_THROTTLE = 2.0             # s of wall time between repeats of one warning
DRAIN_LIMIT = 8.0               # s a draining node takes messages after SIGINT at most (within
                                # the grace experiment gives it)
TIMING_WINDOW = 10000           # most recent durations kept for the /diagnostics percentiles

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
    """The rcl_interfaces descriptor ``ros2 param describe`` shows for a table entry."""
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
    """``given`` as a value of ``p``'s declared type where it is an integer (array) for a
    double (array); otherwise unchanged, for rclpy and the table to accept or refuse.
    """
    kind = _WIDENED.get((p.type, given.type_))
    return given if kind is None else Parameter(given.name, kind, p.coerce(plain(given.value)))


def declare(node, table) -> dict:
    """Declare every parameter of ``table`` on ``node``; return the values in force."""
    for p in table:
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
    return current_values(node, table)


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


def plain(value):
    """A parameter value as the tables take it: rclpy's arrays become lists."""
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
        """``build=False`` leaves building to ``rebuild()`` (a lifecycle node's configure):
        then a bad combination in a --params-file fails that, not the start.
        """
        self._table = table
        self._by_name = {p.name: p for p in table}
        self._builder = builder
        self.values = declare(node, table)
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
        """(changed names, the new values, the built objects), or None when nothing is pending."""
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


def time_msg(ns: int):
    from builtin_interfaces.msg import Time
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def period_ns(rate: float) -> int:
    """The control period in integer nanoseconds: stamps are exact multiples of it."""
    return round(1e9 / rate)


def acknowledged(publishers, seconds: float) -> bool:
    """Wait up to ``seconds`` for each publisher's reliable subscribers to acknowledge all it
    sent (an exiting process takes its writers' history with it); whether all of them did.
    """
    timeout = Duration(seconds=seconds)
    return all([publisher.wait_for_all_acked(timeout) for publisher in publishers])


def finite(values) -> bool:
    return all(math.isfinite(v) for v in values)


class CommandPublisher:
    """The effort command in the node's ``command_format``: a stamped JointState of this joint,
    or a Float64MultiArray over ``command_joints`` (ros2_control's group effort controller)
    with the force at this joint's entry and 0 at the others.
    """

    def __init__(self, node, values: dict, qos):
        self.joints = P.joint_order(values, "command_joints")
        self.multi_array = values["command_format"] == "float64_multi_array"
        self.joint, self.frame = values["joint_name"], values["frame_id"]
        self.publisher = node.create_publisher(
            Float64MultiArray if self.multi_array else JointState, values["topics.command"], qos
        )

    def message(self, u: float, stamp):
        if self.multi_array:
            return Float64MultiArray(data=[u if j == self.joint else 0.0 for j in self.joints])
        command = JointState(name=[self.joint], effort=[u])
        command.header.stamp, command.header.frame_id = stamp, self.frame
        return command

    def publish(self, message) -> None:
        self.publisher.publish(message)


def axis_state(node, msg) -> tuple[float, float] | None:
    """(x, x') of ``node.joint`` in a JointState, or None after ``node.health`` counted why the
    message was dropped (no such joint, no position or velocity, NaN or Inf).
    """
    if node.joint not in msg.name:
        return node.health.count(
            "dropped_wrong_joint", f"state without joint '{node.joint}' dropped"
        )
    i = msg.name.index(node.joint)
    if len(msg.position) <= i or len(msg.velocity) <= i:
        return node.health.count("dropped_empty", "state without position or velocity dropped")
    x, v = msg.position[i], msg.velocity[i]
    if not finite([x, v]):
        return node.health.count("dropped_nan", "state with NaN or Inf dropped")
    return x, v


class AxisNode(Node):
    """A node of the loop (plant, trajectory, controller): its parameters, declared from its
    table (which starts with P.COMMON), and what that common part fixes for the whole run.
    A subclass that is also a LifecycleNode (the controller) gets its lifecycle interface.
    """

    def __init__(self, name: str, table, build, build_now: bool = True):
        super().__init__(name)
        self.params = ParameterGate(self, table, build, build_now)
        v = self.params.values
        self.joint, self.frame, self.lockstep = v["joint_name"], v["frame_id"], v["lockstep"]
        self.period_ns = period_ns(v["rate"])
        self.period = self.period_ns / 1e9
        self.exit_status = None       # set to end the run (see run())


class Health:
    """Counts what a node drops or misses, warns (throttled) and reports it on /diagnostics.

    ``timings`` holds recent durations by name (seconds); /diagnostics shows their p50 / p99.
    """

    def __init__(self, node, level_keys=()):
        self._node = node
        self.counts = Counter()
        self.timings: dict[str, deque] = {}
        self._warned: dict[str, float] = {}
        self._level_keys = set(level_keys)   # counters that turn the status to WARN
        self.error: str | None = None         # set: the status is ERROR with this message
        self.values: dict[str, str] = {}      # shown as they are (a lifecycle state)
        self.publisher = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        node.create_timer(DIAGNOSTICS_PERIOD, self.publish, clock=rclpy.clock.Clock())

    def count(self, key: str, warning: str | None = None) -> None:
        self.counts[key] += 1
        now = time.monotonic()
        # Throttled per counter: one kind of trouble must not hide another.
        if warning and now - self._warned.get(key, -math.inf) >= WARN_THROTTLE:
            self._warned[key] = now
            self._node.get_logger().warning(f"{warning} ({key}: {self.counts[key]} so far)")

    def time(self, name: str, seconds: float) -> None:
        self.timings.setdefault(name, deque(maxlen=TIMING_WINDOW)).append(seconds)

    def figures(self) -> dict[str, str]:
        """The counters, and p50 / p99 of each timing in microseconds."""
        figures = {**self.values, **{k: str(v) for k, v in sorted(self.counts.items())}}
        for name, samples in sorted(self.timings.items()):
            if samples:
                for label, value in zip(("p50", "p99"), np.percentile(samples, [50, 99])):
                    figures[f"{name}_{label}_us"] = f"{value * 1e6:.1f}"
        return figures

    def publish(self) -> None:
        worst = any(self.counts[k] for k in self._level_keys)
        level, message = ((DiagnosticStatus.ERROR, self.error) if self.error else
                          (DiagnosticStatus.WARN, "dropped or missed messages") if worst else
                          (DiagnosticStatus.OK, "ok"))
        status = DiagnosticStatus(
            level=level,
            name=self._node.get_fully_qualified_name(),
            hardware_id="friction_servo_ros",
            message=message,
            values=[KeyValue(key=k, value=v) for k, v in self.figures().items()],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = rclpy.clock.Clock().now().to_msg()
        self.publisher.publish(msg)


def make_executor(kind: str, node):
    """The executor the ``executor`` parameter names; SingleThreadedExecutor where this rclpy
    has no EventsExecutor (before Kilted), with a warning.
    """
    if kind == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:
            node.get_logger().warning(
                "this rclpy has no EventsExecutor: using SingleThreadedExecutor"
            )
        else:
            return EventsExecutor()
    return SingleThreadedExecutor()


def run(*node_classes, args=None) -> int:
    """Create the node (or the nodes, for one process hosting several), spin until SIGINT or
    SIGTERM or until a node sets ``exit_status``, shut down cleanly; the exit status.

    Several nodes share the context, hence one DDS participant, and one executor: ROS 2's
    manual composition (``servo_loop``). The run ends when any node ends it; the status is
    the first non-zero one of its nodes. The signals only set a flag that the spin loop checks
    between callbacks: rclpy's own handler raises KeyboardInterrupt wherever the process is,
    which inside a take of a message surfaces as a RuntimeError and a failed exit. A node ends
    its run by setting its ``exit_status`` (None until then) in a callback, not by raising
    there: EventsExecutor logs an exception escaping a callback as FATAL. The loop calls
    ``spin_once``, never ``spin``: EventsExecutor.spin() of this rclpy ran no callback at all
    (measured here); spin_once works with both executors. Bad arguments, a bad --params-file
    or a parameter value out of its range end the process with status 2 and the reason on
    stderr. A node class with a ``DRAIN`` time (the recorder) is drained at the end: it goes on
    taking messages until none came for ``DRAIN`` seconds, so that what is queued for it is
    not lost; it then has ``stop_timers()`` and a ``received`` count of messages.
    """
    # From the start: a signal that comes while the nodes are being built (compiling kernels
    # can take seconds) ends the run as soon as they are, instead of being lost in there.
    stop = []
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, lambda *_: stop.append(True))
    try:
        rclpy.init(args=args if args is not None else sys.argv,
                   signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as error:
        print(f"{node_classes[0].__name__}: invalid arguments: {error}", file=sys.stderr)
        return 2
    nodes, failure = [], None
    try:
        for node_class in node_classes:
            nodes.append(node_class())
    except (ValueError, InvalidParameterValueException, InvalidParameterTypeException) as error:
        failure = f"{node_class.__name__}: invalid parameters: {error}"
    else:
        kinds = {node.params.values["executor"] for node in nodes}
        if len(kinds) > 1:
            failure = ("invalid parameters: executor: the nodes of one process share one, "
                       f"not {sorted(kinds)}")
    if failure:
        print(failure, file=sys.stderr)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        return 2
    executor = make_executor(kinds.pop(), nodes[0])
    for node in nodes:
        executor.add_node(node)
    try:
        while not stop and all(node.exit_status is None for node in nodes):
            executor.spin_once(timeout_sec=0.1)
        drained = [
            node for node in nodes if getattr(node, "DRAIN", 0) and node.exit_status is None
        ]
        for node in nodes:      # the others have ended: their callbacks must not run again
            if node not in drained:
                executor.remove_node(node)
        for node in drained:
            _drain(executor, node, node.DRAIN)
    except ExternalShutdownException:
        pass
    finally:
        for node in nodes:
            health = getattr(node, "health", None)
            if health is not None:  # the figures of the run, for whoever reads the log
                print(
                    f"{node.get_name()}: "
                    + ", ".join(f"{k}={v}" for k, v in health.figures().items()),
                    flush=True,
                )
            node.destroy_node()
        rclpy.try_shutdown()
    return next((node.exit_status for node in nodes if node.exit_status), 0)


def _drain(executor, node, idle: float) -> None:
    node.stop_timers()
    deadline = time.monotonic() + DRAIN_LIMIT     # others may go on publishing: stop anyway
    seen, quiet_since = node.received, time.monotonic()
    while node.exit_status is None and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=idle / 10)
        if node.received != seen:
            seen, quiet_since = node.received, time.monotonic()
        elif time.monotonic() - quiet_since >= idle:
            return
