# SPDX-License-Identifier: Apache-2.0
"""The controller as a managed node, driven through the services `ros2 lifecycle` calls.

A bad configuration fails configure with the reason, and a live deactivate / activate in the
middle of a lockstep run stops commanding at once and resumes with the estimates kept, sim time
frozen meanwhile; cleanup and configure start them again from theta0.
"""
import time

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import GetAvailableTransitions, GetState
import pytest
from sensor_msgs.msg import JointState

from ros_harness import CONFIG, NodeProcess, figures

pytestmark = [pytest.mark.ros, pytest.mark.observe("joint_states", "/diagnostics")]

PERIOD, GAMMA = 1e-3, 10.0       # case3.yaml at the default rate
TIMEOUT = 3.0                    # s the plant waits for a command before it coasts


def state(observer, timeout: float = 10.0) -> str:
    return observer.call(GetState, "/controller/get_state", GetState.Request(),
                         timeout).current_state.label


def transitions(observer) -> set[str]:
    answer = observer.call(GetAvailableTransitions, "/controller/get_available_transitions",
                           GetAvailableTransitions.Request())
    return {t.transition.label for t in answer.available_transitions}


def law(msg) -> dict:
    return dict(zip(msg.name, msg.position))


def stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def settled(observer, topic: str, quiet: float = 0.3) -> int:
    """Count the ``topic`` messages the observer has once none came for ``quiet`` s.

    A loaded observer takes the loop's messages some way behind it (73 commands behind in one
    CI run), so what was sent before a transition goes on arriving after it.
    """
    count, since = observer.count(topic), time.monotonic()
    while time.monotonic() - since < quiet:
        time.sleep(0.02)
        if observer.count(topic) != count:
            count, since = observer.count(topic), time.monotonic()
    return count


def cycles_after(observer, count: int, more: int, what: str) -> list:
    observer.wait_for(lambda: observer.count("controller_state") >= count + more, 30, what)
    return observer.received("controller_state")[count:]


@pytest.mark.serial      # the deactivate must settle within the plant's command timeout
def test_every_transition_through_the_services_in_a_lockstep_run(observer, tmp_path):
    observer.record(JointState, "command")
    case3 = str(CONFIG / "case3.yaml")
    controller = NodeProcess("controller_node", "--params-file", case3, "-p", "autostart:=false",
                             "-p", "gamma:=[1.0, 2.0]", log_dir=tmp_path)
    others = []
    try:
        # unconfigured; a gamma that fits no estimate of case 3 fails configure, with the reason
        assert state(observer, timeout=30) == "unconfigured"
        assert transitions(observer) == {"configure", "shutdown"}
        assert not observer.change_state(Transition.TRANSITION_CONFIGURE)
        assert state(observer) == "unconfigured"
        assert observer.set_parameters("controller", gamma=[GAMMA])[0].successful
        assert observer.change_state(Transition.TRANSITION_CONFIGURE)
        assert state(observer) == "inactive" and transitions(observer) == {
            "activate",
            "cleanup",
            "shutdown",
        }
        others = [
            NodeProcess("trajectory_node", "--params-file", case3, log_dir=tmp_path),
            NodeProcess(
                "plant_node",
                "--params-file",
                case3,
                "-p",
                f"command_timeout:={TIMEOUT}",
                log_dir=tmp_path,
            ),
        ]
        time.sleep(1.0)
        # What is asserted of the states below needs the observer to hear them: in one CI run
        # it had not matched the plant 2.5 s after its start, and received no state at all.
        observer.wait_matched("joint_states")
        assert observer.count("command") == 0  # configured, not active: no command
        assert (
            observer.change_state(Transition.TRANSITION_ACTIVATE) and state(observer) == "active"
        )
        before = cycles_after(observer, 0, 1500, "1.5 s of lockstep")

        # deactivate mid-run: not one command more, and the plant waits, sim time frozen
        # (within TIMEOUT of the deactivate: after it the plant coasts)
        deactivated = time.monotonic()
        assert observer.change_state(Transition.TRANSITION_DEACTIVATE)
        settled(observer, "controller_state")
        commands, last = settled(observer, "command"), observer.received("controller_state")[-1]
        time.sleep(0.5)
        assert time.monotonic() - deactivated < TIMEOUT
        assert observer.count("command") == commands
        assert observer.received("controller_state")[-1] is last
        assert max(stamp(m) for m in observer.received("command")) == stamp(last)
        assert max(stamp(m) for m in observer.received("joint_states")) <= stamp(last) + 1_000_000

        # activate again: the state the plant waits on is answered, and theta^ goes on from
        # where it stopped, by one gradient step (sigma = 0)
        count = observer.count("controller_state")
        assert observer.change_state(Transition.TRANSITION_ACTIVATE)
        resumed = cycles_after(observer, count, 1, "a cycle after activating")[0]
        first, kept = law(resumed), law(last)
        assert stamp(resumed) == stamp(last) + 1_000_000
        assert first["theta.m"] == pytest.approx(
            kept["theta.m"] + PERIOD * GAMMA * first["xr_ddot"] * first["r"], rel=1e-12, abs=1e-15)
        assert abs(kept["theta.m"]) > 0.1
        cycles_after(observer, count, 200, "the run going on")

        # cleanup and configure: theta^ starts again from theta0 = 0 (the plant offers its
        # state again once its command_timeout is up)
        assert observer.change_state(Transition.TRANSITION_DEACTIVATE)
        assert (
            observer.change_state(Transition.TRANSITION_CLEANUP)
            and state(observer) == "unconfigured"
        )
        assert observer.change_state(Transition.TRANSITION_CONFIGURE)
        # what the run sent before the cleanup may still be arriving (one loaded CI run took a
        # state of the old law for the first of the new one)
        count = settled(observer, "controller_state")
        assert observer.change_state(Transition.TRANSITION_ACTIVATE)
        fresh = law(cycles_after(observer, count, 1, "a cycle after configuring again")[0])
        assert fresh["theta.m"] == pytest.approx(PERIOD * GAMMA * fresh["xr_ddot"] * fresh["r"],
                                                 rel=1e-12, abs=1e-15)

        # shutdown from active: finalized, silent, and the process ends cleanly on SIGINT
        assert observer.change_state(Transition.TRANSITION_ACTIVE_SHUTDOWN)
        assert state(observer) == "finalized"
        commands = observer.count("command")
        time.sleep(1.0)
        assert observer.count("command") == commands
        assert controller.running()
        assert controller.stop() == 0
        assert "configure failed: gamma has 2 entries" in controller.output()
        assert figures(controller.output(), "controller")["lifecycle"] == "finalized"
        assert len(before) >= 1500
    finally:
        for process in [controller, *others]:
            process.stop()
