# SPDX-License-Identifier: Apache-2.0
"""The controller through the nodes after what users do.

A start away from the reference, a lifecycle pause far longer than the plant's command
timeout, a stall of the machine, a large live gain change. The core's side of it is
test_engagement.py.
"""
import bisect
import os
import signal
import time
import warnings

from lifecycle_msgs.msg import Transition
import numpy as np
import pytest

from friction_servo_ros import parameters as P
from friction_servo_ros.core.trajectory import Sinusoid
from friction_servo_ros.nodes.messages import stamp_ns

from ros_harness import CONFIG, Loop, key_values
from test_nodes_live import controller_status, sim_time, wait_for_gain
from test_nodes_lockstep import assert_equals_core, controller_series, offline, run_loop

pytestmark = [pytest.mark.ros, pytest.mark.observe("joint_states", "/diagnostics")]

PAUSE = 5.0         # s: ten times the plant's default command_timeout (0.5 s)
OFFSET = 0.5        # m between the axis at rest and the reference at the start
STALL = 0.15        # s the machine stalls: past the reference's two batches and the carry's 0.1 s
HOST_STALL = 0.05   # s of a command in force that is the host's stall, not the law's doing
STALL_WINDOW = 0.1  # s before a fault in which a stall is its cause
CONTROLLER_STALL = 0.04  # s the controller alone stalls: 40 states pile up for it
FRESH = P.defaults(P.CONTROLLER)["max_state_age"]  # s: older, a state goes unanswered
LAST_WAKES = 0.01   # s after the plant and the controller
WALL_CLOCK = ("-p", "lockstep:=false")
SLOW = Sinusoid(frequency=0.5)  # section 4's reference at half its frequency, for the stall
# On the wall clock the adaptive law needs the projection and the normalised step to hold at all
# on this machine (the benchmark's levers).
WALL_CLOCK_LAW = (*WALL_CLOCK, "-p", "adaptation:=normalized", "-p", "mass_min:=0.1",
                  "-p", "mass_max:=5.0")


def command_ages(observer, since: int = 0, until: int = 2**63,
                 arrivals: bool = False) -> list[tuple[int, float]]:
    """Return how old the command in force was at each of the plant's states, in stamp order.

    (stamp, age in s) for every state stamped from ``since`` to ``until`` (ns), from the first
    command on. A state's effort is the force the plant applied; its age is the time since the
    controller's cycle that commanded that force. Where no cycle recorded did (the stalled
    controller's last state may reach the observer only on its writer's heartbeat, seconds
    later), it is the time the force has been held unchanged. Whatever stalled, the
    controller, the plant or the transport between them, the axis ran on an old command.
    With ``arrivals``, only the states at which a new command came in force: how old the
    controller's answers were, not how long the host held one.
    """
    run = controller_series(observer.received("controller_state"))
    commanded: dict[float, list[int]] = {}     # the cycles that commanded each force, in order
    for stamp, u in zip(run["t_ns"].tolist(), run["u"].tolist()):
        commanded.setdefault(u, []).append(stamp)
    states = sorted((stamp_ns(m.header.stamp), m.effort[0])
                    for m in observer.received("joint_states"))
    ages, held = [], (None, 0)              # the force in force, and the state it came at
    for stamp, force in states:
        arrived = force != held[0]
        if arrived:
            held = (force, stamp)
        cycles = commanded.get(force, [])
        before = bisect.bisect_left(cycles, stamp)
        if before:
            ages.append((stamp, (stamp - cycles[before - 1]) / 1e9, arrived))
        elif ages:
            ages.append((stamp, (stamp - held[1]) / 1e9, arrived))
    return [(stamp, age) for stamp, age, arrived in ages
            if since <= stamp <= until and (arrived or not arrivals)]


def before_the_fault(observer, status) -> list[tuple[int, float]]:
    """Return ``command_ages`` of the STALL_WINDOW before the fault ``status`` reports."""
    seconds, fraction = key_values(status)["halted_at"].split(".")
    fault = int(seconds) * 10**9 + int(fraction.ljust(9, "0"))
    return command_ages(observer, fault - round(STALL_WINDOW * 1e9), fault)


def host_stall(observer, status) -> float | None:
    """Return how long the loop stalled before the fault ``status`` reports, s, if it did.

    On the wall clock a stall of the host that stops the controller, the plant or the
    transport for some 0.05 s at section 4's speeds leaves the axis off the reference by the
    following-error limit under the held command: a fault a real axis would have too, after
    a stall of its loop. The fault may come a few cycles after the stall, as the law pulls
    the axis back at its limit.
    """
    values = key_values(status)
    if "halted_at" not in values:
        return None
    stalled = float(values["halted_after_ms"]) / 1e3 if "halted_after_ms" in values else 0.0
    stalled = max([stalled, *(age for _, age in before_the_fault(observer, status))])
    return stalled if stalled >= HOST_STALL else None


