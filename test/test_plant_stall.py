# SPDX-License-Identifier: Apache-2.0
"""A stall of the machine inside the wall-clock plant's tick.

The tick advances the axis to the monotonic time and stamps its state with the ROS time. In one
CI run the machine stalled (SIGSTOP, in test_nodes_live) between the reads of the two clocks:
the state after the stall was stamped 0.2 s late with the axis advanced one period, and a
controller carrying its reference to that stamp sees metres a second of it as following error.
Here the stall comes inside the ROS clock's read, in a plant ticked by hand.
"""
import math
import time
from types import SimpleNamespace

import pytest
import rclpy
from rclpy.time import Time
from sensor_msgs.msg import JointState

from ros_harness import plant_in_process

pytestmark = pytest.mark.ros

PERIOD, STALL = 1e-3, 0.2       # s
OFFSET_NS = 1_700_000_000 * 10**9   # the ROS clock (the epoch's) ahead of the monotonic one


class StallingHost:
    """A monotonic clock and a ROS clock on one host time, which stalls once in a ROS read."""

    def __init__(self):
        self.time = 1000.0
        self.stall_at_read: int | None = None
        self.reads = 0

    def monotonic(self) -> float:
        return self.time

    def now(self) -> Time:
        self.reads += 1
        if self.reads == self.stall_at_read:
            self.time += STALL
        return Time(nanoseconds=round(self.time * 1e9) + OFFSET_NS)


@pytest.fixture
def plant(monkeypatch):
    """Yield a wall-clock plant in this process, its host's clocks the test's, ticked by hand."""
    from friction_servo_ros.nodes import plant_node

    with plant_in_process("-p", "wait_for_subscribers:=0", "-p", "mass:=1.0",
                          "-p", "friction.model:=viscous", "-p", "friction.fv:=1.0") as node:
        host = StallingHost()
        monkeypatch.setattr(plant_node.time, "monotonic", host.monotonic)
        monkeypatch.setattr(node, "get_clock", lambda: SimpleNamespace(now=host.now))
        states = []
        monkeypatch.setattr(node, "publish_measurement",
                            lambda stamp, measured: states.append((stamp, measured)))
        yield node, host, states


def test_a_stall_inside_the_clock_read_stamps_the_state_with_the_time_it_was_advanced_to(plant):
    node, host, states = plant
    command = JointState(name=["axis"], effort=[2.0])
    command.header.stamp = host.now().to_msg()
    node.clock.on_command(command, [2.0])
    for k in range(120):
        if k == 100:
            host.stall_at_read = host.reads + 1     # inside the next tick's read
        node.clock.tick()
        host.time += PERIOD
    stamps = [(stamp.sec * 10**9 + stamp.nanosec - OFFSET_NS) / 1e9 for stamp, _ in states]
    positions = [x[0] for _, (x, _) in states]
    # x = 2 (t - 1 + e^-t) from rest under 2 N on 1 kg with fv = 1 N s/m, t from the first tick
    start = stamps[0]
    for stamp, x in zip(stamps, positions):
        t = stamp - start
        # (the plant's integrator within 0.1 mm of it; a stamp 0.2 s off is some 5 cm)
        assert x == pytest.approx(2 * (t - 1 + math.exp(-t)), abs=1e-4), (stamp, x)
    assert max(b - a for a, b in zip(stamps, stamps[1:])) > 0.9 * STALL     # the stall is in


def test_a_gap_in_the_commands_is_counted_with_its_length_and_said(plant, monkeypatch):
    """The held command in force 0.2 s: the plant says so, as under load it did not."""
    from friction_servo_ros.nodes import plant_node

    node, host, _ = plant
    warnings = []
    monkeypatch.setattr(node, "get_logger", lambda: SimpleNamespace(warning=warnings.append))
    gap_at = range(100, 300)         # ticks without a command: a 0.2 s gap
    for k in range(400):
        if k not in gap_at:
            command = JointState(name=["axis"], effort=[1.0])
            command.header.stamp = host.now().to_msg()
            node.clock.on_command(command, [1.0])
        node.clock.tick()
        host.time += PERIOD
    assert node.health.counts["command_gaps"] == 1
    assert float(node.health.values["command_gap_max_ms"]) == pytest.approx(201.0, abs=0.5)
    said = [w for w in warnings if "command_gaps" in w]
    assert len(said) == 1 and "no command came for 201 ms" in said[0], warnings
    assert plant_node.COMMAND_GAP * node.period < 0.2


def test_a_command_after_the_run_has_ended_is_no_gap(plant, monkeypatch):
    """The command answering the final state comes while the plant waits for its last messages."""
    node, host, _ = plant
    warnings = []
    monkeypatch.setattr(node, "get_logger",
                        lambda: SimpleNamespace(warning=warnings.append, info=lambda _: None))

    def command():
        msg = JointState(name=["axis"], effort=[1.0])
        msg.header.stamp = host.now().to_msg()
        node.clock.on_command(msg, [1.0])
    for _ in range(100):
        command()
        node.clock.tick()
        host.time += PERIOD
    node.finish(0.1, 0.1)
    host.time += 1.0                # a second later, as in wall-clock runs here
    command()
    assert node.health.counts["command_gaps"] == 0, warnings
    assert "command_gap_max_ms" not in node.health.values


def test_the_run_starts_only_once_the_nodes_it_waits_for_are_in_the_graph(monkeypatch):
    """A participant the plant discovered a second into a wall-clock run held its commands.

    Fast DDS opened that participant's shared-memory port, and slept 333 ms in its health
    check with the plant's incoming data held (Fast-DDS#6535; experiment's progress watch,
    about 1 run in 10 under load). The plant now waits for such a node, here one in its own
    context.
    """
    with plant_in_process("-p", "wait_for_subscribers:=0",
                          "-p", "wait_for_nodes:=[late_viewer]") as node:
        states = []
        monkeypatch.setattr(node, "publish_measurement",
                            lambda stamp, measured: states.append(stamp))

        def tick_for(seconds: float) -> None:
            end = time.monotonic() + seconds
            while time.monotonic() < end and not states:
                node.clock.tick()
                time.sleep(PERIOD)
        tick_for(0.5)
        assert not states, "the run started before late_viewer was there"
        context = rclpy.Context()
        rclpy.init(context=context, args=[])
        try:
            viewer = rclpy.create_node("late_viewer", context=context)
            tick_for(15.0)
            assert states, "the run did not start once late_viewer was there"
            viewer.destroy_node()
        finally:
            rclpy.shutdown(context=context)
