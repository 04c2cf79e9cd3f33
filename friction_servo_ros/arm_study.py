# SPDX-License-Identifier: Apache-2.0
"""The study on a robot arm (config/arm.yaml): every law and ``dynamics`` under three conditions.

A study file names the robot (an arm's --params-file, arm.py), the run's length, the cases
(each a change of the controller's values) and the conditions::

    nominal     the robot as its file has it
    off         a fixed-model law's friction coefficients ``coefficients_off`` (0.3: 30 %) too
                high; the adaptive laws run as at nominal, so only fixed-model cases run it
    payload     ``payload.mass`` attached at ``payload.start``, which the controller's model
                does not know

A case with ``model: plant`` compensates with the plant's own coefficients per joint (the
anchor: a Coulomb plus viscous feedforward, set by hand as UR's friction model controller is).
Each record holds every joint's RMS e over the last second, the study's figure of merit.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from . import arm, parameters
from .core.arm_loop import ArmRun, simulate_arm
from .core.metrics import last_second_rms
from .resources import config_file
from .study import lay_out

CONDITIONS = ("nominal", "off", "payload")
FIXED_MODEL_COEFFICIENTS = ("fc", "fs", "fv")   # what model: plant takes from the plant


@dataclass(frozen=True)
class ArmCase:
    case: str
    controller: dict = field(default_factory=dict, compare=False)  # over the robot's values
    model: bool = False     # compensates with the plant's own friction coefficients


@dataclass(frozen=True)
class ArmStudy:
    robot: Path                 # the arm's --params-file
    duration: float
    cases: tuple[ArmCase, ...]
    off: float                  # the fixed-model coefficients' relative error
    payload: dict               # {mass, start}

    def values(self, case: ArmCase, condition: str) -> dict[str, dict]:
        """Return the nodes' values of ``case`` under ``condition``."""
        if condition not in CONDITIONS:
            raise ValueError(f"unknown condition {condition!r}; one of {', '.join(CONDITIONS)}")
        values = arm.load(self.robot)
        plant, controller = values["plant"], values["controller"]
        changes = parameters.coerce(parameters.TABLES["controller"],
                                    {**case.controller, "joints": plant["joints"]})
        controller.update(changes)
        for name, value in case.controller.items():     # a case's change is every joint's
            for joint in plant["joints"]:
                if f"{joint}.{name}" in controller:
                    controller[f"{joint}.{name}"] = changes[name]
        if case.model:
            scale = 1.0 + (self.off if condition == "off" else 0.0)
            for joint in plant["joints"]:
                own = parameters.joint_values(plant, joint)
                for name in FIXED_MODEL_COEFFICIENTS:
                    key = f"friction.{name}"
                    controller[f"{joint}.{key}"] = own.get(
                        key, parameters.defaults(parameters.PLANT)[key]) * scale
        if condition == "payload":
            plant["payload.mass"] = float(self.payload["mass"])
            plant["payload.start"] = float(self.payload["start"])
        parameters.validate(parameters.TABLES["controller"], controller)
        return values

    def conditions(self, case: ArmCase) -> tuple[str, ...]:
        return CONDITIONS if case.model else ("nominal", "payload")


def is_arm_study(path) -> bool:
    """Whether the study file at ``path`` is a robot's (it names one)."""
    document = yaml.safe_load(Path(config_file(path)).read_text()) or {}
    return isinstance(document, dict) and "robot" in document


def load_arm_study(path) -> ArmStudy:
    path = config_file(path)
    try:
        document = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as error:
        raise ValueError(f"cannot read the arm study {path}: {error}") from error
    unknown = set(document) - {"robot", "duration", "cases", "coefficients_off", "payload"}
    if unknown:
        raise ValueError(f"{path}: unknown keys {sorted(unknown)}")
    cases = []
    for entry in document.get("cases") or []:
        extra = set(entry) - {"case", "controller", "model"}
        if "case" not in entry or extra or entry.get("model", "plant") != "plant":
            raise ValueError(f"{path}: a case is {{case, controller, model: plant}}, got {entry}")
        cases.append(ArmCase(entry["case"], dict(entry.get("controller") or {}),
                             "model" in entry))
    if not cases:
        raise ValueError(f"{path}: no cases")
    payload = dict(document.get("payload") or {"mass": 0.0, "start": 0.0})
    duration = float(document.get("duration", 5.0))
    if not duration > 1.0:
        raise ValueError(f"{path}: duration must be > 1 s (its last second is the measure)")
    return ArmStudy(config_file(document["robot"]), duration, tuple(cases),
                    float(document.get("coefficients_off", 0.3)), payload)