def fault_trace(observer, status) -> str:
    """Return the ages of the command in force before the fault, ms, for a failure's message."""
    ages = " ".join(f"{1e3 * age:.0f}" for _, age in before_the_fault(observer, status))
    return f"ages of the command in force at the states before the fault, ms: {ages}"


def stall_mid_run(observer, loop, nodes, stall: float, before: int, after: int,
                  wake=lambda node: 0.0) -> tuple[list[int], int]:
    """Stop ``nodes`` for ``stall`` s after ``before`` cycles, and stop the loop ``after`` more.

    Each node is stopped and continued by its process group (``SIGSTOP``, ``SIGCONT``), in
    order, ``wake(node)`` s after the one before. Returns the loop's exit codes, and the
    times the first node was stopped and the last continued (ns, the system clock: the
    wall-clock stamps').
    """
    try:
        observer.wait_for(lambda: observer.count("controller_state") >= before, 60,
                          f"{before} cycles")
        stopped = time.time_ns()
        for node in nodes:
            os.killpg(node.process.pid, signal.SIGSTOP)
        time.sleep(stall)
        for node in nodes:
            os.killpg(node.process.pid, signal.SIGCONT)
            woke = time.time_ns()
            time.sleep(wake(node))
        count = observer.count("controller_state")
        observer.wait_for(lambda: observer.count("controller_state") >= count + after, 60,
                          f"{after} cycles after the stall")
    finally:
        codes = loop.stop()
    return codes, (stopped, woke)


def rms(a) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


def window(run: dict, start: float, end: float) -> np.ndarray:
    """Return the samples from ``start`` to ``end`` s after the first (stamps start anywhere)."""
    t = (run["t_ns"] - run["t_ns"][0]) / 1e9
    return (t >= start) & (t < end)


@pytest.mark.parametrize("case", ["case3", "case4", "nn"])
def test_a_reference_half_a_metre_from_the_axis_is_joined_and_tracked(case, observer, tmp_path):
    """Check that a reference 0.5 m from the axis is joined and tracked through the nodes.

    Before engagement case 3 and case 4 diverged from 0.5 m at 1 kHz (the RBF case at its
    5 kHz too). The run is the offline core's, bit for bit, and its last second within 3x of
    the run from section 4's start.
    """
    values = P.load_params_file(CONFIG / f"{case}.yaml")
    values["trajectory"] = {**values.get("trajectory", {}), "sinusoid.offset": OFFSET}
    params = P.write_params_file(tmp_path / "offset.yaml", values, f"{case}, {OFFSET} m off")
    duration = 2.0          # the last second starts 0.5 s after the engagement ends
    ros, _ = run_loop(observer, tmp_path, params, duration)
    core = offline(params, duration)
    assert_equals_core(ros, core)
    assert ros["engage_offset"][0] == -OFFSET and ros["engage_offset"][-1] == 0.0
    nominal = offline(CONFIG / f"{case}.yaml", duration)
    last = nominal.t >= duration - 1.0
    assert not core.diverged[0]
    assert rms(ros["e"][window(ros, duration - 1.0, duration)]) < 3 * rms(nominal.e[last, 0])


@pytest.mark.parametrize("lockstep", [True, pytest.param(False, marks=pytest.mark.serial)],
                         ids=["lockstep", "wall-clock"])
