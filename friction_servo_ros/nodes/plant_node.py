# SPDX-License-Identifier: Apache-2.0
"""``plant_node``: the simulated servo axis.

Publishes the measured state on ``joint_states`` and the true friction on ``friction``. In
lockstep it publishes ``/clock`` and advances one period per command for the state it offered,
and coasts in real time, offering its state once per ``command_timeout``, when commands stop;
on the wall clock a tick advances it at ``rate``, each command applied from its arrival. With
``joints`` it is a group of independent axes, each with its own mass, friction, disturbance
and noise (no coupling between them, as joints behind stiff gearboxes to first order), in one
JointState. Its topics and behaviour: doc/nodes/plant_node.md.
"""
from __future__ import annotations

from functools import partial
import math
import sys
import time

import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from .. import arm
from .. import parameters as P
from ..core.arm_plant import IntegrationError, Payload
from ..core.command_hold import CommandDelay, DelayLine, HeldCommand
from ..core.plant import ServoPlant
from .axis_node import AxisNode
from .health import Health
from .messages import JointIndex, acknowledged, stamp_ns, time_msg
from .qos import LATEST_QOS, LOCKSTEP_QOS, NEWEST_QOS
from .spin import run
from .ticker import (
    DeadlineTicker,
    claim_collector,
    claim_thread,
    collect_due,
    read_clocks,
    release_collector,
)

CLOCK_TOLERANCE = 0.1   # periods between the reads of the two clocks for one stamp, at most
FINAL_ACK_TIMEOUT = 2.0  # s the last messages get to reach their subscribers before exit
MATCH_SETTLE = 0.2      # s from the plant seeing its listeners to the first state, with a recorder
MAX_COAST_STEPS = 100   # periods a coasting plant catches up in one timer callback at most
WAIT_REPORT = 10.0      # s between two reports of what a lockstep plant waiting to start sees
# s at most between two offers of t_0 before the first command. A controller that matched the
# state's publisher after an offer never gets it; offered again only after command_timeout,
# t_0 waited a minute where that was raised to one (the tests' exact runs).
OFFER_AGAIN = 0.5

# Counters that mean the loop did not run as configured.
MISSES = ("missed_commands", "dropped_nan", "dropped_wrong_joint", "dropped_empty",
          "stale_commands", "failed_publishes", "command_gaps")
# Periods between two commands past which the wall-clock plant says the held command stayed in
# force that long: at section 4's pi m/s, 20 ms of an old command is centimetres of following
# error. Under load the plant here took in no command for some 0.33 s while the controller
# published and the tick went on, and the law faulted; the gap is what its log shows of that.
COMMAND_GAP = 20