def run_case(study: ArmStudy, case: ArmCase, condition: str,
             duration: float | None = None) -> tuple[dict, ArmRun]:
    """Run one case under one condition: return its record and its run."""
    values = study.values(case, condition)
    laws = arm.laws(values["controller"])
    run = simulate_arm(arm.plant(values["plant"]), laws, arm.references(values["trajectory"]),
                       duration or study.duration)
    record = {
        "case": case.case, "condition": condition, "dynamics": laws.dynamics.mode,
        "joints": list(run.joints),
        "rms_e_last1s": [last_second_rms(run.t, run.e[:, j]) for j in range(len(run.joints))],
        "max_abs_u": np.max(np.abs(run.u), axis=0).tolist(),
        "diverged": bool(run.diverged.any()),
        "pi_final": laws.pi.tolist(),
    }
    return record, run


def bag_record(case: ArmCase, condition: str, dynamics: str, bag) -> dict:
    """Return the record of a case's run through the nodes, read from its bag, as run_case's.

    pi^ is not recorded, so its ``pi_final`` is None; a joint's law that halted marks the run
    diverged.
    """
    from .recording.analysis import load_runs
    runs = load_runs(bag)
    return {
        "case": case.case, "condition": condition, "dynamics": dynamics,
        "joints": [run.joint for run in runs],
        "rms_e_last1s": [last_second_rms(run.t, run.series["e"]) for run in runs],
        "max_abs_u": [float(np.max(np.abs(run.series["u"]))) for run in runs],
        "diverged": any(run.halt is not None for run in runs),
        "pi_final": None,
    }


def format_table(records: list[dict], markdown: bool = False) -> str:
    """Return every joint's last-second RMS e per case and condition (rad) as a table."""
    joints = records[0]["joints"]
    rows = [["case", "dynamics", "condition", *joints]] + [
        [r["case"], r["dynamics"], r["condition"] + (" (faulted)" if r["diverged"] else "")]
        + [f"{x:.2e}" for x in r["rms_e_last1s"]] for r in records]
    return lay_out(rows, markdown)


def figure(records: list[dict], path: Path) -> Path:
    """Draw each joint's last-second RMS e by case, a panel per condition (log scale)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    joints = records[0]["joints"]
    cases = list(dict.fromkeys(r["case"] for r in records))
    colours = {case: f"C{i}" for i, case in enumerate(cases)}    # a case's colour everywhere
    width = 0.8 / len(cases)
    fig, axes = plt.subplots(len(CONDITIONS), 1, figsize=(9, 8.5), sharex=True, sharey=True)
    for ax, condition in zip(axes, CONDITIONS):
        for r in records:
            if r["condition"] == condition:
                i = cases.index(r["case"])
                ax.bar(np.arange(len(joints)) + i * width - 0.4 + width / 2, r["rms_e_last1s"],
                       width, color=colours[r["case"]], label=r["case"])
        ax.set_yscale("log")
        ax.set_ylabel("RMS e, last 1 s (rad)")
        ax.set_title({"nominal": "nominal",
                      "off": "the fixed model's coefficients off (the anchor alone)",
                      "payload": "a payload the model does not know"}[condition], fontsize=10)
    handles = [plt.Rectangle((0, 0), 1, 1, color=colours[c]) for c in cases]
    fig.legend(handles, cases, loc="upper center", ncol=len(cases), fontsize=8)
    axes[-1].set_xticks(range(len(joints)), [j.replace("_joint", "") for j in joints])
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