def test_a_pause_far_past_the_command_timeout_then_activate_converges_within_two_seconds(
    lockstep, observer, tmp_path
):
    """Check that after a 5 s pause and activate the law converges within two seconds.

    ``ros2 lifecycle set /controller deactivate``, 5 s, ``activate``: before engagement the
    law met the stopped axis 0.5-1 m off the moving reference and diverged at once ("the law
    diverged ...: not commanding until ~/reset").
    """
    wall, controller = ((), ()) if lockstep else (WALL_CLOCK, WALL_CLOCK_LAW)

    def pause_and_activate(log_dir):
        log_dir.mkdir()
        loop = Loop(log_dir, CONFIG / "case3.yaml", 0.0, plant=wall, controller=controller,
                    trajectory=wall, ready=lambda: observer.wait_matched("controller_state"))
        try:
            # counted in cycles: on the wall clock the stamps are the epoch's
            observer.wait_for(lambda: observer.count("controller_state") >= 2000, 60,
                              "2 s of control")
            assert observer.change_state(Transition.TRANSITION_DEACTIVATE)
            time.sleep(PAUSE)
            count = observer.count("controller_state")
            assert observer.change_state(Transition.TRANSITION_ACTIVATE)
            observer.wait_for(lambda: observer.count("controller_state") >= count + 3000, 60,
                              "3 s of control after activating")
        finally:
            codes = loop.stop()
        assert codes == [0, 0, 0]
        return loop, controller_status(observer)

    loop, status = pause_and_activate(tmp_path / "run")
    if not lockstep and host_stall(observer, status) is not None:
        warnings.warn(f"the host stalled into a fault ({status.message}): the run once more")
        for topic in ("controller_state", "joint_states", "/diagnostics"):
            observer.forget(topic)
        loop, status = pause_and_activate(tmp_path / "again")
    assert "diverged" not in loop.controller.output()
    assert status.level != status.ERROR, "\n".join(
        (status.message, fault_trace(observer, status), loop.plant.output()[-2000:],
         loop.controller.output()[-2000:]))
    run = controller_series(observer.received("controller_state"))
    t = (run["t_ns"] - run["t_ns"][0]) / 1e9
    gap = int(np.argmax(np.diff(t))) + 1
    resumed = t[gap]
    assert resumed - t[gap - 1] > 0.5 * PAUSE            # the axis coasted: sim time went on
    # The law engaged where the axis had come to rest: e = 0 at that sample, the reference
    # offset by the gap to the axis. How far that gap is depends on where the sinusoid has
    # gone in the (wall-clock) pause: 0.048 m in one CI run, metres in others.
    assert run["engage_offset"][gap] != 0.0 and abs(run["e"][gap]) < 1e-9
    before = rms(run["e"][window(run, 1.0, 2.0)])
    after = rms(run["e"][window(run, resumed + 2.0, resumed + 3.0)])
    assert after < 3 * before, (before, after)


@pytest.mark.serial
def test_a_stall_of_the_whole_machine_mid_run_is_ridden_through_without_a_fault(observer,
                                                                               tmp_path):
    """Check that a 0.15 s stall of every node (a host stalling its guest) leaves the law running.

    The plant integrates the stall under the held command, and its next state comes before the
    trajectory's next message. The law met that state with the newest point 0.15 s old, used as
    it is (farther than a carry goes, as a point on another clock): 36 cm of error in one run,
    the reference's 0.15 s of travel, and a fault. It waits for the reference now. The reference
    is section 4's at half its frequency: behind the held command the axis is then off by
    jerk STALL^3 / 6 = 9 mm at most (at 1 Hz, 7 cm: a fault a real axis would have too). The
    host may stretch the stall: in one CI run the axis came out 2.4 cm off, which the jerk
    explains for 0.2 s. So the bound is taken at the stall the plant integrated.
    """
    trajectory = (*WALL_CLOCK, "-p", f"sinusoid.frequency:={SLOW.frequency}")
    loop = Loop(tmp_path, CONFIG / "case3.yaml", 0.0, plant=WALL_CLOCK, controller=WALL_CLOCK_LAW,
                trajectory=trajectory, ready=lambda: observer.wait_matched("controller_state"))
    # the trajectory wakes last, as the process the host runs last
    codes, _ = stall_mid_run(observer, loop, (loop.plant, loop.controller, loop.trajectory),
                             STALL, 2000, 1000,
                             lambda node: LAST_WAKES if node is loop.controller else 0)
    assert codes == [0, 0, 0]
    status = controller_status(observer)
    assert status.level != status.ERROR, (status.message, loop.controller.output()[-3000:])
    assert int(observer.diagnostics("/controller")["late_references"]) > 0
    run = controller_series(observer.received("controller_state"))
    t = (run["t_ns"] - run["t_ns"][0]) / 1e9
    gap = int(np.argmax(np.diff(t))) + 1
    stalled = t[gap] - t[gap - 1]       # as the plant integrated it: the host adds its own
    assert stalled > 0.9 * STALL                            # the stall is in the run
    # Twice the bound: a stale point would be off by the reference's travel, 0.2 m and more.
    bound = 2 * SLOW.amplitude * (2 * np.pi * SLOW.frequency) ** 3 * stalled**3 / 6
    assert np.abs(run["e"][gap:]).max() < bound, (stalled, bound, np.abs(run["e"][gap:gap + 20]))


