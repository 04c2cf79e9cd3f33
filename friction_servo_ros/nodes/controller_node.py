# SPDX-License-Identifier: Apache-2.0
"""``controller_node``: the adaptive law (30) with (33)/(42), or a model-based law, on the axis.

The model-based laws (``law``) are static feedforward and the LuGre observer
(core/model_compensation.py). A lifecycle node: each cycle pairs a state with the reference for
its time (by stamp in lockstep, carried to the stamp on the wall clock), applies accepted
parameter changes and a requested reset, runs the law (which engages from the measured
position at start, after a reset, on activation and after a gap in the lockstep samples) and
publishes the command and ``controller_state``; a divergence guard stops it until ``~/reset``.
Its topics, services, lifecycle and behaviour: doc/nodes/controller_node.md.
"""
from __future__ import annotations

import sys
import time

import numpy as np
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from .. import parameters as P
from ..core.controller import OUTPUTS, AdaptiveController, E, U, carry_over
from ..core.pairing import StampPairing, reference_at
from .axis_node import AxisNode
from .health import Health
from .messages import CommandPublisher, axis_state, finite, stamp_ns, time_msg
from .qos import LATEST_QOS, LOCKSTEP_QOS, REFERENCE_QOS
from .spin import run
from .ticker import claim_collector, claim_thread, collect_due, release_collector, release_thread

DROPS = ("dropped_nan", "dropped_wrong_joint", "dropped_empty")
REPEAT_HOLDOFF = 0.25       # s after a command in which an unstamped one is not sent again


