# SPDX-License-Identifier: Apache-2.0
"""Live behaviour of the nodes: parameter services, restarts, bad input, the wall clock.

A controller killed and restarted, bad messages, the wall-clock mode, and clear errors for bad
parameter files.
"""
import math
import os
import signal
import subprocess
import time

from lifecycle_msgs.msg import Transition
import numpy as np
import pytest
from rcl_interfaces.msg import ParameterType
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from friction_servo_ros import parameters as P
from friction_servo_ros.nodes.messages import time_msg

from ros_harness import CONFIG, ENV, EXACT, Loop, NodeProcess, executable, figures
from test_nodes_lockstep import controller_series
from test_ticker import fifo_allowed

pytestmark = [pytest.mark.ros, pytest.mark.observe("joint_states", "/diagnostics")]


def sim_time(observer) -> float:
    states = observer.received("controller_state")
    return states[-1].header.stamp.sec + states[-1].header.stamp.nanosec * 1e-9 if states else -1.0


def wait_for_gain(observer, k1: float, then: float) -> float:
    """Wait for a cycle heard with feedback gain ``k1``, then ``then`` s of sim time after it.

    A successful set_parameters answer means the controller has the value, but the loop runs
    faster than real time and the observer hears it some way behind: a run of fixed length can
    end before the change shows (one CI run ended at 6 s with every cycle still at the old
    gain). So the run goes on until stopped, and this waits for the change itself.
    """
    def heard():
        state = observer.received("controller_state")[-1]
        u_feedback, r = (state.position[list(state.name).index(n)] for n in ("u_feedback", "r"))
        return r != 0 and math.isclose(u_feedback / r, k1) and sim_time(observer)
    applied = observer.wait_for(heard, 60, f"a cycle at k1 = {k1}")
    observer.wait_for(lambda: sim_time(observer) >= applied + then, 60,
                      f"{then} s of sim time at k1 = {k1}")
    return applied


def fifo_threads(pid: int) -> list[tuple[int, int]]:
    """(thread id, priority) of each thread of process ``pid`` under SCHED_FIFO."""
    found = []
    for thread in map(int, os.listdir(f"/proc/{pid}/task")):
        try:
            if os.sched_getscheduler(thread) == os.SCHED_FIFO:
                found.append((thread, os.sched_getparam(thread).sched_priority))
        except ProcessLookupError:      # a thread that ended meanwhile
            pass
    return found


def start(observer, tmp_path, params_file, duration, **kwargs) -> Loop:
    return Loop(
        tmp_path,
        params_file,
        duration,
        ready=lambda: observer.wait_matched("controller_state"),
        **kwargs,
    )


def test_live_k1_change_is_applied_between_cycles_and_bad_values_change_nothing(
    observer, tmp_path
):
    loop = start(observer, tmp_path, CONFIG / "case1.yaml", 0.0)       # runs until stopped
    try:
        observer.wait_for(lambda: sim_time(observer) >= 1.0, 60, "1 s of sim time")
        rejected = observer.set_parameters("controller", k1=-5.0)[0]
        assert not rejected.successful and "k1 out of range Min: 0.0, Max: inf" in rejected.reason
        wrong_length = observer.set_parameters("controller", gamma=[0.1, 0.1, 0.1])[0]
        assert not wrong_length.successful and "gamma has 3 entries" in wrong_length.reason
        read_only = observer.set_parameters("controller", rate=2000.0)[0]
        assert not read_only.successful and "read-only" in read_only.reason
        for bad in (-1.0, float("nan"), float("inf")):        # the limit, and the loop's delay
            limit = observer.set_parameters("controller", u_max=bad)[0]
            assert not limit.successful and "u_max" in limit.reason, limit.reason
        delay = observer.set_parameters("plant", command_delay=0.001)[0]
        assert not delay.successful and "read-only" in delay.reason
        observer.wait_for(lambda: sim_time(observer) >= 2.0, 60, "2 s of sim time")
        assert observer.set_parameters("controller", k1=80.0)[0].successful
        wait_for_gain(observer, 80.0, then=2.5)
    finally:
        codes = loop.stop()
    assert codes == [0, 0, 0]
    run = controller_series(observer.received("controller_state"))
    t = run["t_ns"] / 1e9
    gain = np.divide(run["u_feedback"], run["r"], out=np.full_like(t, np.nan), where=run["r"] != 0)
    assert np.isclose(gain, 80.0).any(), "k1 = 80 was never applied within the run"
    switch = np.argmax(np.isclose(gain, 80.0))
    assert t[switch] >= 2.0                            # applied between two cycles, once
    assert np.allclose(gain[:switch][run["r"][:switch] != 0], 10.0)
    assert np.allclose(gain[switch:][run["r"][switch:] != 0], 80.0)
    assert np.abs(run["u"]).max() <= 100.0 and not run["fault"].any()   # the limits untouched
    before = np.sqrt(np.mean(run["e"][(t >= 1.0) & (t < 2.0)] ** 2))
    after = np.sqrt(np.mean(run["e"][(t >= t[switch] + 1.0) & (t < t[switch] + 2.0)] ** 2))
    assert after < 0.5 * before


