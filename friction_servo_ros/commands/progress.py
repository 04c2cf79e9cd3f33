# SPDX-License-Identifier: Apache-2.0
"""Progress of a long command on stderr: a bar redrawn in place on a terminal, else lines.

A log file or a CI job gets one line at most every ``interval`` seconds (and the last one), not
a stream of carriage returns. ``RunWatch`` reads how far a running closed loop is from the
plant's ``/diagnostics``, so ``experiment`` can report sim time, wall time, the real-time factor
and the cycles while the nodes run.
"""
from __future__ import annotations

import sys
import threading
import time

BAR_WIDTH = 30
PLAIN_INTERVAL = 5.0          # s of wall time between plain lines


class Progress:
    def __init__(self, total: float, stream=None, interval: float = PLAIN_INTERVAL):
        self.total = total
        self.stream = stream or sys.stderr
        self.interval = interval
        self.terminal = self.stream.isatty()
        self._last_line = -float("inf")
        self._width = 0

    def update(self, done: float, text: str, final: bool = False) -> None:
        """Report ``done`` out of ``total`` with ``text`` beside the bar."""
        fraction = min(max(done / self.total, 0.0), 1.0) if self.total > 0 else 1.0
        filled = int(BAR_WIDTH * fraction)
        line = f"[{'#' * filled}{'.' * (BAR_WIDTH - filled)}] {text}"
        if self.terminal:
            self.stream.write("\r" + line.ljust(self._width) + ("\n" if final else ""))
            self._width = len(line)
            self.stream.flush()
        elif final or time.monotonic() - self._last_line >= self.interval:
            self._last_line = time.monotonic()
            print(line, file=self.stream, flush=True)


class RunWatch:
    """The plant's cycle count, from ``/diagnostics``, while a closed loop runs in other processes.

    A node of its own (in its own rclpy context, spun in a thread) that only listens: it
    subscribes to nothing the lockstep plant waits for, so it changes nothing in the run.
    """

    NAME = "experiment_progress"

    def __init__(self, plant: str = "/plant"):
        from diagnostic_msgs.msg import DiagnosticArray
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self._rclpy = rclpy
        self._plant = plant
        self.cycles = 0
        self._context = rclpy.Context()
        rclpy.init(context=self._context, args=[])
        self._node = rclpy.create_node(self.NAME, context=self._context,
                                       start_parameter_services=False)
        self._node.create_subscription(DiagnosticArray, "/diagnostics", self._take, 10)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _take(self, msg) -> None:
        for status in msg.status:
            if status.name == self._plant:
                values = {kv.key: kv.value for kv in status.values}
                self.cycles = max(self.cycles, int(values.get("cycles", 0)))

    def _spin(self) -> None:
        while self._running:
            self._executor.spin_once(timeout_sec=0.1)

    def close(self) -> None:
        self._running = False
        self._thread.join()
        self._executor.shutdown()
        self._node.destroy_node()
        self._rclpy.shutdown(context=self._context)
