# SPDX-License-Identifier: Apache-2.0
"""A wall-clock tick on absolute deadlines, in its own thread, at a real-time priority.

The garbage collector is kept out of the ticks.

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

The collector and a thread's scheduling belong to the process, and in one process several
nodes ask for them (in ``servo_loop`` the plant keeps the collector out of its ticks, the
controller out of its cycles, and the controller and the trajectory raise the executor's
thread). Each node claims what it needs and lets go of its own claim: one node's deactivate
does not undo what another still asks for.
"""
from __future__ import annotations

import gc
import os
import sys
import threading
import time

CLOCK_READS = 3     # tries at reading the two clocks with no stall between the reads
MAX_BEHIND = 10     # periods a tick may fall behind before the deadlines restart from now
SWITCH_INTERVAL = 2e-4  # s another thread may hold the GIL while a tick waits for it


def read_clocks(monotonic, ros_now, tolerance: float):
    """Return ``(monotonic(), ros_now())`` read at one instant, to within ``tolerance`` s.

    A tick advances the axis to the monotonic time and stamps its state with the ROS time. A
    stall of the machine between the two reads (SIGSTOP, a host stalling its guest) paired
    instants 0.2 s apart in one CI run: the state seemed to stand still over the stall and to
    jump a period after. The ROS read is bracketed by two monotonic ones, and taken again when
    the bracket is wider than ``tolerance``; on a host that stalls every try the last is kept.
    """
    for _ in range(CLOCK_READS):
        before = monotonic()
        ros = ros_now()
        now = monotonic()
        if now - before <= tolerance:
            break
    return now, ros


class DeadlineTicker:
    def __init__(self, period: float, tick, gc_between_ticks: bool, priority: int = 0, warn=print,
                 on_error=None):
        """Set up the tick; ``priority`` is its thread's SCHED_FIFO priority (0: normal).

        ``warn`` is told why, if the system refuses it. A tick that raises ends the ticking
        and is handed to ``on_error`` (by default raised, which ends the thread): a thread that
        died in silence left a plant that never ticked again and a run that never ended.
        """
        self.period = period
        self._tick = tick
        self._on_error = on_error
        self._gc = gc_between_ticks
        self._priority, self._warn = priority, warn
        self._running = True
        self._thread = threading.Thread(target=self._run, name="deadline-ticker", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        claimed = claim_thread(self._priority, self._warn)
        switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(min(switch_interval, SWITCH_INTERVAL))
        thresholds = claim_collector() if self._gc else None
        deadline = time.monotonic()
        while self._running:
            delay = deadline - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            if not self._running:
                break
            try:
                self._tick()
            except Exception as error:
                self._running = False
                if self._on_error is None:
                    raise
                self._on_error(error)
                break
            if thresholds:
                collect_due(thresholds)
            deadline += self.period
            if time.monotonic() - deadline > MAX_BEHIND * self.period:
                deadline = time.monotonic()     # after a stall, no burst of ticks to catch up
        if thresholds:
            release_collector()
        release_thread(claimed, self._priority)     # its id may go to another thread next
        sys.setswitchinterval(switch_interval)

    def stop(self) -> None:
        """Stop ticking and wait for a tick in progress to end."""
        self._running = False
        if threading.current_thread() is not self._thread:
            self._thread.join()


_claims = threading.Lock()
_collector: list[tuple[int, int, int]] = []    # one entry a claim: the thresholds it found
_threads: dict[int, list[int]] = {}            # native thread id: the priorities claimed on it


def claim_collector() -> tuple[int, int, int]:
    """Keep the collector out for one more claimant; return the thresholds it had.

    At the first claim, collect and freeze what exists (the start-up's objects) and turn
    automatic collection off. The thresholds automatic collection had are for ``collect_due``.
    """
    with _claims:
        if not _collector:
            thresholds = gc.get_threshold()
            gc.collect()
            gc.freeze()
            gc.disable()
            _collector.append(thresholds)
        else:
            _collector.append(_collector[0])
        return _collector[0]


def release_collector() -> None:
    """One claim of the collector less; the last one gone, automatic collection is back.

    And the start-up's objects are in its reach again: among them is what frees the DDS
    participant, which a process that exits with it frozen leaves in /dev/shm as a dead one's.
    """
    with _claims:
        _collector.pop()
        if not _collector:
            gc.unfreeze()
            gc.enable()


def collect_due(thresholds) -> None:
    """Run the collection the automatic policy would run by now, if any.

    That is of the oldest generation whose count has reached its threshold.
    """
    counts = gc.get_count()
    for generation in (2, 1, 0):
        if thresholds[generation] and counts[generation] >= thresholds[generation]:
            gc.collect(generation)
            return


def claim_thread(priority: int, warn) -> int | None:
    """Put the calling thread at ``priority`` (0: left as it is) while this claim holds.

    ``warn`` is told if the system refuses. Returns the thread's native id, for
    ``release_thread``, or None where nothing was claimed.
    """
    if not priority:
        return None
    thread_id = threading.get_native_id()
    with _claims:
        refused = real_time(max([priority, *_threads.get(thread_id, [])]))
        if refused:
            warn(refused)
            return None
        _threads.setdefault(thread_id, []).append(priority)
    return thread_id


def release_thread(thread_id: int | None, priority: int) -> None:
    """Take one claim of ``priority`` off the thread ``thread_id``.

    The thread goes to the highest priority still claimed on it, or under the normal scheduler.
    """
    if thread_id is None:
        return
    with _claims:
        claims = _threads[thread_id]
        claims.remove(priority)
        real_time(max(claims, default=0), thread_id)
        if not claims:
            del _threads[thread_id]


def real_time(priority: int, thread_id: int = 0) -> str | None:
    """Run the thread ``thread_id`` (0: the calling one) under SCHED_FIFO at ``priority``.

    For 0 it runs under the normal scheduler again. Returns None when done, else why not.
    """
    try:
        if priority:
            os.sched_setscheduler(thread_id, os.SCHED_FIFO, os.sched_param(priority))
        else:
            os.sched_setscheduler(thread_id, os.SCHED_OTHER, os.sched_param(0))
        return None
    except (OSError, AttributeError) as error:     # AttributeError: not Linux
        return (
            f"real-time priority {priority} (SCHED_FIFO) refused: {error}; running under "
            f"the normal scheduler. Allow it as for ros2_control: an rtprio limit for the user, "
            f"e.g. '@realtime - rtprio 99' in /etc/security/limits.conf, or "
            f"wall_clock.priority:=0 to ask for none."
        )
