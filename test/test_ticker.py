# SPDX-License-Identifier: Apache-2.0
"""The wall-clock tick's thread: its real-time priority, and what it says where that is refused."""
import gc
import os
import sys
import threading
import time

import pytest

from friction_servo_ros.nodes import ticker
from friction_servo_ros.nodes.ticker import DeadlineTicker, real_time


def fifo_allowed() -> bool:
    """Whether this machine lets a thread of this process run under SCHED_FIFO."""
    result = []

    def probe():
        result.append(real_time(1) is None)
        real_time(0)
    thread = threading.Thread(target=probe)
    thread.start()
    thread.join()
    return result[0]


def policy_of_ticks(priority: int) -> tuple[list, list]:
    """(scheduling policy, priority) seen from inside the first ticks, and the warnings."""
    seen, warnings, done = [], [], threading.Event()

    def tick():
        seen.append((os.sched_getscheduler(0), os.sched_getparam(0).sched_priority))
        if len(seen) == 3:
            done.set()

    clock = DeadlineTicker(
        0.002, tick, gc_between_ticks=False, priority=priority, warn=warnings.append
    )
    assert done.wait(10), "no ticks"
    clock.stop()
    return seen, warnings


def test_while_it_ticks_no_thread_holds_the_gil_longer_than_the_switch_interval():
    before, during = sys.getswitchinterval(), []
    clock = DeadlineTicker(
        0.002, lambda: during.append(sys.getswitchinterval()), gc_between_ticks=False
    )
    while not during:
        time.sleep(0.01)
    clock.stop()
    assert during[0] == pytest.approx(ticker.SWITCH_INTERVAL) and during[0] < before
    assert sys.getswitchinterval() == before      # the process's own again once it stops


@pytest.mark.skipif(not fifo_allowed(), reason="this machine refuses SCHED_FIFO to this process")
def test_the_ticks_run_at_the_priority_asked_and_the_caller_keeps_its_own():
    seen, warnings = policy_of_ticks(7)
    assert set(seen) == {(os.SCHED_FIFO, 7)} and warnings == []
    assert os.sched_getscheduler(0) == os.SCHED_OTHER     # only the tick's thread was raised
    seen, warnings = policy_of_ticks(0)
    assert set(seen) == {(os.SCHED_OTHER, 0)} and warnings == []


def test_a_refused_priority_leaves_the_normal_scheduler_and_says_how_to_allow_it(monkeypatch):
    def refuse(*_):
        raise PermissionError(1, "Operation not permitted")
    monkeypatch.setattr(ticker.os, "sched_setscheduler", refuse)
    seen, warnings = policy_of_ticks(50)
    assert set(seen) == {(os.SCHED_OTHER, 0)}
    assert len(warnings) == 1
    assert "priority 50 (SCHED_FIFO) refused: [Errno 1] Operation not permitted" in warnings[0]
    assert "rtprio" in warnings[0] and "wall_clock.priority:=0" in warnings[0]


def test_the_collector_stays_out_until_the_last_node_that_keeps_it_out_lets_go():
    assert gc.isenabled()
    first = ticker.claim_collector()       # the plant's ticks, say
    second = ticker.claim_collector()      # the controller's cycles, in the same process
    try:
        assert first == second == gc.get_threshold() and not gc.isenabled()
        ticker.release_collector()         # the controller is deactivated
        assert not gc.isenabled()          # the plant still ticks
    finally:
        ticker.release_collector()
    assert gc.isenabled()


@pytest.mark.skipif(not fifo_allowed(), reason="this machine refuses SCHED_FIFO to this process")
def test_a_thread_keeps_the_highest_priority_still_claimed_on_it():
    seen = []

    def executor_thread():     # as servo_loop's, which the trajectory and the controller raise
        policy = lambda: (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)  # noqa: E731
        trajectory = ticker.claim_thread(5, seen.append)
        controller = ticker.claim_thread(7, seen.append)
        seen.append(policy())
        ticker.release_thread(controller, 7)     # the controller is deactivated
        seen.append(policy())
        ticker.release_thread(trajectory, 5)
        seen.append(policy())
        seen.append(ticker.claim_thread(0, seen.append))    # 0 asks for nothing
    thread = threading.Thread(target=executor_thread)
    thread.start()
    thread.join()
    assert seen == [(os.SCHED_FIFO, 7), (os.SCHED_FIFO, 5), (os.SCHED_OTHER, 0), None]
    assert ticker._threads == {}


def test_a_tick_that_raises_ends_the_ticking_and_is_handed_on():
    """The plant's tick once died in silence (a publish the middleware refused): the run hung."""
    ticks, failures = [], []

    def tick():
        ticks.append(time.monotonic())
        if len(ticks) == 3:
            raise RuntimeError("cannot publish data")
    ticker = DeadlineTicker(1e-3, tick, gc_between_ticks=False, on_error=failures.append)
    deadline = time.monotonic() + 5.0
    while not failures and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.05)
    ticker.stop()
    assert [str(f) for f in failures] == ["cannot publish data"] and len(ticks) == 3


@pytest.mark.parametrize("stalled_read", [0, 1], ids=["after the first", "after the second"])
def test_the_two_clocks_are_read_at_one_instant_through_a_stall_between_the_reads(stalled_read):
    """Check that a stall of the machine among the clock reads does not pair two instants.

    A state is advanced to the monotonic time and stamped with the ROS time: in one CI run
    SIGSTOP came between the two reads, the state was stamped 0.2 s late, and across the gap
    the axis seemed to move one period's worth. A stall of 0.2 s comes after the
    ``stalled_read``-th read of three (monotonic, ROS, monotonic).
    """
    offset, stall, wall = 1.7e9, 0.2, [100.0]   # ROS time - monotonic; the host's true time

    def reading(clock):
        def read():
            value = clock(wall[0])
            wall[0] += 1e-6
            reads[0] += 1
            if reads[0] == stalled_read + 1:
                wall[0] += stall
            return value
        return read
    reads = [0]
    now, ros = ticker.read_clocks(reading(lambda t: t), reading(lambda t: t + offset), 1e-4)
    assert ros - now == pytest.approx(offset, abs=1e-5)