def test_describe_parameters_gives_descriptions_ranges_and_read_only(observer, tmp_path):
    loop = start(observer, tmp_path, CONFIG / "case3.yaml", 30.0)
    try:
        k1, rate, robust, gamma = observer.describe_parameters(
            "controller", "k1", "rate", "robust", "gamma"
        )
        assert k1.type == ParameterType.PARAMETER_DOUBLE and "k1 of (30)" in k1.description
        assert k1.floating_point_range[0].from_value == 0.0
        assert math.isinf(k1.floating_point_range[0].to_value)
        assert rate.read_only and not k1.read_only
        assert "tanh" in robust.additional_constraints
        assert gamma.type == ParameterType.PARAMETER_DOUBLE_ARRAY
        friction = observer.describe_parameters("plant", "friction.model")[0]
        assert "lugre" in friction.additional_constraints
    finally:
        loop.stop()


def test_switching_the_regressor_live_keeps_the_surviving_estimates(observer, tmp_path):
    """Check that a live regressor switch keeps the surviving estimates, by name.

    case2 [coulomb, viscous] to [drag, viscous, coulomb]: the terms change places, so a rule
    that kept estimates by position would give drag the Coulomb estimate. The first cycle after
    the switch must be, to rounding, the kept estimates plus one update of the law by hand.
    """
    # Until stopped: under load the change can take seconds to arrive, and a run of fixed
    # length could end before it (seen with a second test worker beside it).
    loop = start(observer, tmp_path, CONFIG / "case2.yaml", 0.0)
    try:
        observer.wait_for(lambda: sim_time(observer) >= 1.0, 60, "1 s of sim time")
        result = observer.set_parameters("controller", regressor="custom",
                                         terms=["drag", "viscous", "coulomb"])
        assert all(r.successful for r in result)
        observer.wait_for(lambda: any("theta.drag" in m.name for m in
                                      observer.received("controller_state")), 60, "the switch")
        answer = observer.call(Trigger, "/controller/reset", Trigger.Request())
        assert answer.success
        after = sim_time(observer)
        observer.wait_for(lambda: sim_time(observer) >= after + 0.5, 60, "0.5 s after the reset")
    finally:
        codes = loop.stop()
    assert codes == [0, 0, 0]
    states = observer.received("controller_state")
    first_new = next(i for i, m in enumerate(states) if "theta.drag" in m.name)
    old, new = (dict(zip(m.name, m.position)) for m in states[first_new - 1:first_new + 1])
    # adapted, each clearly off its theta^(0) = 0, so that which one was kept shows
    assert min(abs(old["theta.m"]), abs(old["theta.coulomb"]), abs(old["theta.viscous"])) > 0.02
    v, gamma, period = new["x_dot"], 0.1, 1e-3            # case2: Gamma = 0.1, 1 kHz
    phi = {"m": new["xr_ddot"], "drag": abs(v) * v, "viscous": v, "coulomb": np.sign(v)}
    kept = {"m": old["theta.m"], "drag": 0.0, "viscous": old["theta.viscous"],
            "coulomb": old["theta.coulomb"]}
    for label, before in kept.items():
        assert new[f"theta.{label}"] == pytest.approx(
            before + period * gamma * phi[label] * new["r"], rel=1e-12, abs=1e-15
        ), label
    after_reset = [dict(zip(m.name, m.position)) for m in states[first_new:]]
    assert any(abs(s["theta.m"]) < 1e-3 and abs(s["theta.coulomb"]) < 1e-3 for s in after_reset)


def coast_bound(v0: float, u0: float, m: float, fc: float, tau: float) -> tuple[float, float]:
    """Return (distance, sim time) within which a coasting axis comes to rest.

    The axis moves at v0 under a held force u0 that fades with time constant tau, and Coulomb
    friction fc stops it (LuGre's sliding friction is at least fc). The fading force gives at
    most the impulse |u0| tau, so the speed stays below V = |v0| + |u0| tau / m. After
    t1 = tau ln(max(|u0|, fc) / (0.05 fc)) the force is below 0.05 fc, and friction decelerates
    the axis by at least 0.95 fc / m until it stops: distance <= V t1 + m V^2 / (1.9 fc),
    time <= t1 + m V / (0.95 fc).
    """
    speed = abs(v0) + abs(u0) * tau / m
    t1 = tau * math.log(max(abs(u0), fc) / (0.05 * fc))
    return speed * t1 + m * speed ** 2 / (1.9 * fc), t1 + m * speed / (0.95 * fc)


