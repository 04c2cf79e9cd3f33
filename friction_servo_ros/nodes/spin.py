# SPDX-License-Identifier: Apache-2.0
"""A node's process: its executor, the spin loop, a clean end on SIGINT or SIGTERM, draining."""
from __future__ import annotations

import signal
import sys
import time

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

DRAIN_LIMIT = 8.0               # s a draining node takes messages after SIGINT at most (within
                                # the grace experiment gives it)


def make_executor(kind: str, node):
    """Return the executor the ``executor`` parameter names.

    SingleThreadedExecutor where this rclpy has no EventsExecutor (before Kilted), with a
    warning.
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
    """Create the nodes, spin them until a signal or a node ends the run; the exit status.

    One node, or several for one process hosting them. The run ends on SIGINT or SIGTERM or when
    a node sets ``exit_status``, and the nodes then shut down cleanly.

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
