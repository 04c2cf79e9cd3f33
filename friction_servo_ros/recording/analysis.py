# SPDX-License-Identifier: Apache-2.0
"""From a recorded bag: the study's metrics, the moments parameters changed, the paper's figures.

Works on what the controller published (``controller_state``: every term of the law per cycle)
and the plant's true ``friction``; no ROS client library needed.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
import re

import numpy as np
import yaml

from .. import parameters as P
from ..core.controller import FAULTS
from ..core.metrics import tracking_metrics
from .bag import BagError, mcap_file, read_messages

PARAMS_COPY = "params.yaml"     # the run's --params-file, kept beside its bag by experiment
OVERRIDES_COPY = "controller_overrides.yaml"   # and the controller's -p overrides
DIAGNOSTIC_ERROR = 2            # diagnostic_msgs/DiagnosticStatus.ERROR
# The controller's states ending this much before the plant's mean it stopped commanding.
STOPPED_BEFORE = 0.05           # s
# A bag with fewer of the controller's states than this share of its cycles lost some: the
# host held the recorder behind the run, and what its writers no longer kept it never saw.
COMPLETE = 0.9


@dataclass
class RecordedRun:
    name: str
    t: np.ndarray                          # (K,) s, the cycle stamps
    series: dict                           # label -> (K,) from controller_state
    theta_labels: list
    friction_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    friction: np.ndarray = field(default_factory=lambda: np.zeros(0))
    parameter_changes: list = field(default_factory=list)   # (t wall ns, node, name, value)
    controller_parameters: dict = field(default_factory=dict)  # as declared at start
    counts: dict = field(default_factory=dict)
    joint: str | None = None                # a group's joint; None for a single axis
    # (s from the run's first cycle, why) where the controller stopped this joint's law: a
    # fault, or its commands ending before the plant's run did; None: it never did
    halt: tuple[float, str] | None = None

    @property
    def theta(self) -> np.ndarray:
        return np.stack([self.series[f"theta.{label}"] for label in self.theta_labels], axis=1) \
            if self.theta_labels else np.zeros((self.t.size, 0))

    def metrics(self) -> dict:
        """Return the study's figures; a halted run counts as diverged, with when and why."""
        figures = tracking_metrics(self.t, self.series["e"], self.series["u"], self.theta,
                                   diverged=self.halt is not None)
        halted_at, reason = self.halt or (None, None)
        return {**figures, "halted_at": halted_at, "halt_reason": reason}