@pytest.mark.serial
def test_a_killed_controller_leaves_the_axis_at_rest_and_a_new_one_resumes(observer, tmp_path):
    """Check that a killed controller leaves the axis at rest and a new one takes it over.

    SIGKILL, with the default command_timeout (0.5 s) and command_decay (0.02 s): the plant
    coasts in real time with the held command fading, and friction brings the axis to rest
    within the bound derived from the decay and the friction. The PID-type law takes the axis
    over again from wherever it stopped (the adaptive laws' mass estimate does not survive a
    restart metres away from the reference at 1 kHz).
    """
    loop = start(observer, tmp_path, CONFIG / "pid.yaml", 0.0)
    restarted = None
    try:
        observer.wait_for(lambda: sim_time(observer) >= 1.0, 60, "1 s of sim time")
        assert loop.controller.kill() == -signal.SIGKILL
        # the controller's last word: the state it saw and the command it sent
        last = observer.wait_for(lambda: last_if_quiet(observer), 30, "the last controller state")
        d = dict(zip(last.name, last.position))
        defaults = P.defaults(P.PLANT)
        plant = P.plant_config(defaults)
        distance, rest_time = coast_bound(d["x_dot"], d["u"], plant.mass, plant.friction.fc,
                                          defaults["command_decay"])
        killed_at = sim_time(observer)
        # coasting in real time: wait until the plant has run past the time bound
        observer.wait_for(lambda: states_after(observer, killed_at + rest_time + 0.2), 60,
                          f"the plant {rest_time:.1f} s of sim time past the kill")
        assert loop.plant.running(), loop.plant.output()
        rest = states_after(observer, killed_at + rest_time + 0.2)[-1]
        assert abs(rest.velocity[0]) < 1e-3, rest
        assert abs(rest.position[0] - d["x"]) <= distance, (rest.position[0], d["x"], distance)
        assert abs(rest.effort[0]) < 1e-3 * max(abs(d["u"]), 1.0)      # the command has faded
        assert int(observer.diagnostics("/plant").get("missed_commands", 0)) > 1000
        # Metres from the reference, as the axis may have coasted. Joined over a fixed 0.5 s,
        # that asked up to 40 m/s^2, which the PID-type law (no mass term) followed more than
        # its 10 cm behind: its following-error fault tripped once the axis had coasted 1.7 m.
        # The join now keeps to engage.speed.
        restarted = NodeProcess("controller_node", "--params-file", str(CONFIG / "pid.yaml"),
                                log_dir=tmp_path)
        resumed_from = observer.count("controller_state")
        observer.wait_for(lambda: observer.count("controller_state") > resumed_from + 2000,
                          120, "2000 cycles of the restarted controller")
        recent = observer.received("controller_state")[-500:]
        e = np.array([m.position[list(m.name).index("e")] for m in recent])
        assert np.sqrt(np.mean(e ** 2)) < 0.06            # tracking again (k1 = 10: 0.03 RMS)
        assert restarted.stop() == 0
    finally:
        if restarted is not None:
            restarted.stop()
        loop.stop()


def last_if_quiet(observer):
    """Return the last controller state once no new one came for a second (it is gone)."""
    count = observer.count("controller_state")
    time.sleep(1.0)
    return (
        observer.received("controller_state")[-1]
        if observer.count("controller_state") == count
        else None
    )


def states_after(observer, t: float) -> list:
    return [m for m in observer.received("joint_states")
            if m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 > t]


def test_a_controller_that_comes_after_t_0_was_offered_starts_the_run_at_once(observer,
                                                                              tmp_path):
    """Check that a lockstep plant offers t_0 again within 0.5 s, whatever its command_timeout.

    A controller that comes after an offer of t_0, or matches the state's publisher only
    after it, never gets that offer. The plant offered t_0 again only after command_timeout,
    and the exact runs of the tests set it to 60 s: one start in a few waited that minute.
    """
    params = ("--params-file", str(CONFIG / "case3.yaml"))
    plant = NodeProcess("plant_node", *params, *EXACT, "-p", "duration:=0.5",
                        "-p", "wait_for_clock_subscribers:=0", log_dir=tmp_path)
    others = []
    try:
        observer.wait_for(lambda: observer.count("joint_states") > 0, 30, "t_0 offered")
        others = [NodeProcess(name, *params, log_dir=tmp_path)
                  for name in ("controller_node", "trajectory_node")]
        try:
            code = plant.wait(timeout=30)
        except subprocess.TimeoutExpired:
            pytest.fail("no run within 30 s of the controller's start:\n" + plant.output())
        assert code == 0, plant.output()
    finally:
        for process in (plant, *others):
            process.stop()


def test_answers_to_t_0_offered_again_are_not_stale_commands(observer, tmp_path):
    """Check that a controller slow to answer t_0 does not turn the plant's status to WARN.

    A controller that takes longer than OFFER_AGAIN to answer its first state (its first
    cycle compiles) is offered t_0 again, and answers each offer with the same command. The
    plant, on at t_1 after the first answer, counted the others as stale commands: a run that
    went as it should was reported as one that missed. This test plays that controller.
    """
    command = observer.node.create_publisher(JointState, "command", 10)
    plant = NodeProcess("plant_node", *EXACT, "-p", "duration:=0.002",
                        "-p", "wait_for_clock_subscribers:=0", log_dir=tmp_path)
    answered = 0

    def offers_of(stamp_ns: int) -> int:
        return sum(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == stamp_ns
                   for m in observer.received("joint_states"))

    def answer(stamp_ns: int) -> None:
        command.publish(JointState(header=Header(stamp=time_msg(stamp_ns)), name=["axis"],
                                   effort=[0.0]))

    def every_offer_answered_until_t_1() -> bool:
        nonlocal answered
        offers = offers_of(0)
        if offers >= 3:         # slow: the first answer comes after the third offer
            for _ in range(offers - answered):
                answer(0)
            answered = offers
        return offers_of(1_000_000) > 0
    try:
        observer.wait_for(every_offer_answered_until_t_1, 30, "t_1, t_0 answered as offered")
        answer(1_000_000)
        assert plant.wait(timeout=30) == 0, plant.output()
    finally:
        plant.stop()
    counts = figures(plant.output(), "plant")
    assert "stale_commands" not in counts, plant.output()
    assert answered >= 3 and int(counts["answered_repeats"]) >= 1, (answered, counts)


