"""A wall-clock tick on absolute deadlines, in its own thread, with the garbage collector kept
out of the ticks.

An executor timer fires when the executor gets round to it, between the callbacks of everything
else the node has; a thread that sleeps to t0 + k T has only the tick to do and no drift to
accumulate. The collector pauses a tick wherever allocation happens to trigger it: with
``gc_between_ticks`` the objects of the start-up are frozen out of its reach (``gc.freeze``),
automatic collection is off, and each tick is followed by the collections the automatic policy
would have run by then, at the default thresholds, away from the next deadline.
"""
from __future__ import annotations

import gc
import threading
import time

MAX_BEHIND = 10     # periods a tick may fall behind before the deadlines restart from now


class DeadlineTicker:
    def __init__(self, period: float, tick, gc_between_ticks: bool):
        self.period = period
        self._tick = tick
        self._gc = gc_between_ticks
        self._running = True
        self._thread = threading.Thread(target=self._run, name="deadline-ticker", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        thresholds = keep_collector_out() if self._gc else None
        deadline = time.monotonic()
        while self._running:
            delay = deadline - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            if not self._running:
                break
            self._tick()
            if thresholds:
                collect_due(thresholds)
            deadline += self.period
            if time.monotonic() - deadline > MAX_BEHIND * self.period:
                deadline = time.monotonic()     # after a stall, no burst of ticks to catch up
        if thresholds:
            gc.enable()

    def stop(self) -> None:
        """Stop ticking and wait for a tick in progress to end."""
        self._running = False
        if threading.current_thread() is not self._thread:
            self._thread.join()


def keep_collector_out() -> tuple[int, int, int]:
    """Freeze what exists (the start-up's objects), turn automatic collection off; the
    thresholds it had, for ``collect_due``."""
    thresholds = gc.get_threshold()
    gc.collect()
    gc.freeze()
    gc.disable()
    return thresholds


def collect_due(thresholds) -> None:
    """The collection the automatic policy would run by now, if any: the oldest generation
    whose count has reached its threshold."""
    counts = gc.get_count()
    for generation in (2, 1, 0):
        if thresholds[generation] and counts[generation] >= thresholds[generation]:
            gc.collect(generation)
            return
