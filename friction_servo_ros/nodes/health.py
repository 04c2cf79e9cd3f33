# SPDX-License-Identifier: Apache-2.0
"""What a node drops or misses, counted, warned about (throttled) and reported on /diagnostics."""
from __future__ import annotations

from collections import Counter, deque
import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
import rclpy
from rclpy._rclpy_pybind11 import RCLError

DIAGNOSTICS_PERIOD = 1.0        # s of wall time between /diagnostics messages
WARN_THROTTLE = 2.0             # s of wall time between repeats of one warning
TIMING_WINDOW = 10000           # most recent durations kept for the /diagnostics percentiles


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

    def send(self, publisher, msg) -> bool:
        """Publish ``msg``, or count a message the middleware refused, and go on.

        A reliable writer whose history is full of what a slow subscriber (a recorder on a
        loaded machine) has not acknowledged refuses a message ("cannot publish data"): that is
        a lost sample, not the end of the node. Returns whether it went out.
        """
        try:
            publisher.publish(msg)
        except RCLError as error:
            self.count("failed_publishes",
                       f"{publisher.topic_name}: {str(error).splitlines()[0]}")
            return False
        return True

    def time(self, name: str, seconds: float) -> None:
        self.timings.setdefault(name, deque(maxlen=TIMING_WINDOW)).append(seconds)

    def figures(self) -> dict[str, str]:
        """Return the counters, and p50 / p99 of each timing in microseconds."""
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
        self.send(self.publisher, msg)