def test_bad_messages_are_counted_and_ignored(observer, tmp_path):
    intruder = observer.node.create_publisher(JointState, "command", 10)
    bad_state = observer.node.create_publisher(JointState, "joint_states", 10)
    loop = start(observer, tmp_path, CONFIG / "case3.yaml", 0.0)       # runs until stopped
    try:
        observer.wait_for(lambda: sim_time(observer) >= 0.5, 60, "0.5 s of sim time")
        # A publisher that has matched a subscription may still be unknown to that subscriber,
        # which then skips what it sends (volatile): probe until both nodes have counted a
        # probe, with counters the test does not check (a stale command, another joint's state).
        def probes_counted():
            intruder.publish(JointState(name=["axis"], effort=[0.0]))        # stamp 0: stale
            bad_state.publish(JointState(name=["other_axis"], position=[0.0], velocity=[0.0]))
            return (observer.diagnostics("/plant").get("stale_commands")
                    and observer.diagnostics("/controller").get("dropped_wrong_joint"))
        observer.wait_for(probes_counted, 60, "both nodes to count a probe")
        for msg in (JointState(name=["axis"], effort=[math.nan]),
                    JointState(name=["other_axis"], effort=[1.0]),
                    JointState(name=["axis"], effort=[]),
                    JointState(name=["axis"], effort=[math.inf])):
            intruder.publish(msg)
        for msg in (JointState(name=["axis"], position=[math.nan], velocity=[0.0]),
                    JointState(name=["axis"], position=[], velocity=[])):
            bad_state.publish(msg)
        bad_at = sim_time(observer)

        def drops(node, *keys):
            return tuple(observer.diagnostics(node).get(k) for k in keys)
        observer.wait_for(
            lambda: (
                drops("/plant", "dropped_nan", "dropped_wrong_joint", "dropped_empty")
                == ("2", "1", "1")
            ),
            30,
            "the plant's drops",
        )
        observer.wait_for(
            lambda: drops("/controller", "dropped_nan", "dropped_empty") == ("1", "1"),
            30,
            "the controller's drops",
        )
        observer.wait_for(lambda: sim_time(observer) >= bad_at + 1.5, 60, "1.5 s more of sim time")
    finally:
        codes = loop.stop()
    assert codes == [0, 0, 0]
    run = controller_series(observer.received("controller_state"))
    assert np.all(np.isfinite(run["u"])) and np.sqrt(np.mean(run["e"][-1000:] ** 2)) < 1e-3