class PlantNode(AxisNode):
    """The axis, its messages and its parameters; ``clock`` advances it, in lockstep or not."""

    def __init__(self):
        super().__init__("plant", P.PLANT, partial(P.per_joint, P.plant_config))
        v = self.params.values
        # A robot is one coupled plant for all joints; otherwise an axis per joint.
        self.robot = arm.plant(v) if arm.described(v) else None
        self.plants = [] if self.robot else [ServoPlant(config) for config in self.params.built]
        if self.robot:
            # the description as robot_state_publisher gives it, for viewers and the recording
            self.description_pub = self.create_publisher(
                String, "/robot_description",
                QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
            self.description_pub.publish(String(data=self.robot.body.description))
            described = [j.name for j in self.robot.body.joints if j.friction or j.damping]
            if described:
                self.get_logger().warning(
                    f"the URDF's <dynamics friction damping> of {described} are not simulated: "
                    "each joint's friction is its <joint>.friction.* (LuGre)")
        self.k = 0                   # samples taken so far
        self.ended = False           # the run reached its duration (finish() began), or failed
        self.hold = HeldCommand()    # the commands in force, one per joint, and those arriving
        self.hold.u = np.zeros(len(self.joints))
        self.applied = self.hold.u   # commands held over the period that ended at t_k
        self.health = Health(self, MISSES)
        qos = LOCKSTEP_QOS if self.lockstep else LATEST_QOS
        self.state_pub = self.create_publisher(JointState, v["topics.state"], qos)
        self.friction_pub = self.create_publisher(JointState, v["topics.friction"], LOCKSTEP_QOS)
        self.multi_array = v["command_format"] == "float64_multi_array"
        self.command_joints = P.joint_order(v, "command_joints")
        self.state_joints = (arm.state_joints(v, self.robot.body) if self.robot
                             else P.joint_order(v, "state_joints"))
        self.command_entries = [self.command_joints.index(j) for j in self.joints]
        self.command_index = JointIndex(self.joints)
        # where each state_joints entry takes its values from: a joint's index, or none (0)
        self.state_entries = [self.joints.index(j) if j in self.joints else -1
                              for j in self.state_joints]
        self.command_sub = self.create_subscription(
            Float64MultiArray if self.multi_array else JointState, v["topics.command"],
            self.on_command, LOCKSTEP_QOS if self.lockstep else NEWEST_QOS)
        self.clock: LockstepClock | WallClock = (LockstepClock(self) if self.lockstep
                                                 else WallClock(self))
        models = ", ".join(f"{joint} {config.friction_model}" if len(self.joints) > 1
                           else config.friction_model
                           for joint, config in zip(self.joints, self.params.built))
        what = (f"the arm of its URDF ({len(self.joints)} joints, gravity {v['gravity']:g}), "
                if self.robot else "")
        self.get_logger().info(f"plant: {what}{models} friction, {v['rate']:g} Hz, "
                               f"{'lockstep on /clock' if self.lockstep else 'wall clock'}"
                               + ("" if self.lockstep or not v["wait_for_nodes"] else
                                  ", starting once the graph has "
                                  + ", ".join(v["wait_for_nodes"])))

    @property
    def t_ns(self) -> int:
        """The lockstep sample time t_k = k T, exact in integer nanoseconds."""
        return self.k * self.period_ns

    @property
    def t(self) -> float:
        """The plant's own time, s."""
        return self.robot.t if self.robot else self.plants[0].t

    def measure(self) -> tuple[list[float], list[float]]:
        """Return the measured positions and velocities, one per joint, with their noise."""
        if self.robot:
            return self.robot.q.tolist(), self.robot.v.tolist()
        measured = [plant.measure() for plant in self.plants]
        return [float(x[0]) for x, _ in measured], [float(v[0]) for _, v in measured]

    def friction(self) -> list[float]:
        """Return each joint's true friction at the present sample."""
        if self.robot:
            return self.robot.friction.tolist()
        return [float(plant.friction[0]) for plant in self.plants]

    def step(self, u, period: float, t: float | None = None, earlier=None) -> None:
        """Advance every joint by ``period`` with its force of ``u`` (an array) held.

        With ``earlier`` (lockstep, with a command_delay) each joint's force of it acts first,
        up to the joint's switch of the delay.
        """
        if self.robot:      # one switch: the joints share the arm's sub-steps
            try:
                self.robot.step(u, period, t, 0.0 if earlier is None else earlier,
                                self.clock.switches[0] if earlier is not None else 0.0)
            except IntegrationError as error:
                self.fail(str(error))
            return
        for j, plant in enumerate(self.plants):
            if earlier is None:     # a slice: the plant's own shape, not broadcast
                plant.step(u[j:j + 1], period, t)
            else:
                plant.step(u[j:j + 1], period, t, earlier[j:j + 1], self.clock.switches[j])

    def publish_measurement(self, stamp, measurement) -> None:
        x, v = measurement
        entries, applied = self.state_entries, self.applied.tolist()
        state = JointState(name=self.state_joints,
                           position=[x[i] if i >= 0 else 0.0 for i in entries],
                           velocity=[v[i] if i >= 0 else 0.0 for i in entries],
                           effort=[applied[i] if i >= 0 else 0.0 for i in entries])
        state.header.stamp, state.header.frame_id = stamp, self.frame
        self.health.send(self.state_pub, state)
        if self.friction_pub.get_subscription_count():    # a side topic: only for listeners
            friction = JointState(name=self.joints, effort=self.friction())
            friction.header = state.header
            self.health.send(self.friction_pub, friction)

    def on_command(self, msg) -> None:
        u = self.command_value(msg)
        if u is not None:
            self.clock.on_command(msg, u)

    def command_value(self, msg):
        """Return the forces for our joints, or None (counted) for a message not to be applied."""
        if self.multi_array:
            values, indices = msg.data, self.command_entries
            if len(values) != len(self.command_joints):
                self.health.count("dropped_empty", f"command with {len(values)} values for the "
                                  f"{len(self.command_joints)} command_joints dropped")
                return None
        else:
            values, indices = msg.effort, self.command_index(msg.name)
            if indices is None:
                self.health.count("dropped_wrong_joint", "command without joint "
                                  f"{self.command_index.missing(msg.name)} dropped")
                return None
            if len(values) <= max(indices):
                self.health.count("dropped_empty",
                                  "command without an effort for each of our joints dropped")
                return None
        u = np.array([values[i] for i in indices], dtype=float)
        if not np.isfinite(u).all():
            self.health.count("dropped_nan", "command with NaN or Inf dropped")
            return None
        return u

    def fade_held_command(self) -> None:
        self.hold.fade(self.period, self.params.values["command_decay"])

    def finish(self, duration: float, wall: float) -> None:
        """End the run: say what it took, and wait for the last messages to arrive."""
        # Ended from here on: the command timer and a command answering the final state come
        # due in the wait below, and stepped the plant past its end and finished it again.
        self.ended = True
        self.get_logger().info(f"run of {duration:g} s complete: {self.k} cycles in {wall:.3f} s "
                               f"wall ({self.k / wall:.0f} cycles/s, {duration / wall:.2f}x real "
                               f"time); missed commands: {self.health.counts['missed_commands']}")
        # Whether the controller commanded up to the end, for the analysis: a recorder that
        # falls behind can lose the controller's last messages, which go with its writer.
        age = time.monotonic() - self.clock.last_command
        self.health.values["last_command_age"] = f"{age:.6f}"
        self.health.publish()       # the run's final counts: wait for them to arrive too
        publishers = [self.state_pub, self.friction_pub, self.health.publisher]
        acknowledged(publishers + self.clock.publishers, FINAL_ACK_TIMEOUT)
        self.exit_status = 0

    def fail(self, reason: str) -> None:
        """End the run with a failure: the axis cannot go on, and /diagnostics says why.

        Set from a callback, not raised from it: the EventsExecutor would log it and spin on.
        """
        self.ended = True
        self.health.error = reason
        self.get_logger().error(f"ending the run: {reason}")
        self.health.publish()
        self.exit_status = 1

    def destroy_node(self):
        self.clock.stop()           # no tick may publish on a destroyed node
        return super().destroy_node()

    def apply_parameter_changes(self) -> None:
        taken = self.params.take()
        if taken is None:
            return
        changed, values, configs = taken
        if self.robot:
            self.robot.reconfigure([config.friction for config in configs],
                                   Payload(values["payload.mass"], values["payload.start"]),
                                   values["gravity"])
        for plant, config in zip(self.plants, configs):
            plant.reconfigure(config)
        self.get_logger().info(
            f"applied at t = {self.t_ns / 1e9:.6f} s: {', '.join(sorted(changed))}")


class LockstepClock:
    """Sim time: one period per command, /clock from the plant, coasting when commands stop.

    Until the first command arrives the state t_0 is offered again and again (the other
    nodes may still be starting), every ``command_timeout`` and at most OFFER_AGAIN apart;
    a controller's answers to those offers after the first are counted as ``answered_repeats``,
    not as stale. Afterwards a command missing for ``command_timeout`` wall seconds starts the
    coasting: one period per period of wall time, each a miss, with the held command fading,
    and the present state offered once per timeout. Any valid command, also a stale one, ends it:
    the present state is offered and lockstep resumes.
    """

    def __init__(self, node: PlantNode):
        self.node = node
        v = node.params.values
        self.clock_pub = node.create_publisher(Clock, "/clock", LOCKSTEP_QOS)
        self.publishers = [self.clock_pub]
        self.started = False            # a first command has arrived, at first_command
        self.first_command = self.last_command = math.nan
        self.measured = None            # (k, measured x, measured v) of sample k
        self.waiting_since = -math.inf  # wall time of the last state offered: t_0 at once
        self.listened_since = None      # when the state first had its subscribers
        self.next_clock_ns = 0
        self.coasting_since = None      # wall time the coasting began, the periods coasted
        self.coasted = 0                # since, and when the state was last offered
        self.offered = math.nan
        self.reported_wait = time.monotonic()
        self.offers = 0                 # of t_0 before the first command; each may get an answer
        self.start_stamp = None         # t_0's stamp, once a first command has answered it
        # The loop's delay, by the offline core's rule: each joint switches at its own sub-step.
        delays = [CommandDelay.of(config.command_delay, node.period_ns,
                                  config.substeps(node.period)) for config in node.params.built]
        self.switches = [delay.switch for delay in delays]
        self.sent = DelayLine(delays[0], np.zeros(len(node.joints)))
        node.create_timer(min(0.01, v["command_timeout"] / 4), self.watch_command)

    def stop(self) -> None:
        pass                            # its timer goes with the node

    def publish_state(self) -> None:
        """Publish the state stamped t_k first (the controller waits for it), then /clock.

        Sample k is measured once: a state offered again (while the plant waits for its first
        command) is the same measurement, so the noise of sample k is the offline loop's.
        """
        node = self.node
        if self.measured is None or self.measured[0] != node.k:
            self.measured = (node.k, *node.measure())
        stamp = time_msg(node.t_ns)
        node.publish_measurement(stamp, self.measured[1:])
        if node.t_ns >= self.next_clock_ns:
            node.health.send(self.clock_pub, Clock(clock=stamp))
            self.next_clock_ns = node.t_ns + round(node.params.values["clock_period"] * 1e9)

    def on_command(self, msg, u) -> None:
        node = self.node
        if node.ended:
            return
        # An unstamped command (Float64MultiArray) is for the state it follows.
        stamp = node.t_ns if node.multi_array else stamp_ns(msg.header.stamp)
        if stamp == self.start_stamp and self.offers > 1:
            # A controller slower than OFFER_AGAIN to answer t_0 answers each offer: the
            # answers to the repeats are expected, not stale, up to one per offer.
            self.offers -= 1
            node.health.counts["answered_repeats"] += 1
            return
        if self.coasting_since is not None:      # a controller is up: offer it the present
            self.coasting_since = None
            self.waiting_since = time.monotonic()
            if node.multi_array or stamp != node.t_ns:
                self.publish_state()
            if node.multi_array:        # unstamped: it answered some earlier state
                return node.health.count("stale_commands", "command while coasting: the "
                                         "present state offered for the next one")
        if stamp != node.t_ns:
            node.health.count("stale_commands", f"command for t = {stamp / 1e9:.6f} s ignored "
                              f"at t = {node.t_ns / 1e9:.6f} s")
            return
        self.last_command = time.monotonic()
        if not self.started:
            self.started, self.first_command = True, self.last_command
            self.start_stamp = stamp
        node.hold.u = u
        started = time.perf_counter()
        self.advance()
        node.health.time("compute", time.perf_counter() - started)   # command in to state out

    def advance(self, publish: bool = True) -> None:
        """One period with the command held; then the state of the next sample, if ``publish``."""
        node = self.node
        node.apply_parameter_changes()
        earlier, u = self.sent.send(node.hold.u)
        node.step(u, node.period, node.t_ns / 1e9, earlier)
        if node.ended:              # failed in that step
            return
        node.applied = u
        node.k += 1
        node.health.counts["cycles"] += 1
        duration = node.params.values["duration"]
        if duration > 0 and node.t_ns >= round(duration * 1e9):
            self.publish_state()
            return node.finish(duration, time.monotonic() - self.first_command)
        self.waiting_since = time.monotonic()
        if publish:
            self.publish_state()

    def watch_command(self) -> None:
        node, v = self.node, self.node.params.values
        if node.ended:
            return
        if self.coasting_since is not None:
            self.coast()
            return
        timeout = v["command_timeout"] if self.started else min(v["command_timeout"],
                                                                 OFFER_AGAIN)
        if time.monotonic() - self.waiting_since < timeout:
            return
        if not self.started:           # the controller is not up yet: offer t_0 again
            self.report_wait()
            if node.state_pub.get_subscription_count() >= v["wait_for_subscribers"] and \
                    self.clock_pub.get_subscription_count() >= v["wait_for_clock_subscribers"]:
                now = time.monotonic()
                self.listened_since = self.listened_since or now
                # This side matches a subscription before that side may match the publisher,
                # and until it has, it drops what comes. The controller is offered t_0 again
                # if it missed it; a listener beside it (a recorder: 2 and more) is not, so
                # t_0 waits until both sides have had time to match.
                if v["wait_for_subscribers"] < 2 or now - self.listened_since >= MATCH_SETTLE:
                    self.waiting_since = now
                    self.offers += 1
                    self.publish_state()
            return
        node.health.count("missed_commands", f"no command for t = {node.t_ns / 1e9:.6f} s "
                          f"within {v['command_timeout']:g} s: coasting in real time, the held "
                          f"{', '.join(f'{u:.4g}' for u in node.hold.u)} N fading")
        self.coasting_since, self.coasted = time.monotonic(), 0
        self.offered = self.coasting_since
        self.advance_without_command(publish=True)

    def report_wait(self) -> None:
        """Say, every WAIT_REPORT s until the first command, what of the loop is discovered.

        Some starts here waited a minute with every node up: the log says which match is late.
        """
        now = time.monotonic()
        if now - self.reported_wait < WAIT_REPORT:
            return
        self.reported_wait = now
        node, v = self.node, self.node.params.values
        offered = (f"t_0 last offered {now - self.waiting_since:.1f} s ago"
                   if math.isfinite(self.waiting_since) else "t_0 not offered yet")
        node.get_logger().info(
            f"no command yet: the state has {node.state_pub.get_subscription_count()} of "
            f"{v['wait_for_subscribers']} subscribers, /clock "
            f"{self.clock_pub.get_subscription_count()} of {v['wait_for_clock_subscribers']}, "
            f"the command {node.command_sub.get_publisher_count()} publishers; {offered}")

    def coast(self) -> None:
        """Count the periods wall time has run through since coasting began, each a miss.

        The current state is offered once per command_timeout.
        """
        node = self.node
        due = int((time.monotonic() - self.coasting_since) / node.period) - self.coasted
        for _ in range(min(due, MAX_COAST_STEPS)):
            node.health.count("missed_commands", "no command: coasting in real time, the held "
                              "command fading")
            self.advance_without_command(publish=False)
            if node.ended:
                return
        if time.monotonic() - self.offered >= node.params.values["command_timeout"]:
            self.offered = time.monotonic()
            self.publish_state()

    def advance_without_command(self, publish: bool) -> None:
        self.coasted += 1
        self.node.fade_held_command()
        self.advance(publish)


class WallClock:
    """Wall time: a tick at ``rate`` advances the axis by the time since the last one.

    Each command is applied from the moment it arrived (held until the next one, and fading
    once none came for ``command_timeout``). By default the tick runs in its own thread on
    absolute deadlines, at a real-time priority, with the garbage collector run between ticks
    (``wall_clock.*``, nodes/ticker.py).
    """

    def __init__(self, node: PlantNode):
        self.node = node
        self.publishers: list = []
        self.started = False            # a first command has arrived, the last at last_command
        self.last_command = math.nan
        self.first_tick = self.last_tick = math.nan
        self.ticker: DeadlineTicker | None = None   # the tick's own thread
        self.collector = None           # an executor timer's claim of the collector
        self.delay = node.params.values["command_delay"]    # simulated, over the real one
        self.switches: list[float] = []
        self.longest_gap = 0.0          # s between two commands within the run, at most
        self.start()

    def start(self) -> None:
        """Start the tick, in its own thread or on an executor timer, at wall_clock.priority."""
        node, v = self.node, self.node.params.values
        # The kernels load (or compile) on their first call: on a scratch plant here, not in
        # the first tick (late by that much) nor in a real-time tick thread, whose priority
        # the threads a library starts on its first use (scipy's BLAS) would inherit.
        if node.robot:
            arm.plant(v).step(np.zeros(len(node.joints)), node.period, 0.0)
        else:
            ServoPlant(node.params.built[0]).step(0.0, node.period, 0.0)
        between_ticks = v["wall_clock.gc"] == "between_ticks"
        if v["wall_clock.timer"] == "thread":
            self.ticker = DeadlineTicker(node.period, self.tick, between_ticks,
                                         v["wall_clock.priority"], node.get_logger().warning,
                                         on_error=self.failed)
            return
        thresholds = self.collector = claim_collector() if between_ticks else None
        # The timer runs in the executor's thread: run()'s, which creates the node.
        claim_thread(v["wall_clock.priority"], node.get_logger().warning)

        def tick():
            self.tick()
            if thresholds:
                collect_due(thresholds)
        node.create_timer(node.period, tick)

    def stop(self) -> None:
        if self.ticker is not None:
            self.ticker.stop()
        if self.collector is not None:
            release_collector()
            self.collector = None

    def failed(self, error: Exception) -> None:
        """End the run with a failure: the tick raised, and the axis no longer moves."""
        self.node.fail(f"the plant's tick failed: {error!r}")

    def on_command(self, msg, u) -> None:
        # Applied from its arrival on, as a drive applies it, not from the next tick: the
        # loop then has the delay it really has (the round trip), not a tick's worth.
        node, now = self.node, time.monotonic()
        if not node.multi_array:    # stamped with the state it answers
            node.health.time("command_delay", (node.get_clock().now().nanoseconds
                                               - stamp_ns(msg.header.stamp)) / 1e9)
        node.hold.arrive(now + self.delay, u)
        gap = now - self.last_command
        # (nan before the first command; once the run has ended, the command answering the
        # final state comes while finish() waits for the last messages, a second on here)
        if gap > COMMAND_GAP * node.period and not node.ended:
            node.health.count("command_gaps", f"no command came for {gap * 1e3:.0f} ms: the "
                              "held one was in force meanwhile")
            self.longest_gap = max(self.longest_gap, gap)
            node.health.values["command_gap_max_ms"] = f"{self.longest_gap * 1e3:.1f}"
        if not self.started and node.params.values["wall_clock.timer"] == "thread":
            # The executor's thread takes the commands in: their arrival is on the loop's path
            # as the tick is. Raised here, not at the start: the threads the executor starts
            # (the EventsExecutor's timer thread) would take the priority with it.
            claim_thread(node.params.values["wall_clock.priority"], node.get_logger().warning)
        self.last_command, self.started = now, True

    def listened_to(self) -> bool:
        """Return whether the run can start: its controller (and recorder) listen.

        The trajectory subscribes to the state too, to start the reference on the plant's
        first state, as may a viewer: counted alone, they started the axis, and a controller
        discovered a second later (one CI run) met the reference that far along with the axis
        at rest. The controller publishes the commands. And every wait_for_nodes is there.
        """
        node, wanted = self.node, self.node.params.values["wait_for_subscribers"]
        return ((wanted == 0 or (node.state_pub.get_subscription_count() >= wanted
                                 and node.command_sub.get_publisher_count() > 0))
                and self.nodes_waited_for_are_in_the_graph())

    def nodes_waited_for_are_in_the_graph(self) -> bool:
        """Return whether every wait_for_nodes is in the plant's ROS graph.

        A node there has its participant discovered, shared-memory ports opened included: a
        discovery that would hold the commands for 333 ms (Fast-DDS#6535) is over before the
        run starts, not a second into it, where it faulted the law in about 1 run in 10
        under load.
        """
        wanted = self.node.params.values["wait_for_nodes"]
        if not wanted:
            return True
        known = self.node.get_node_names_and_namespaces()
        names = {name for name, _ in known} | {f"{ns.rstrip('/')}/{name}" for name, ns in known}
        return all(n in names for n in wanted)

    def tick(self) -> None:
        """Advance by the wall time since the last tick, so plant time keeps up with wall time.

        That holds when the timer fires late (a late tick: over 1.5 periods) or the machine
        stalls: a real axis moves on under the command in force meanwhile. Of a stall longer
        than command_timeout, when the held command would begin to fade, only that much is
        integrated and plant time falls behind by the rest: a process stopped for seconds does
        not come back to an axis flung by its last command.
        """
        node, v = self.node, self.node.params.values
        if node.ended or node.exit_status is not None:
            return              # the run is over; the ticker thread may tick once more
        if not node.k and not self.listened_to():
            return
        # The stamp is the instant the plant is advanced to, even across a stall of the machine.
        now, ros_now = read_clocks(time.monotonic, node.get_clock().now,
                                   CLOCK_TOLERANCE * node.period)
        stamp = ros_now.to_msg()
        elapsed = node.period
        if node.k:
            elapsed = now - self.last_tick
            node.health.time("period", elapsed)
            node.health.counts["late_ticks"] += elapsed > 1.5 * node.period
        else:
            self.first_tick = now
        self.last_tick = now
        if self.started and now - self.last_command > v["command_timeout"]:
            node.health.count("missed_commands", "no fresh command: fading the held one")
            node.fade_held_command()
        node.apply_parameter_changes()
        # An arm rests on its brakes until the controller's first command, as a real one
        # does: released, gravity took the UR5's shoulder down before that command reached
        # it (5 cm in one run), and its law faulted. Plant time starts with that command.
        braked = node.robot is not None and not self.started
        # A stall is one stretch with the command in force, of command_timeout at most.
        for duration, u in ([] if braked else
                            node.hold.stretches(now - min(elapsed, v["command_timeout"]), now)):
            node.step(u, duration)
            if node.ended:          # failed in that step
                return
        node.applied = node.hold.u
        node.k += 1
        node.health.counts["cycles"] += 1
        node.publish_measurement(stamp, node.measure())
        duration = v["duration"]
        if duration > 0 and node.t >= duration:       # plant time: long stalls left out
            node.finish(duration, now - self.first_tick)


def main(args=None) -> int:
    return run(PlantNode, args=args)


if __name__ == "__main__":
    sys.exit(main())