@pytest.mark.serial
def test_after_a_stall_of_the_controller_alone_it_answers_the_newest_state_not_the_backlog(
    observer, tmp_path
):
    """Check that a controller stalled for 40 ms then answers the plant's newest state.

    The plant's states pile up in the stalled controller's transport, and are delivered in
    turn when it runs again. It answered every one of them: the plant ran on answers to states
    tens of ms old for as long again (one CI run's 5 cm fault, 1 ms after the state before,
    looked so). A state older than max_state_age is history, not answered now; the plant's
    command is fresh again once the stale ones are taken.
    """
    loop = Loop(tmp_path, CONFIG / "case3.yaml", 0.0, plant=WALL_CLOCK, controller=WALL_CLOCK_LAW,
                trajectory=WALL_CLOCK, ready=lambda: observer.wait_matched("controller_state"))
    # some 1.25 s in: the reference's speed is near 0, so the stall alone leaves the axis
    # within the following-error limit
    codes, (stopped, woke) = stall_mid_run(observer, loop, (loop.controller,),
                                           CONTROLLER_STALL, 1250, 500)
    assert codes == [0, 0, 0]
    # No state of the stall that was FRESH old or more when the controller woke is answered:
    # it answered every one, in turn, before.
    cycles = controller_series(observer.received("controller_state"))["t_ns"]
    answered = cycles[(cycles > stopped + 1_000_000) & (cycles < woke - round(FRESH * 1e9))]
    assert not len(answered), ((answered - woke) / 1e6).round(1)
    # At the plant (the states the observer has: a stall of the loop can cost it some), the
    # command in force is fresh again within 0.1 s of the wake. (The stale states are taken
    # one by one: 50 of them held the first fresh answer back by over 20 ms in one run of the
    # whole suite.)
    ages = command_ages(observer, woke, woke + 100_000_000)
    fresh = next((stamp for stamp, age in ages if age < FRESH), None)
    assert not ages or fresh is not None, milliseconds(ages, woke)
    # And no answer after that one is to a stale state. A command held past FRESH there is the
    # host's hiccup, not the law's (one CI run's serial stage: 45 ms at the wake, then fresh,
    # then held again once), so the check is on the answers as they arrive. An answer reaches
    # the plant a transport's delay after the controller found its state fresh: FRESH is
    # doubled for that, still half the stall's 40 ms of backlog.
    late = [(stamp, age) for stamp, age in command_ages(observer, fresh or woke,
                                                        woke + 100_000_000, arrivals=True)
            if age >= 2 * FRESH]
    assert not late, milliseconds(late, woke)


def milliseconds(ages, since: int) -> str:
    """Return ``command_ages`` as 'ms after ``since``:age in ms' pairs, for a message."""
    return " ".join(f"{(stamp - since) / 1e6:.0f}:{1e3 * age:.0f}" for stamp, age in ages)


def test_a_live_k1_change_to_500_and_back_stays_bounded(observer, tmp_path):
    """Check that k1 = 80 -> 500 -> 80 on case 3 in lockstep stays bounded.

    k1 T / m = 0.5 at 500, inside the sampled loop's limit of 2, and the law carries its
    estimates through both changes.
    """
    loop = Loop(tmp_path, CONFIG / "case3.yaml", 0.0,        # runs until stopped
                ready=lambda: observer.wait_matched("controller_state"))
    try:
        observer.wait_for(lambda: sim_time(observer) >= 2.0, 60, "2 s of control")
        assert observer.set_parameters("controller", k1=500.0)[0].successful
        wait_for_gain(observer, 500.0, then=2.0)
        assert observer.set_parameters("controller", k1=80.0)[0].successful
        wait_for_gain(observer, 80.0, then=2.0)
    finally:
        codes = loop.stop()
    assert codes == [0, 0, 0]
    assert "diverged" not in loop.controller.output()
    run = controller_series(observer.received("controller_state"))
    gain = np.divide(run["u_feedback"], run["r"], out=np.full_like(run["r"], np.nan),
                     where=run["r"] != 0)
    assert np.isclose(gain, 500.0).any() and np.isclose(gain[-100:], 80.0).all()
    assert np.all(np.isfinite(run["u"])) and np.abs(run["e"]).max() < 0.05
    nominal = offline(CONFIG / "case3.yaml", 6.0)
    end = (run["t_ns"][-1] - run["t_ns"][0]) / 1e9
    assert rms(run["e"][window(run, end - 1.0, end)]) < 3 * rms(nominal.e[nominal.t >= 5.0, 0])