@pytest.mark.serial
def test_wall_clock_mode_tracks(observer, tmp_path):
    """Check that the wall-clock loop tracks.

    The plant is on its wall timer, the PID-type law on whatever states reach it, each met with
    the reference at its own time. (The adaptive cases on the wall clock, with projection and
    the normalised step, are in the benchmark: a minute's run is no test.)
    """
    wall = ("-p", "lockstep:=false")
    # Not a test of the faults: a stall of this host once took the axis 10 cm off (r = 6 m/s)
    # and pid.yaml's following-error fault halted the law, which then could not track. Limits
    # that a stall does not reach leave the test to what it checks.
    tolerant = ("-p", "following_error_limit:=1.0", "-p", "saturation_timeout:=2.0")
    loop = start(observer, tmp_path, CONFIG / "pid.yaml", 0.0, plant=wall,
                 controller=(*wall, "-p", "k1:=50.0", *tolerant), trajectory=wall)
    try:
        observer.wait_for(lambda: observer.count("controller_state") > 3000, 60,
                          "3 s of wall-clock control")
        nodes = {"plant": loop.plant, "controller": loop.controller, "trajectory": loop.trajectory}
        raised = {name: fifo_threads(node.process.pid) for name, node in nodes.items()}
        # Deactivated, the controller's thread is back under the normal scheduler; active
        # again, it is raised again at its first cycle.
        assert observer.change_state(Transition.TRANSITION_DEACTIVATE)
        assert fifo_threads(loop.controller.process.pid) == []
        assert observer.change_state(Transition.TRANSITION_ACTIVATE)
        count = observer.count("controller_state")
        observer.wait_for(lambda: observer.count("controller_state") > count + 2000, 60,
                          "2 s of wall-clock control after activating again")
        assert fifo_threads(loop.controller.process.pid) == raised["controller"]
    finally:
        codes = loop.stop()
    assert codes == [0, 0, 0]
    # The threads on the loop's path at wall_clock.priority (50) where the machine allows it:
    # the plant's tick thread; the executor threads, the main ones, of the plant (it takes the
    # commands in), the controller and the trajectory, and the thread from which the
    # trajectory's EventsExecutor fires its timer (started with the timer); nothing else (no
    # thread a library started from one of them).
    if fifo_allowed():
        assert len(raised["plant"]) == 2 and (loop.plant.process.pid, 50) in raised["plant"]
        assert all(priority == 50 for _, priority in raised["plant"]), raised
        assert raised["controller"] == [(loop.controller.process.pid, 50)], raised
        assert raised["trajectory"][0] == (loop.trajectory.process.pid, 50), raised
        assert len(raised["trajectory"]) == 2 and raised["trajectory"][1][1] == 50, raised
        assert not any("refused" in node.output() for node in nodes.values())
    else:
        assert raised == {name: [] for name in nodes}
        assert all("wall_clock.priority:=0" in node.output() for node in nodes.values())
    states = observer.received("controller_state")
    t_ns = np.array([m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec for m in states])
    x, xd, vd = (np.array([m.position[list(m.name).index(k)] for m in states])
                 for k in ("x", "xd", "xd_dot"))
    # Each state meets the reference at its own stamp: the start of the sinusoid that each
    # sample's (xd, xd') puts it on is the same for all. Carried from the point at or before
    # the state, under a period, the Taylor step's xd' is off by jerk T^2 / 2 at most, 0.5 us
    # of phase; from a point k periods off, k^2 times that (the newest point as it came, up to
    # a period and a delivery old, scattered it by a millisecond). A trajectory stalled for
    # over ten periods is the exception, used as it is and counted.
    reference = P.trajectory(P.defaults(P.TRAJECTORY))
    w, period = 2 * np.pi * reference.frequency, 1 / reference.frequency
    origin = (t_ns - t_ns[0]) / 1e9 - np.arctan2(xd * w, vd) / w
    scatter = (origin - origin[0] + period / 2) % period - period / 2
    assert np.percentile(np.abs(scatter), 99) < 2e-6, np.percentile(np.abs(scatter), [50, 99, 100])
    # ... and the first cycle meets the reference near its start: the reference waits for the
    # controller (wait_for_subscribers, start_delay), then starts 50 ms after a first message
    # that the subscribers acknowledge meanwhile (one that does not in time joins it running:
    # 0.36 s after the start once, in the suite under load). The start never moves: a start
    # moved for a late acknowledgement made the reference jump back 50 ms for a controller
    # that had the first message, a following error of 0.16 m at its second cycle.
    # (0.96 s once: the plant had started for the trajectory, the controller, most likely
    # discovered late, heard it a second on. The plant now waits for the command publisher.)
    assert -origin[0] % period < 0.5, (-origin[0] % period, loop.controller.output())
    assert np.abs(scatter[:200]).max() < 1e-4, np.abs(scatter[:200]).max()
    x, xd = x[-1000:], xd[-1000:]
    # How closely depends on the machine's load: 6e-3 m RMS here, 0.03-0.1 m before the
    # reference was carried to each state. Without control the error is the reference, 0.35 m.
    assert np.all(np.isfinite(x)) and np.sqrt(np.mean((xd - x) ** 2)) < 0.05
    assert np.corrcoef(x, xd)[0, 1] > 0.95          # the axis follows the sinusoid