def _stamp(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


_PARAMETER_FIELDS = {1: "bool_value", 2: "integer_value", 3: "double_value", 4: "string_value",
                     7: "integer_array_value", 8: "double_array_value", 9: "string_array_value"}


def _value(parameter_value):
    field_name = _PARAMETER_FIELDS.get(parameter_value.type)
    if field_name is None:
        return None
    value = getattr(parameter_value, field_name)
    return value if isinstance(value, (bool, int, float, str)) else list(value)


STATE_TOPIC = "/controller_state"    # a group's joints: /controller_state/<joint>


def load_run(path, joint: str | None = None) -> RecordedRun:
    """Read one joint's run from a bag (directory or .mcap): ``joint``, else the first one.

    BagError if it is unreadable or holds no control run (of that joint).
    """
    runs = load_runs(path)
    if joint is None:
        return runs[0]
    for run in runs:
        if run.joint == joint:
            return run
    raise BagError(f"{mcap_file(path)} holds no {STATE_TOPIC}/{joint} messages")


def load_runs(path) -> list[RecordedRun]:
    """Read every controlled joint's run from one bag, in the order the bag first has them.

    A single axis's bag (``/controller_state``) gives one run; a joint group's
    (``/controller_state/<joint>``) one per joint, named ``<bag>/<joint>``, with that joint's
    entry of ``/friction`` and its own controller parameters. BagError if the bag is
    unreadable or holds no control run.
    """
    states: dict = {}                      # joint (None: single axis) -> stamp -> (names, values)
    friction, changes, counts, declared = {}, [], {}, {}
    errors: list[str] = []                 # the controller's ERROR diagnostics, in order
    plant_end = -1                         # the plant's last state stamp
    last_command_age = None                # s from the plant's last command to its end
    for topic, log_time, msg in read_messages(path):
        counts[topic] = counts.get(topic, 0) + 1
        if topic == "/joint_states":
            plant_end = max(plant_end, _stamp(msg.header))
        elif topic == "/diagnostics":
            errors += [status.message for status in msg.status
                       if status.name == "/controller" and _level(status) == DIAGNOSTIC_ERROR
                       and (not errors or errors[-1] != status.message)]
            last_command_age = next((float(value.value) for status in msg.status
                                     if status.name == "/plant" for value in status.values
                                     if value.key == "last_command_age"), last_command_age)
        if topic == STATE_TOPIC or topic.startswith(f"{STATE_TOPIC}/"):
            joint = topic[len(STATE_TOPIC) + 1:] or None
            states.setdefault(joint, {})[_stamp(msg.header)] = (list(msg.name), list(msg.position))
        elif topic == "/friction":
            friction[_stamp(msg.header)] = (list(msg.name), list(msg.effort))
        elif topic == "/parameter_events":
            if msg.node == "/controller":
                for p in msg.new_parameters:
                    declared[p.name] = _value(p.value)
            for p in msg.changed_parameters:
                if p.name != "use_sim_time":
                    changes.append((log_time, msg.node, p.name, _value(p.value)))
    if not states:
        raise BagError(f"{mcap_file(path)} holds no {STATE_TOPIC} messages")
    path = Path(path)
    name = path.parent.name if path.name in ("bag",) or path.suffix == ".mcap" else path.name
    params_copy = (path if path.is_dir() else path.parent).parent / PARAMS_COPY
    if params_copy.is_file():
        # The recorder may have matched /parameter_events after the controller's first
        # declarations: what the events lack, the run's parameter file and overrides give.
        started = {**P.defaults(P.CONTROLLER),
                   **P.load_params_file(params_copy).get("controller", {})}
        overrides = params_copy.parent / OVERRIDES_COPY
        if overrides.is_file():
            started.update(yaml.safe_load(overrides.read_text()) or {})
        declared = {**started, **declared}
    runs = [_joint_run(f"{name}/{joint}" if joint else name, joint, by_stamp, friction, changes,
                       P.joint_values(declared, joint) if joint else declared, counts)
            for joint, by_stamp in states.items()]
    for run in runs:
        run.halt = _halt(run, errors, plant_end, last_command_age)
    return runs


def _level(status) -> int:
    level = status.level            # a ROS byte: bytes from some decoders, an int from others
    return level[0] if isinstance(level, (bytes, bytearray)) else int(level)


def _halt(run: RecordedRun, errors: list[str], plant_end: int,
          last_command_age: float | None) -> tuple[float, str] | None:
    """Return when and why the controller stopped ``run``'s law, from what the bag shows.

    That is its first nonzero ``fault`` in controller_state (the reason from the controller's
    /diagnostics where they name it), else an ERROR on /diagnostics, else its states ending
    STOPPED_BEFORE or more before the plant's, unless the plant's final diagnostics say its
    last command came within STOPPED_BEFORE of its end (``last_command_age``, s): then the
    recorder lost the controller's last messages, which go with the controller's writer when
    it exits before a recorder that is behind has them.
    """
    def reason(default: str) -> str:
        named = [e for e in errors if run.joint is None or run.joint in e]
        return named[0] if named else default
    fault = run.series.get("fault")
    if fault is not None and np.any(fault != 0):
        k = int(np.flatnonzero(fault)[0])
        return float(run.t[k] - run.t[0]), reason(f"{FAULTS[int(fault[k]) - 1]} fault")
    if errors and reason(""):
        said = re.search(r"at t = ([-+0-9.e]+) s", reason(""))    # the controller's own words
        at = float(said.group(1)) if said else run.t[-1]
        return float(at - run.t[0]), reason("")
    commanded = last_command_age is not None and last_command_age < STOPPED_BEFORE
    if plant_end >= 0 and plant_end / 1e9 - run.t[-1] >= STOPPED_BEFORE and not commanded:
        return (float(run.t[-1] - run.t[0]),
                f"the controller stopped commanding at its cycle of t = {run.t[-1]:.6f} s; the "
                f"plant ran on to t = {plant_end / 1e9:.6f} s{_loss(run)}")
    return None


def _loss(run: RecordedRun) -> str:
    """Return what a bag that lost the controller's states says of a stop, or nothing.

    Without the plant's final word, the end of those states may be the recorder's, not the
    controller's: still a halt, since the bag cannot show that the run went through.
    """
    rate = run.controller_parameters.get("rate")
    if not rate or run.t.size < 2:
        return ""
    cycles = int(round((run.t[-1] - run.t[0]) * rate)) + 1
    if run.t.size >= COMPLETE * cycles:
        return ""
    return (f", or the recorder lost its last states: the bag holds {run.t.size} of the "
            f"{cycles} controller states of those {run.t[-1] - run.t[0]:.3f} s at {rate:g} Hz")


def _joint_run(name, joint, states, friction, changes, declared, counts) -> RecordedRun:
    stamps = sorted(states)
    names = states[stamps[0]][0]
    # A live regressor switch changes the labels: analyse the stretch with the first ones.
    stamps = [s for s in stamps if states[s][0] == names]
    values = np.array([states[s][1] for s in stamps])
    series = {n: values[:, i] for i, n in enumerate(names)}
    f_stamps, f_values = [], []
    for stamp in sorted(friction):
        joints, effort = friction[stamp]
        i = joints.index(joint) if joint in joints else 0 if joint is None else len(effort)
        f_stamps.append(stamp)
        f_values.append(effort[i] if i < len(effort) else np.nan)
    return RecordedRun(name=name, t=np.array(stamps) / 1e9, series=series,
                       theta_labels=[n[len("theta."):] for n in names if n.startswith("theta.")],
                       friction_t=np.array(f_stamps) / 1e9, friction=np.array(f_values),
                       parameter_changes=changes, controller_parameters=declared, counts=counts,
                       joint=joint)


def joint_figures(runs: list[RecordedRun], directory) -> list[Path]:
    """Draw ``figures`` of single axes into ``directory``, a group's joint by joint.

    Every joint's runs (of every bag) go overlaid into ``directory/<joint>``.
    """
    by_joint: dict = {}
    for run in runs:
        by_joint.setdefault(run.joint, []).append(run)
    return [path for joint, joint_runs in by_joint.items()
            for path in figures(joint_runs, Path(directory) / (joint or ""))]


def figures(runs: list[RecordedRun], directory) -> list[Path]:
    """Draw PNG figures like the paper's, every run overlaid.

    They show tracking, error, control, estimates, estimated vs true friction, and the
    friction-velocity phase plot.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []

    def save(fig, name):
        path = directory / f"{name}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(runs[0].t, runs[0].series["xd"], "k--", lw=1.2, label="xd")
    for run in runs:
        ax.plot(run.t, run.series["x"], lw=0.9, label=f"x {run.name}")
    ax.set(xlabel="t [s]", ylabel="position [m]", title="Tracking")
    ax.legend(fontsize=7)
    save(fig, "tracking")
    for key, ylabel, title in (("e", "e [m]", "Tracking error"), ("u", "u [N]", "Control")):
        fig, ax = plt.subplots(figsize=(8, 4))
        for run in runs:
            ax.plot(run.t, run.series[key], lw=0.8, label=run.name)
        ax.set(xlabel="t [s]", ylabel=ylabel, title=title)
        ax.legend(fontsize=7)
        save(fig, {"e": "error", "u": "control"}[key])
    fig, ax = plt.subplots(figsize=(8, 4))
    for run in runs:
        theta = run.theta
        shown = range(min(theta.shape[1], 8))
        for j in shown:
            ax.plot(run.t, theta[:, j], lw=0.8, label=f"{run.theta_labels[j]} {run.name}")
    ax.set(xlabel="t [s]", ylabel="theta^", title="Estimates theta^ = [m^; P^] (first 8)")
    ax.legend(fontsize=6, ncol=2)
    save(fig, "estimates")
    fig, ax = plt.subplots(figsize=(8, 4))
    for run in runs:
        if run.friction.size:
            ax.plot(run.friction_t, run.friction, lw=0.8, label=f"true {run.name}")
        ax.plot(run.t, run.series["u_friction"], lw=0.8, ls="--", label=f"f^ {run.name}")
    ax.set(xlabel="t [s]", ylabel="friction [N]", title="Estimated and true friction")
    ax.legend(fontsize=7)
    save(fig, "friction")
    fig, ax = plt.subplots(figsize=(6, 5))
    for run in runs:
        if run.friction.size:
            velocity = np.interp(run.friction_t, run.t, run.series["x_dot"])
            ax.plot(velocity, run.friction, ".", ms=1.5, label=run.name)
    ax.set(xlabel="x' [m/s]", ylabel="f [N]", title="Friction against velocity")
    ax.legend(fontsize=7, markerscale=5)
    save(fig, "friction_velocity")
    return written
