# SPDX-License-Identifier: Apache-2.0
"""Once the plant's run has ended, nothing steps the plant again; a failure ends it too.

finish() waits up to two seconds for the last messages to be acknowledged. The command timer
and a command answering the final state come due in that wait: the command timer then
coasted a period past the end and finished the run a second time, publishing a state after
the run's end (seen in a composed identify --joints under load, whose fit then differed from
the core's at 1e-11). Both clocks are driven here as the executor would, on a stand-in node.
"""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from friction_servo_ros.nodes.plant_node import LockstepClock, WallClock


class EndedNode(SimpleNamespace):
    """A plant node whose run has ended (finish() is under way): any step is a failure."""

    def __init__(self):
        super().__init__(
            ended=True, exit_status=None, k=5, t_ns=5_000_000, period=1e-3, multi_array=True,
            robot=None, params=SimpleNamespace(values={
                "command_timeout": 0.5, "duration": 0.005, "wait_for_subscribers": 0}),
            health=SimpleNamespace(count=lambda *_: None, counts={"cycles": 5, "late_ticks": 0},
                                   time=lambda *_: None),
            hold=SimpleNamespace(u=np.zeros(1), arrive=lambda *_: None,
                                 stretches=lambda *_: [(1e-3, np.zeros(1))]))

    def get_clock(self):
        return SimpleNamespace(now=lambda: SimpleNamespace(to_msg=lambda: None, nanoseconds=0))

    def step(self, *_):
        raise AssertionError("the plant stepped after its run's end")

    def apply_parameter_changes(self):
        pass

    def fade_held_command(self):
        pass


def test_the_lockstep_clock_neither_coasts_nor_takes_a_command_after_the_end():
    clock = LockstepClock.__new__(LockstepClock)
    clock.node, clock.started, clock.coasting_since = EndedNode(), True, None
    clock.waiting_since = -math.inf         # no command for far longer than the timeout
    clock.sent, clock.coasted = SimpleNamespace(send=lambda u: (u, u)), 0
    clock.watch_command()                   # the command timer, come due in the final wait
    command = SimpleNamespace(header=None)
    clock.on_command(command, np.zeros(1))  # the controller's answer to the final state
    assert clock.coasting_since is None


def test_the_wall_clock_does_not_tick_after_the_end():
    clock = WallClock.__new__(WallClock)
    clock.node, clock.started, clock.last_tick, clock.last_command = EndedNode(), True, 0.0, 0.0
    clock.tick()


@pytest.mark.parametrize("clock", [LockstepClock, WallClock])
def test_the_stand_in_steps_where_the_run_has_not_ended(clock):
    """The stand-in is enough to reach a step: the two tests above can fail."""
    node = EndedNode()
    node.ended = False
    instance = clock.__new__(clock)
    instance.node, instance.started, instance.coasting_since = node, True, None
    instance.waiting_since, instance.last_tick, instance.last_command = -math.inf, 0.0, 0.0
    instance.sent, instance.coasted = SimpleNamespace(send=lambda u: (u, u)), 0
    node.state_pub = SimpleNamespace(get_subscription_count=lambda: 1)
    with pytest.raises(AssertionError, match="stepped after"):
        instance.watch_command() if clock is LockstepClock else instance.tick()


@pytest.mark.ros
def test_an_arm_that_cannot_be_integrated_ends_the_plants_run_with_the_reason(monkeypatch):
    """The arm's IntegrationError ends the run, as a failure, with the reason on /diagnostics.

    Raised out of the command callback instead, the EventsExecutor logs it and spins on: the
    plant would stay up, its run neither going on nor ended.
    """
    import rclpy
    from sensor_msgs.msg import JointState

    from friction_servo_ros.core.arm_plant import IntegrationError
    from friction_servo_ros.nodes.plant_node import PlantNode

    import ros_harness
    rclpy.init(args=["plant_node", "--ros-args", "-p", "robot_description_file:="
                     f"{ros_harness.CONFIG / 'two_link.urdf'}"])
    try:
        node = PlantNode()
        steps = []

        def diverges(*_):
            steps.append(True)
            raise IntegrationError("the arm's integration does not converge at t = 0.000000 s")
        monkeypatch.setattr(node.robot, "step", diverges)
        answer = JointState(name=list(node.joints), effort=[0.0, 0.0])    # stamped t_0
        node.clock.on_command(answer, np.zeros(2))
        node.clock.on_command(answer, np.zeros(2))
        assert (node.exit_status, node.ended, node.k, len(steps)) == (1, True, 0, 1)
        assert "does not converge" in node.health.error
        node.destroy_node()
    finally:
        rclpy.shutdown()