@pytest.mark.serial
def test_a_stall_of_the_machine_is_integrated_as_the_axis_moves_on_through_it(observer, tmp_path):
    """Check that a stalled plant integrates the stall as the axis moves on through it.

    The wall-clock plant stopped for 0.2 s (SIGSTOP, as a host stalls a guest) under a constant
    force on a viscous axis: across the gap in its states the axis has moved on for the whole
    gap, as a real one would, not for a few periods with plant time left behind.
    """
    force, fv = 2.0, 1.0            # N, N s/m: v tends to 2 m/s with a 1 s time constant
    plant = NodeProcess(
        "plant_node",
        "-p",
        "lockstep:=false",
        "-p",
        "wait_for_subscribers:=0",
        "-p",
        "mass:=1.0",
        "-p",
        "friction.model:=viscous",
        "-p",
        f"friction.fv:={fv}",
        log_dir=tmp_path,
    )
    command = observer.node.create_publisher(JointState, "command", 10)

    def drive(seconds: float, until=lambda: False) -> None:
        """Publish the force every 10 ms, for ``seconds`` or until ``until()``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            msg = JointState(name=["axis"], effort=[force])
            msg.header.stamp = observer.node.get_clock().now().to_msg()
            command.publish(msg)
            time.sleep(0.01)
    try:
        observer.wait_matched("joint_states")
        # Until the plant's subscription has matched this publisher it drops what comes (in
        # one CI run no command got through before the stall): the stall waits for the axis
        # to move under the force.
        drive(
            30.0, until=lambda: any(m.velocity[0] > 0.2 for m in observer.received("joint_states"))
        )
        drive(0.5)
        os.killpg(plant.process.pid, signal.SIGSTOP)
        time.sleep(0.2)
        os.killpg(plant.process.pid, signal.SIGCONT)
        drive(0.5)
    finally:
        assert plant.stop() == 0
    states = observer.received("joint_states")
    t = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in states])
    x, v = (np.array([getattr(m, k)[0] for m in states]) for k in ("position", "velocity"))
    gap = int(np.argmax(np.diff(t)))
    dt = t[gap + 1] - t[gap]
    assert dt > 0.15 and v[gap] > 0.2, (dt, v[gap])     # the stall, with the axis under way
    # Under the constant force, v relaxes towards force / fv: the distance over the gap
    terminal = force / fv
    moved = terminal * dt - (terminal - v[gap]) * (1 - np.exp(-fv * dt))
    assert x[gap + 1] - x[gap] == pytest.approx(moved, rel=0.05), (
        "moved, expected, dt; the steps and stamps around the gap:", x[gap + 1] - x[gap], moved,
        dt, np.diff(x[gap - 2:gap + 4]), np.diff(t[gap - 2:gap + 4]))


def test_a_sigint_while_the_node_is_being_built_ends_it_cleanly_once_built(observer, tmp_path):
    """Check that a SIGINT while the plant is being built ends it cleanly once built.

    The plant is on the graph (its publishers made) before it has loaded its kernels and spins:
    SIGINT then is not lost in the start-up, nor a traceback; the run ends at once.
    """
    plant = NodeProcess("plant_node", "-p", "lockstep:=false", "-p", "wait_for_subscribers:=0",
                        log_dir=tmp_path)
    observer.wait_matched("joint_states")
    os.killpg(plant.process.pid, signal.SIGINT)
    assert plant.wait(timeout=20) == 0, plant.output()
    assert "Traceback" not in plant.output()


@pytest.mark.parametrize(
    "args,message",
    [
        (["-p", "k1:=-3.0"], "k1 out of range Min: 0.0, Max: inf, value: -3.0"),
        (["-p", "k1:=fast"], "k1' to 'fast' of type 'STRING', expecting type 'DOUBLE'"),
        (["-p", "k1:=true"], "k1' to 'True' of type 'BOOL', expecting type 'DOUBLE'"),
        (
            ["-p", "gamma:=[1.0, true]"],
            "Couldn't parse parameter override rule: '-p gamma:=[1.0, true]'",
        ),
        (["-p", "regressor:=magic"], "regressor = 'magic' is not one of pid, case1"),
        (["-p", "regressor:=case4", "-p", "gamma:=[1.0, 2.0]"], "gamma has 2 entries"),
        (["-p", "executor:=multi"], "executor = 'multi' is not one of events, single"),
    ],
)
def test_bad_parameters_at_start_exit_with_a_clear_error(args, message):
    done = subprocess.run([str(executable("controller_node")), "--ros-args", *args],
                          capture_output=True, text=True, env=ENV, timeout=60)
    assert done.returncode == 2 and message in done.stderr, done.stderr


def test_a_corrupt_params_file_is_refused(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("controller:\n  ros__parameters:\n    k1: [unclosed\n")
    done = subprocess.run([str(executable("controller_node")), "--ros-args", "--params-file",
                           str(bad)], capture_output=True, text=True, env=ENV, timeout=60)
    assert done.returncode == 2 and "bad.yaml" in done.stderr, done.stderr


def test_integers_for_doubles_are_those_numbers_at_start_from_a_file_and_live(observer, tmp_path):
    """People type k1:=10 and `ros2 param set /controller k1 80`; both are the double."""
    params = tmp_path / "integers.yaml"
    params.write_text("controller:\n  ros__parameters:\n    k1: 30\n    lambda: 40\n"
                      "    regressor: case2\n    gamma: [1, 2, 3]\n")
    controller = NodeProcess("controller_node", "--params-file", str(params), "-p", "u_max:=7",
                             log_dir=tmp_path)
    try:
        values = observer.get_parameters("controller", "k1", "lambda", "u_max", "gamma")
        assert [v.type for v in values] == [ParameterType.PARAMETER_DOUBLE] * 3 + [
            ParameterType.PARAMETER_DOUBLE_ARRAY]
        assert [values[0].double_value, values[1].double_value, values[2].double_value] == [
            30.0,
            40.0,
            7.0,
        ]
        assert list(values[3].double_array_value) == [1.0, 2.0, 3.0]
        assert observer.set_parameters("controller", k1=80)[0].successful
        assert observer.set_parameters("controller", theta0=[0, 1, 2])[0].successful
        k1, theta0 = observer.get_parameters("controller", "k1", "theta0")
        assert (k1.type, k1.double_value) == (ParameterType.PARAMETER_DOUBLE, 80.0)
        assert list(theta0.double_array_value) == [0.0, 1.0, 2.0]
        for refused in ("80", True):
            result = observer.set_parameters("controller", k1=refused)[0]
            assert not result.successful and "Wrong parameter type" in result.reason
        assert observer.get_parameters("controller", "k1")[0].double_value == 80.0
    finally:
        assert controller.stop() == 0, controller.output()


def test_an_integer_duration_ends_the_run_after_that_many_seconds(tmp_path):
    loop = Loop(tmp_path, CONFIG / "pid.yaml", duration=1)        # duration:=1, an integer
    try:
        assert loop.wait(timeout=120) == 0, loop.plant.output()
    finally:
        loop.stop()
    assert figures(loop.plant.output(), "plant")["cycles"] == "1000"


def test_a_state_offered_again_gets_the_same_command_again(observer, tmp_path):
    """Check that a state offered again gets the same command again.

    The plant offers t_0 again until a command for it arrives; a command the controller sent
    before the plant's subscription had matched it is lost. The controller must then send that
    command again, or both wait for ever (seen once in colcon test). This test plays the plant.
    """
    from builtin_interfaces.msg import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    observer.record(JointState, "command")
    # on the velocity error, as section 4 starts: engaged in velocity too, r = 0 and u = 0
    controller = NodeProcess("controller_node", "--params-file", str(CONFIG / "case1.yaml"),
                             "-p", "engage.velocity:=false", log_dir=tmp_path)
    try:
        reference = observer.node.create_publisher(
            JointTrajectory,
            "reference",
            QoSProfile(
                depth=10,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL,
            ),
        )
        state = observer.node.create_publisher(JointState, "joint_states", 10)
        observer.wait_for(
            lambda: reference.get_subscription_count() and state.get_subscription_count(),
            30,
            "the controller's subscriptions",
        )
        # moving: the law engages on the position, so a reference at rest would get u = 0
        point = JointTrajectoryPoint(positions=[0.1], velocities=[0.5], accelerations=[0.0],
                                     time_from_start=Duration())
        reference.publish(JointTrajectory(joint_names=["axis"], points=[point]))
        offer = JointState(name=["axis"], position=[0.0], velocity=[0.0], effort=[0.0])

        def answered_twice():
            state.publish(offer)                     # stamp 0, as the plant offers t_0
            time.sleep(0.05)
            return observer.count("command") >= 2
        observer.wait_for(answered_twice, 30, "two answers to the offers of t_0")
    finally:
        assert controller.stop() == 0
    commands = observer.received("command")
    assert all(m.header.stamp.sec == m.header.stamp.nanosec == 0 for m in commands)
    assert len({m.effort[0] for m in commands}) == 1 and commands[0].effort[0] != 0.0
    figures_ = figures(controller.output(), "controller")
    assert figures_["cycles"] == "1" and int(figures_["repeated_commands"]) >= 1


def test_a_reference_is_carried_to_a_state_waited_for_when_late_and_as_it_is_on_another_clock(
    observer, tmp_path
):
    """Check that a late reference is carried to the state, and one on another clock is not.

    On the wall clock (this test plays the plant and the trajectory): first states 0.11 s and
    22 ms before the reference's first point, from before the run (one fresh-clone CI took
    such a state, delayed in delivery, for its first cycle), are not commanded on; a state
    31 ms beyond the last point sent, as after a stall, meets that point carried to its stamp,
    exactly on a quadratic; a state ten seconds on, the reference silent since, finds it late
    and is not commanded on; points on another clock (trajectory time, from 0) are met as they
    are. Each is counted.
    """
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    # the states' stamps are the test's choice, not its clock's: every one is answered by age
    controller, reference, state = controller_played(observer, tmp_path, "max_state_age:=0.0")
    try:
        t0 = observer.node.get_clock().now().nanoseconds
        quadratic = (0.1, 0.5, 1.0)          # xd = a + b t + c t^2

        def xd(t):
            return quadratic[0] + quadratic[1] * t + quadratic[2] * t * t
        def send_reference(start_ns: int) -> None:
            message = JointTrajectory(joint_names=["axis"])
            message.header.stamp = time_msg(start_ns)
            message.points = [JointTrajectoryPoint(
                positions=[xd(j * 1e-3)], velocities=[quadratic[1] + 2 * quadratic[2] * j * 1e-3],
                accelerations=[2 * quadratic[2]], time_from_start=Duration(nanosec=j * 10 ** 6))
                for j in range(20)]
            reference.publish(message)
            time.sleep(0.5)

        def send_state(offset: float) -> None:
            msg = JointState(name=["axis"], position=[0.0], velocity=[0.0], effort=[0.0])
            msg.header.stamp = time_msg(t0 + round(offset * 1e9))
            state.publish(msg)

        send_reference(t0)
        send_state(-0.110)          # delivered after a stall of the host
        time.sleep(0.5)
        send_state(-0.022)
        time.sleep(0.5)
        assert observer.count("controller_state") == 0
        send_state(0.050)
        observer.wait_for(lambda: observer.count("controller_state") >= 1, 10,
                          "the cycle of the state 50 ms on")
        send_state(10.0)
        time.sleep(0.5)
        assert observer.count("controller_state") == 1      # late: no command
        send_reference(0)                                   # trajectory time, from 0
        send_state(10.001)
        observer.wait_for(lambda: observer.count("controller_state") >= 2, 10,
                          "the cycle of the state on another clock")
    finally:
        assert controller.stop() == 0
    met = [dict(zip(m.name, m.position))["xd"] for m in observer.received("controller_state")]
    assert met[0] == pytest.approx(xd(0.050), abs=1e-12)       # carried 31 ms past the last point
    assert met[1] == pytest.approx(xd(0.019), abs=1e-12)       # the last point as it is
    counted = figures(controller.output(), "controller")
    assert (counted["early_states"], counted["late_references"],
            counted["unaligned_references"]) == ("2", "1", "1")


def controller_played(observer, tmp_path, *parameters):
    """Start a wall-clock PID controller that the test plays the plant and the trajectory for.

    Returns the controller, and the test's publishers of the reference and of the state,
    matched with it.
    """
    from trajectory_msgs.msg import JointTrajectory
    controller = NodeProcess("controller_node", "--params-file", str(CONFIG / "pid.yaml"),
                             "-p", "lockstep:=false",
                             *(arg for p in parameters for arg in ("-p", p)), log_dir=tmp_path)
    reference = observer.node.create_publisher(JointTrajectory, "reference", 10)
    state = observer.node.create_publisher(JointState, "joint_states", 10)
    try:
        observer.wait_for(
            lambda: (
                reference.get_subscription_count()
                and state.get_subscription_count()
                and observer.node.count_publishers("controller_state")
            ),
            30,
            "the controller's subscriptions",
        )
        observer.wait_matched("controller_state")
    except BaseException:
        controller.stop()
        raise
    return controller, reference, state


def test_a_state_older_than_max_state_age_is_not_answered_and_a_fresh_one_is(observer,
                                                                            tmp_path):
    """Check that a state 40 ms old on arrival is not answered, and one just stamped is.

    The controller's default max_state_age is 10 ms: a state that old is a backlog's, after
    a stall of the controller, and its answer would act on an axis that has moved on.
    """
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    controller, reference, state = controller_played(observer, tmp_path)
    try:
        now = observer.node.get_clock().now().nanoseconds
        message = JointTrajectory(joint_names=["axis"])      # 10 s of rest, around now
        message.header.stamp = time_msg(now - 5 * 10**9)
        message.points = [JointTrajectoryPoint(positions=[0.0], velocities=[0.0],
                                               accelerations=[0.0],
                                               time_from_start=Duration(sec=j))
                          for j in range(11)]
        reference.publish(message)
        time.sleep(0.5)

        def send_state(age: float) -> None:
            msg = JointState(name=["axis"], position=[0.0], velocity=[0.0], effort=[0.0])
            now = observer.node.get_clock().now().nanoseconds
            msg.header.stamp = time_msg(now - round(age * 1e9))
            state.publish(msg)

        send_state(0.040)
        time.sleep(0.5)
        assert observer.count("controller_state") == 0
        send_state(0.0)
        observer.wait_for(lambda: observer.count("controller_state") >= 1, 10,
                          "the cycle of the fresh state")
    finally:
        assert controller.stop() == 0
    assert figures(controller.output(), "controller")["stale_states"] == "1"


def controller_status(observer):
    """Return the latest /diagnostics status of the controller, or None."""
    for msg in reversed(observer.received("/diagnostics")):
        for status in msg.status:
            if status.name == "/controller":
                return status
    return None


def test_a_faulting_law_commands_zero_says_why_and_commands_again_after_reset(observer, tmp_path):
    """Check that a law that faults commands 0 (torque off), says why, and resumes after reset.

    Case 3 at a gain of 500 behind a 10 ms loop delay is unstable: it chatters from limit to
    limit until the saturation fault. No command is ever beyond the 100 N limit; after the
    fault every command is 0 and the run goes on in lockstep; ``ros2 param set /controller k1
    80.0``, ``lambda 5.0`` and ``~/reset`` bring the law back. (k1 80 alone does not, behind
    10 ms: reset at some states it faulted again, 2 runs in 7. With lambda 5 the core recovers
    from every state test_real_loop's RECOVERY_STARTS tries, and k1 80 alone from none.)
    """
    observer.record(JointState, "command")
    values = P.load_params_file(CONFIG / "case3.yaml")
    values["plant"] = {**values.get("plant", {}), "command_delay": 0.01}
    values["controller"] = {**values["controller"], "k1": 500.0}
    params = P.write_params_file(tmp_path / "unstable.yaml", values, "case 3 unstable")
    loop = start(observer, tmp_path, params, 0.0)
    try:
        halted = observer.wait_for(
            lambda: (s := controller_status(observer)) is not None and s.level == s.ERROR and s,
            60, "an ERROR from the controller")
        assert "the law faulted (saturation) at t = " in halted.message, halted.message
        assert "commanded 0 until ~/reset" in halted.message
        halted_at = float(observer.diagnostics("/controller")["halted_at"])

        def after_fault():
            # by stamp, not by arrival: under load the observer lags the loop by many messages
            return [m.effort[0] for m in observer.received("command")
                    if m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 >= halted_at - 1e-7]
        observer.wait_for(lambda: len(after_fault()) > 200, 60, "commands after the fault")
        assert all(u == 0.0 for u in after_fault())     # the faulting sample's included
        assert int(observer.diagnostics("/controller")["faults"]) == 1
        assert all(r.successful for r in observer.set_parameters("controller", k1=80.0,
                                                                 **{"lambda": 5.0}))
        answer = observer.call(Trigger, "/controller/reset", Trigger.Request())
        assert answer.success and "commanding again" in answer.message
        resumed = observer.count("command")
        observer.wait_for(
            lambda: any(m.effort[0] != 0.0 for m in observer.received("command")[resumed:]),
            60, "commands again")
        observer.wait_for(lambda: controller_status(observer).level != halted.ERROR, 30,
                          "the ERROR cleared")
    finally:
        loop.stop()
    efforts = [m.effort[0] for m in observer.received("command")]
    assert all(math.isfinite(u) and abs(u) <= 100.0 for u in efforts)
    assert "the law faulted (saturation)" in loop.controller.output()
