# SPDX-License-Identifier: Apache-2.0
"""``controller_node``: the adaptive law (30) with (33)/(42), or a model-based law, on the axis.

The model-based laws (``law``) are static feedforward and the LuGre observer
(core/model_compensation.py). A lifecycle node: each cycle pairs a state with the reference for
its time (by stamp in lockstep, carried to the stamp on the wall clock), applies accepted
parameter changes and a requested reset, runs the law (which engages from the measured
position at start, after a reset, on activation and after a gap in the lockstep samples) and
publishes the command and ``controller_state``. No command leaves it beyond u_max or not
finite; a fault (following error, a command pinned at u_max, one not finite) commands 0, torque
off, with the reason on /diagnostics, until ``~/reset``. With ``joints`` it runs a group of
joints, each with its own law, estimates and faults, in one command per cycle.
Its topics, services, lifecycle and behaviour: doc/nodes/controller_node.md.
"""
from __future__ import annotations

from functools import partial
import sys
import time

import numpy as np
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from .. import arm
from .. import parameters as P
from ..core.arm_law import ArmLaws
from ..core.controller import FAULT_OUT, FAULTS, OUTPUTS, E, R, U
from ..core.joint_group import JointLaws
from ..core.pairing import StampPairing, before_the_reference, reference_at, reference_late, stale
from .axis_node import AxisNode
from .health import Health
from .messages import CommandPublisher, JointIndex, finite, joint_states, stamp_ns, time_msg
from .qos import LATEST_QOS, LOCKSTEP_QOS, NEWEST_QOS, REFERENCE_QOS
from .spin import run
from .ticker import claim_collector, claim_thread, collect_due, release_collector, release_thread

DROPS = ("dropped_nan", "dropped_wrong_joint", "dropped_empty", "failed_publishes",
         "late_references", "stale_states")
MAX_STEP_PERIODS = 10      # periods the law integrates over at most, after a gap in the states
REPEAT_HOLDOFF = 0.25       # s after a command in which an unstamped one is not sent again