class ControllerNode(AxisNode, LifecycleNode):
    def __init__(self):
        super().__init__("controller", P.CONTROLLER, P.controller, build_now=False)
        self.controller = None
        self.active = False
        self.configured = ([], [])        # publishers, subscriptions: configure's, for cleanup
        self.collector = None             # the collector's thresholds while cycles run it
        self.cycles_raised = False        # wall clock: the cycles' thread claimed (or refused)
        self.real_time_thread = None      # the thread raised to wall_clock.priority, once cycling
        self.configure_error = ""
        self.health = Health(self, DROPS)
        self.health.values["lifecycle"] = "unconfigured"
        self.create_service(Trigger, "~/reset", self.on_reset)
        if self.params.values["autostart"]:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                raise ValueError(self.configure_error)
            self.trigger_activate()

    # --- the lifecycle ---------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        try:
            config, regressor = self.params.rebuild()
        except ValueError as error:
            self.configure_error = f"configure failed: {error}"
            self.get_logger().error(self.configure_error)
            return TransitionCallbackReturn.FAILURE
        # The law's compiled kernels load (or compile) on their first call, which takes some
        # 0.5 s: a call on a scratch copy here keeps that out of the first control cycle. On
        # the wall clock the plant would run on uncommanded for that long, and the adaptive
        # laws then meet a start-up error that winds m^ up beyond recovery.
        AdaptiveController(config, regressor).update(0.0, 0.0, 0.0, 0.0, 0.0, self.period)
        self.use(AdaptiveController(config, regressor))
        self.pairing = StampPairing()   # lockstep: states and references by stamp
        self.newest_points: list[tuple[int, tuple[float, float, float]]] = []   # wall clock
        self.last_cycle = -1
        self.last_command = None        # the command sent for last_cycle, and when
        self.last_command_time = -float("inf")
        self.reset_requested = False
        self.waiting = None             # the newest state offered while inactive
        self.health.error = None
        v = self.params.values
        qos = LOCKSTEP_QOS if self.lockstep else LATEST_QOS
        self.command_pub = CommandPublisher(self, v, qos)
        self.state_pub = self.create_publisher(
            JointState, v["topics.controller_state"], LOCKSTEP_QOS
        )
        self.configured = (
            [self.command_pub.publisher, self.state_pub],
            [self.create_subscription(JointState, v["topics.state"], self.on_state, qos),
             self.create_subscription(JointTrajectory, v["topics.reference"], self.on_reference,
                                      REFERENCE_QOS if self.lockstep else LATEST_QOS)])
        which = (f"regressor {v['regressor']} ({self.controller.regressor.size} terms)"
                 if v["law"] == "adaptive" else f"{v['law']} on a {v['friction.model']} model")
        self.get_logger().info(f"controller: {which}, k1 {v['k1']:g}, {v['rate']:g} Hz")
        self.health.values["lifecycle"] = "inactive"
        return super().on_configure(state)

    def on_activate(self, state) -> TransitionCallbackReturn:
        self.active = True
        if not self.lockstep and self.params.values["wall_clock.gc"] == "between_ticks":
            # A collection inside a cycle delays its command, and the adaptive laws on the wall
            # clock do not tolerate much more delay than they have: collect after each cycle.
            self.collector = claim_collector()
        self.health.values["lifecycle"] = "active"
        self.get_logger().info("active: commanding from the state the plant waits on")
        self.controller.engage()
        if not self.lockstep:       # the pause is not a period to integrate over
            self.last_cycle = -1
        waiting, self.waiting = self.waiting, None
        if self.lockstep and waiting is not None and waiting[0] > self.last_cycle:
            # The lockstep plant offered it while this controller was inactive and waits for
            # its command (until its command_timeout, then it coasts and offers again).
            self.pairing.add_state(*waiting)
            self.try_cycle(waiting[0])
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self.active = False
        self.end_wall_clock_cycles()
        self.pairing.clear_states()
        self.health.values["lifecycle"] = "inactive"
        self.get_logger().info("inactive: not commanding; theta^ and the integral kept")
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self.release("unconfigured")
        return super().on_cleanup(state)

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self.release("finalized")
        return super().on_shutdown(state)

    def on_error(self, state) -> TransitionCallbackReturn:
        self.release("unconfigured")
        return super().on_error(state)

    def release(self, lifecycle: str) -> None:
        """No law, no subscriptions, no publishers: unconfigured, or finalized."""
        self.active = False
        self.end_wall_clock_cycles()
        self.health.values["lifecycle"] = lifecycle
        publishers, subscriptions = self.configured
        for publisher in publishers:
            self.destroy_publisher(publisher)
        for subscription in subscriptions:
            self.destroy_subscription(subscription)
        self.configured, self.controller = ([], []), None

    def raise_cycle_thread(self) -> None:
        """Raise the thread that runs the cycles to wall_clock.priority while active.

        On the wall clock that is the executor's thread, found at the first cycle.
        """
        self.cycles_raised = True
        self.real_time_thread = claim_thread(self.params.values["wall_clock.priority"],
                                             self.get_logger().warning)

    def end_wall_clock_cycles(self) -> None:
        """Give back the collector and the priority when the wall-clock cycles end.

        Inactive, nothing runs the collector after a cycle: it goes back to the automatic
        policy (unless another node of the process still keeps it out); the cycles' thread lets
        go of its priority.
        """
        if self.collector is not None:
            release_collector()
            self.collector = None
        release_thread(self.real_time_thread, self.params.values["wall_clock.priority"])
        self.real_time_thread, self.cycles_raised = None, False

    # --- inputs ------------------------------------------------------------------------------
    def on_state(self, msg: JointState) -> None:
        state = axis_state(self, msg)
        if state is None:
            return
        x, v = state
        stamp = stamp_ns(msg.header.stamp)
        if not self.active:            # inactive: no command; the reference is kept from now on
            self.pairing.forget_before(stamp)
            self.waiting = (stamp, (x, v))
        elif self.lockstep and stamp == self.last_cycle and self.health.error:
            self.health.count("halted_cycles")    # halted: not even the last command again
        elif self.lockstep and stamp == self.last_cycle and self.command_pub.multi_array and \
                time.monotonic() - self.last_command_time < REPEAT_HOLDOFF:
            # Unstamped, a second command would be taken for the next state: a state offered
            # again while the first answer was still being computed (the first cycle compiles)
            # is not answered twice. One offered again later means the answer was lost.
            self.health.count("held_off_repeats")
        elif self.lockstep and stamp == self.last_cycle:
            # The plant offers a state again when the command for it did not arrive (one sent
            # before the plant's subscription had matched this publisher is lost): the same
            # command again; the law does not run twice for one sample.
            self.health.count("repeated_commands", f"state for t = {stamp / 1e9:.6f} s offered "
                              "again: its command sent again")
            self.command_pub.publish(self.last_command)
        elif self.lockstep:
            self.pairing.add_state(stamp, (x, v))
            self.try_cycle(stamp)
        elif self.newest_points:
            if not self.cycles_raised:
                self.raise_cycle_thread()
            reference, aligned = reference_at(self.newest_points, stamp)
            if not aligned:
                self.health.counts["unaligned_references"] += 1
            self.cycle(stamp, (x, v), reference)
            self.last_cycle = stamp

    def on_reference(self, msg: JointTrajectory) -> None:
        if self.joint not in msg.joint_names:
            return self.health.count(
                "dropped_wrong_joint", f"reference without joint '{self.joint}' dropped"
            )
        i = msg.joint_names.index(self.joint)
        points = []
        for point in msg.points:
            if min(len(point.positions), len(point.velocities), len(point.accelerations)) <= i:
                return self.health.count("dropped_empty", "reference without position, velocity "
                                         "and acceleration dropped")
            values = (point.positions[i], point.velocities[i], point.accelerations[i])
            if not finite(values):
                return self.health.count("dropped_nan", "reference with NaN or Inf dropped")
            points.append((stamp_ns(msg.header.stamp) + stamp_ns(point.time_from_start), values))
        if not points:
            return self.health.count("dropped_empty", "reference without points dropped")
        if not self.lockstep:
            self.newest_points = points
            return
        self.pairing.add_references(points)
        for stamp, _ in points:
            self.try_cycle(stamp)

    def on_reset(self, request, response):
        if self.controller is None:
            response.success, response.message = False, "not configured: nothing to reset"
            return response
        self.reset_requested = True
        response.success, response.message = (
            True,
            "theta^ and the integral reset at the next cycle"
            + ("; commanding again" if self.health.error else ""),
        )
        return response

    # --- the cycle -----------------------------------------------------------------------------
    def try_cycle(self, stamp: int) -> None:
        if not self.active:
            return
        pair = self.pairing.take(stamp, after=self.last_cycle)
        if pair is not None:
            self.cycle(stamp, *pair)
            self.last_cycle = stamp

    def cycle(self, stamp: int, state, reference) -> None:
        started = time.perf_counter()
        self.apply_parameter_changes()
        if self.reset_requested:
            self.controller.reset()
            self.reset_requested = False
            self.health.error = None
            self.get_logger().info(f"estimates reset at t = {stamp / 1e9:.6f} s")
        if self.health.error:         # diverged: no command until ~/reset
            return self.health.count("halted_cycles")
        if self.lockstep and self.last_cycle >= 0 and stamp - self.last_cycle > self.period_ns:
            # The plant went on without this law (it coasted: a pause, or commands lost), and
            # the reference with it: the law joins them again from where the axis is now.
            self.controller.engage()
        out = self.controller.update(np.array([state[0]]), np.array([state[1]]), *reference,
                                     self.elapsed(stamp))[0]
        limit = self.params.values["following_error_limit"]
        estimates_finite = finite(self.controller.theta[0])
        if not (finite(out) and estimates_finite) or (limit > 0 and abs(out[E]) >= limit):
            return self.halt(stamp, out)
        header_stamp = time_msg(stamp)
        command = self.command_pub.message(float(out[U]), header_stamp)
        self.command_pub.publish(command)
        self.last_command, self.last_command_time = command, time.monotonic()
        self.health.time("compute", time.perf_counter() - started)   # state in to command out
        self.health.counts["cycles"] += 1
        if self.collector is not None:
            collect_due(self.collector)
        if not self.state_pub.get_subscription_count():   # a side topic: only for listeners
            return
        values = [*reference, *state, *out.tolist(), *self.controller.theta[0].tolist()]
        controller_state = JointState(name=self.state_labels, position=values)
        controller_state.header.stamp, controller_state.header.frame_id = header_stamp, self.frame
        self.state_pub.publish(controller_state)

    def halt(self, stamp: int, out) -> None:
        """Stop commanding, since the law diverged, and say why, until ~/reset.

        The plant's timeout and decay take over, as for a controller that died.
        """
        self.health.error = (f"the law diverged at t = {stamp / 1e9:.6f} s (u = {out[U]:.6g}, "
                             f"e = {out[E]:.6g}, theta^ finite: "
                             f"{finite(self.controller.theta[0])}): not commanding until ~/reset")
        self.get_logger().error(self.health.error)
        self.health.count("halted_cycles")

    def elapsed(self, stamp: int) -> float:
        """Return the period the law integrates over.

        It is fixed in lockstep; on the wall clock it is the time since the last state answered,
        as states may be skipped (within ten periods).
        """
        if self.lockstep or self.last_cycle < 0:
            return self.period
        return min(max((stamp - self.last_cycle) / 1e9, 0.0), 10 * self.period)

    def use(self, controller: AdaptiveController) -> None:
        """Make ``controller`` the one that runs, and label the controller state for it."""
        self.controller = controller
        self.state_labels = ["xd", "xd_dot", "xd_ddot", "x", "x_dot", *OUTPUTS,
                             *(f"theta.{label}" for label in controller.labels)]

    def apply_parameter_changes(self) -> None:
        taken = self.params.take()
        if taken is None:
            return
        changed, _, (config, regressor) = taken
        controller = AdaptiveController(config, regressor)
        carry_over(self.controller, controller)
        self.use(controller)
        self.get_logger().info(f"applied: {', '.join(sorted(changed))}")


def main(args=None) -> int:
    return run(ControllerNode, args=args)


if __name__ == "__main__":
    sys.exit(main())
