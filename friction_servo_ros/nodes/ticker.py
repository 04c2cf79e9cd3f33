"""A wall-clock tick on absolute deadlines, in its own thread, at a real-time priority, with the
garbage collector kept out of the ticks.

An executor timer fires when the executor gets round to it, between the callbacks of everything
else the node has; a thread that sleeps to t0 + k T has only the tick to do and no drift to
accumulate. The collector pauses a tick wherever allocation happens to trigger it: with
``gc_between_ticks`` the objects of the start-up are frozen out of its reach (``gc.freeze``),
automatic collection is off, and each tick is followed by the collections the automatic policy
would have run by then, at the default thresholds, away from the next deadline.

Under the normal scheduler a waking tick waits for a core behind whatever else runs, and on a
loaded machine that is the most of its lateness; SCHED_FIFO puts it first, as ros2_control's
controller_manager puts its update thread (``thread_priority``, 50 by default). Where the
system refuses (no CAP_SYS_NICE, no rtprio limit), the tick runs under the normal scheduler
and the node says so once.

A thread that wakes for its tick while another holds the GIL waits until the holder lets go,
or for the interpreter's switch interval (5 ms) before it may ask for it. In one process with
the other nodes (``servo_loop``) the executor thread holds it much of the time, and while
ticks run the interval is SWITCH_INTERVAL: that took late ticks composed from 3.7 % and 1.7 %
to 1.9 % and 1.0 % in two pairs of runs here (three processes showed no difference).
"""
from __future__ import annotations

import gc
import os
import sys
import threading
import time

MAX_BEHIND = 10     # periods a tick may fall behind before the deadlines restart from now
SWITCH_INTERVAL = 2e-4  # s another thread may hold the GIL while a tick waits for it


class DeadlineTicker:
    def __init__(self, period: float, tick, gc_between_ticks: bool, priority: int = 0, warn=print):
        """``priority``: SCHED_FIFO priority of the tick's thread (0: the normal scheduler);
        ``warn`` is told why, if the system refuses it."""
        self.period = period
        self._tick = tick
        self._gc = gc_between_ticks
        self._priority, self._warn = priority, warn
        self._running = True
        self._thread = threading.Thread(target=self._run, name="deadline-ticker", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        raise_this_thread(self._priority, self._warn)
        switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(min(switch_interval, SWITCH_INTERVAL))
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
        sys.setswitchinterval(switch_interval)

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


def raise_this_thread(priority: int, warn) -> None:
    """The calling thread at ``priority`` (0: left as it is); ``warn`` is told if refused."""
    refused = real_time(priority) if priority else None
    if refused:
        warn(refused)


def real_time(priority: int, thread_id: int = 0) -> str | None:
    """Run the thread ``thread_id`` (0: the calling one) under SCHED_FIFO at ``priority``, or
    under the normal scheduler again for 0. None when done, else why not."""
    try:
        if priority:
            os.sched_setscheduler(thread_id, os.SCHED_FIFO, os.sched_param(priority))
        else:
            os.sched_setscheduler(thread_id, os.SCHED_OTHER, os.sched_param(0))
        return None
    except (OSError, AttributeError) as error:     # AttributeError: not Linux
        return (f"real-time priority {priority} (SCHED_FIFO) refused: {error}; running under "
                f"the normal scheduler. Allow it as for ros2_control: an rtprio limit for the user, "
                f"e.g. '@realtime - rtprio 99' in /etc/security/limits.conf, or "
                f"wall_clock.priority:=0 to ask for none.")