class ControllerNode(AxisNode, LifecycleNode):
    def __init__(self):
        # Before the node is made: one refused there is still destroyed, by the context.
        self.collector = None             # the collector's thresholds while cycles run it
        super().__init__("controller", P.CONTROLLER, arm.controller_laws, build_now=False)
        self.controller: JointLaws | ArmLaws | None = None
        self.active = False
        self.configured = ([], [])        # publishers, subscriptions: configure's, for cleanup
        self.cycles_raised = False        # wall clock: the cycles' thread claimed (or refused)
        self.real_time_thread = None      # the thread raised to wall_clock.priority, once cycling
        self.configure_error = ""
        self.health = Health(self, DROPS)
        self.health.values["lifecycle"] = "unconfigured"
        self.joint_index = JointIndex(self.joints)        # in joint_states
        self.reference_index = JointIndex(self.joints)    # in the reference's joint_names
        self.grouped = bool(self.params.values["joints"])
        self.create_service(Trigger, "~/reset", partial(self.on_reset, None))
        if self.grouped:            # one joint's reset, beside every joint's
            for j, joint in enumerate(self.joints):
                self.create_service(Trigger, f"~/{joint}/reset", partial(self.on_reset, j))
        if self.params.values["autostart"]:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                raise ValueError(self.configure_error)
            self.trigger_activate()

    # --- the lifecycle ---------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        try:
            laws = self.params.rebuild()
        except ValueError as error:
            self.configure_error = f"configure failed: {error}"
            self.get_logger().error(self.configure_error)
            return TransitionCallbackReturn.FAILURE
        # The law's compiled kernels load (or compile) on their first call, which takes some
        # 0.5 s: a call on a scratch copy here keeps that out of the first control cycle. On
        # the wall clock the plant would run on uncommanded for that long, and the adaptive
        # laws then meet a start-up error that winds m^ up beyond recovery.
        zeros = np.zeros(len(self.joints))
        scratch = arm.controller_laws(self.params.values, running=True)
        scratch.update(zeros, zeros, (zeros, zeros, zeros), self.period)
        self.use(laws if isinstance(laws, ArmLaws) else JointLaws(laws))
        self.pairing = StampPairing()   # lockstep: states and references by stamp
        self.newest_points: list[tuple[int, tuple[float, float, float]]] = []   # wall clock
        self.last_cycle = -1
        self.last_period = self.period  # what the law integrated over at last_cycle
        self.last_command = None        # the command sent for last_cycle, and when
        self.last_command_time = -float("inf")
        self.reset_requested: set[int | None] = set()   # joints to reset; None: every joint
        self.halted: dict[int, str] = {}                 # joints whose law faulted, and why
        self.waiting = None             # the newest state offered while inactive
        self.health.error = None
        v = self.params.values
        qos = LOCKSTEP_QOS if self.lockstep else LATEST_QOS
        self.command_pub = CommandPublisher(self, v, qos)
        # A group publishes each joint's law on a topic of its own, <topic>/<joint>: every
        # message keeps one axis's labels (a joint's regressor has its own theta^ entries), so
        # analyze, a recorder's reader and a plot tool take a joint's topic as a single axis's.
        topic = v["topics.controller_state"]
        self.state_pubs = [
            self.create_publisher(JointState, f"{topic}/{joint}" if self.grouped else topic,
                                  LOCKSTEP_QOS) for joint in self.joints]
        self.configured = (
            [self.command_pub.publisher, *self.state_pubs],
            [self.create_subscription(JointState, v["topics.state"], self.on_state,
                                      LOCKSTEP_QOS if self.lockstep else NEWEST_QOS),
             self.create_subscription(JointTrajectory, v["topics.reference"], self.on_reference,
                                      REFERENCE_QOS if self.lockstep else LATEST_QOS)])
        for j, joint in enumerate(self.joints):
            w = P.joint_values(v, joint)
            which = (f"regressor {w['regressor']} ({len(self.controller.labels(j)) - 1} terms)"
                     if w["law"] == "adaptive" else f"{w['law']} on a {w['friction.model']} model")
            self.get_logger().info(f"controller{f' {joint}' if self.grouped else ''}: {which}, "
                                   f"k1 {w['k1']:g}, {v['rate']:g} Hz")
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

    def destroy_node(self):
        # A run ended by a signal ends active, the collector still kept out: given back, it
        # frees the participant (ticker.release_collector). The thread's priority ends with it.
        self.give_back_collector()
        return super().destroy_node()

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

    def give_back_collector(self) -> None:
        """Give the collector back to the automatic policy, if the cycles had kept it out."""
        if self.collector is not None:
            release_collector()
            self.collector = None

    def end_wall_clock_cycles(self) -> None:
        """Give back the collector and the priority when the wall-clock cycles end.

        Inactive, nothing runs the collector after a cycle: it goes back to the automatic
        policy (unless another node of the process still keeps it out); the cycles' thread lets
        go of its priority.
        """
        self.give_back_collector()
        release_thread(self.real_time_thread, self.params.values["wall_clock.priority"])
        self.real_time_thread, self.cycles_raised = None, False

    # --- inputs ------------------------------------------------------------------------------
    def on_state(self, msg: JointState) -> None:
        state = joint_states(self, msg)
        if state is None:
            return
        stamp = stamp_ns(msg.header.stamp)
        if not self.active:            # inactive: no command; the reference is kept from now on
            self.pairing.forget_before(stamp)
            self.waiting = (stamp, state)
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
            self.health.send(self.command_pub.publisher, self.last_command)
        elif self.lockstep:
            self.pairing.add_state(stamp, state)
            self.try_cycle(stamp)
        elif self.newest_points:
            if self.last_cycle < 0 and before_the_reference(self.newest_points, stamp):
                # A first state from before the reference's first point is from before the run
                # (its delivery was late): the law starts on the next one, which is fresh.
                return self.health.count("early_states")
            if not self.cycles_raised:
                self.raise_cycle_thread()
            age = (self.get_clock().now().nanoseconds - stamp) / 1e9
            self.health.time("state_age", age)
            if stale(age, self.params.values["max_state_age"]):
                return self.health.count(
                    "stale_states", f"state for t = {stamp / 1e9:.6f} s arrived "
                    f"{age * 1e3:.1f} ms old, past max_state_age: not answered (a "
                    "backlog after a stall, or clocks that disagree)")
            reference, aligned = reference_at(self.newest_points, stamp)
            if not aligned and reference_late(self.newest_points, stamp, self.last_cycle):
                return self.health.count(
                    "late_references", f"state for t = {stamp / 1e9:.6f} s is past the newest "
                    "reference point by more than a carry goes: no command until the reference "
                    "catches up")
            if not aligned:
                self.health.counts["unaligned_references"] += 1
            self.cycle(stamp, state, reference)
            self.last_cycle = stamp

    def on_reference(self, msg: JointTrajectory) -> None:
        indices = self.reference_index(msg.joint_names)
        if indices is None:
            return self.health.count("dropped_wrong_joint", "reference without joint "
                                     f"{self.reference_index.missing(msg.joint_names)} dropped")
        if not msg.points:
            return self.health.count("dropped_empty", "reference without points dropped")
        size = max(indices) + 1
        if any(min(len(p.positions), len(p.velocities), len(p.accelerations)) < size
               for p in msg.points):
            return self.health.count("dropped_empty", "reference without position, velocity "
                                     "and acceleration dropped")
        # (xd, xd', xd''), each (points, joints) in joint order: converted once per message (a
        # lockstep message holds 100 points), each point then a row of each
        xd, vd, ad = (np.array([getattr(p, field)[:size] for p in msg.points])[:, indices]
                      for field in ("positions", "velocities", "accelerations"))
        if not (np.isfinite(xd).all() and np.isfinite(vd).all() and np.isfinite(ad).all()):
            return self.health.count("dropped_nan", "reference with NaN or Inf dropped")
        start = stamp_ns(msg.header.stamp)
        points = [(start + stamp_ns(p.time_from_start), (xd[k], vd[k], ad[k]))
                  for k, p in enumerate(msg.points)]
        if not self.lockstep:
            self.newest_points = points
            return
        self.pairing.add_references(points)
        for stamp, _ in points:
            self.try_cycle(stamp)

    def on_reset(self, joint: int | None, request, response):
        """``~/reset`` (``joint`` None: every joint), or a group's ``~/<joint>/reset``."""
        if self.controller is None:
            response.success, response.message = False, "not configured: nothing to reset"
            return response
        self.reset_requested.add(joint)
        halted = self.halted if joint is None else {joint} & set(self.halted)
        response.success, response.message = (
            True,
            f"theta^ and the integral{'' if joint is None else ' of ' + self.joints[joint]} "
            "reset at the next cycle" + ("; commanding again" if halted else ""),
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
            self.reset(stamp)
        if self.lockstep and self.last_cycle >= 0 and stamp - self.last_cycle > self.period_ns:
            # The plant went on without this law (it coasted: a pause, or commands lost), and
            # the reference with it: the law joins them again from where the axis is now.
            self.controller.engage()
        x, v = state
        out = self.controller.update(x, v, reference, self.elapsed(stamp))
        for j in np.flatnonzero(out[:, FAULT_OUT]):
            if j not in self.halted:
                self.halt(int(j), stamp, out[j])
        # The law clamps at u_max and commands 0 after a fault; what leaves here is checked
        # once more, so that no path sends a command beyond the limit or one that is not finite.
        u = self.limit(out[:, U])
        header_stamp = time_msg(stamp)
        command = self.command_pub.message(u, header_stamp)
        # refused (a recorder behind on a loaded machine): counted; the plant's command
        # timeout takes over, as for any command lost
        self.health.send(self.command_pub.publisher, command)
        self.last_command, self.last_command_time = command, time.monotonic()
        self.health.time("compute", time.perf_counter() - started)   # state in to command out
        self.health.counts["cycles"] += 1
        if self.collector is not None:
            collect_due(self.collector)
        for j, publisher in enumerate(self.state_pubs):
            if not publisher.get_subscription_count():   # only for listeners
                continue
            values = [reference[0][j], reference[1][j], reference[2][j], x[j], v[j],
                      *out[j].tolist(), *self.controller.theta(j).tolist()]
            controller_state = JointState(name=self.state_labels[j], position=values)
            controller_state.header.stamp = header_stamp
            controller_state.header.frame_id = self.frame
            self.health.send(publisher, controller_state)

    def reset(self, stamp: int) -> None:
        """Reset the laws asked for (``~/reset``: every one); they command again."""
        joints = (range(len(self.joints)) if None in self.reset_requested
                  else sorted(self.reset_requested))
        for j in joints:
            self.controller.reset(j)
            self.halted.pop(j, None)
        self.reset_requested = set()
        self.health.error = "; ".join(self.halted.values()) or None
        if not self.halted:
            self.health.values.pop("halted_at", None)
        which = "" if not self.grouped else f" of {', '.join(self.joints[j] for j in joints)}"
        self.get_logger().info(f"estimates{which} reset at t = {stamp / 1e9:.6f} s")

    def halt(self, joint: int, stamp: int, out) -> None:
        """Say why ``joint``'s law faulted: it commands 0 (torque off) until it is reset."""
        name = f"the law of {self.joints[joint]}" if self.grouped else "the law"
        fault = FAULTS[int(out[FAULT_OUT]) - 1]
        # A fault right after a gap in the states is the host's stall as much as the law's.
        since = ""
        if self.last_cycle >= 0:
            gap = f"{(stamp - self.last_cycle) / 1e6:.3g}"
            since = f", {gap} ms after the state before"
            self.health.values["halted_after_ms"] = gap
        self.halted[joint] = (
            f"{name} faulted ({fault.replace('_', ' ')}) at t = {stamp / 1e9:.6f} s "
            f"(e = {out[E]:.6g}, r = {out[R]:.6g}, theta^ finite: "
            f"{finite(self.controller.theta(joint))}{since}): commanded 0 until ~/reset")
        self.health.error = "; ".join(self.halted.values())
        self.health.values["halted_at"] = f"{stamp / 1e9:.6f}"
        self.get_logger().error(self.halted[joint])
        self.health.count("faults")
        self.health.publish()       # at once: a recorder and a watcher see it with the run

    def limit(self, u: np.ndarray) -> np.ndarray:
        """Return ``u`` within each joint's +-u_max, and 0 where it is not finite."""
        u = np.where(np.isfinite(u), u, 0.0)
        return np.where(self.u_max > 0, np.clip(u, -self.u_max, self.u_max), u)

    def elapsed(self, stamp: int) -> float:
        """Return the period the law integrates over, and keep its join's clock on true time.

        It is fixed in lockstep; on the wall clock it is the time since the last state answered,
        as states may be skipped (within ten periods). The join moves on by the time between
        the samples, whatever the law integrates over (AdaptiveController.elapse).
        """
        if self.lockstep or self.last_cycle < 0:
            self.last_period = self.period
            return self.period
        gap = max((stamp - self.last_cycle) / 1e9, 0.0)
        self.controller.elapse(gap - self.last_period)
        self.last_period = min(gap, MAX_STEP_PERIODS * self.period)
        return self.last_period

    def use(self, controller: JointLaws | ArmLaws) -> None:
        """Make ``controller`` the laws that run, and label each joint's state for them."""
        self.controller = controller
        self.state_labels = [["xd", "xd_dot", "xd_ddot", "x", "x_dot", *OUTPUTS,
                              *(f"theta.{label}" for label in controller.labels(j))]
                             for j in range(len(self.joints))]
        self.u_max = controller.u_max   # a robot joint's URDF effort where none is set

    def apply_parameter_changes(self) -> None:
        taken = self.params.take()
        if taken is None:
            return
        changed, _, laws = taken
        controller = laws if isinstance(laws, ArmLaws) else JointLaws(laws)
        controller.carry_from(self.controller)
        self.use(controller)
        self.get_logger().info(f"applied: {', '.join(sorted(changed))}")


def main(args=None) -> int:
    return run(ControllerNode, args=args)


if __name__ == "__main__":
    sys.exit(main())
