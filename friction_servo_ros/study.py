"""The simulation study of section 4, case by case, through the offline core.

The cases, their parameter files and the run length come from config/study.yaml; each case's
values are read from the same --params-file the ROS nodes take, so the offline study and a
run through the nodes use one set of numbers.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import yaml

from . import parameters
from .core.closed_loop import simulate
from .core.metrics import run_metrics
from .resources import config_file


@dataclass(frozen=True)
class StudyCase:
    case: str                       # pid, case1..case4, nn
    params_file: str                # path of its --params-file
    k1: tuple[float, ...] = ()      # gains run one after another; empty: the file's k1

    def node_parameters(self) -> dict[str, dict]:
        return parameters.load_params_file(self.params_file)

    def runs(self):
        """(k1 override or None) for each run of this case."""
        return self.k1 or (None,)


def load_study(path=None) -> tuple[float, list[StudyCase]]:
    """(duration, cases) of a study definition; config/study.yaml by default."""
    path = config_file(path or "study.yaml")
    try:
        document = yaml.safe_load(path.read_text())
        cases = [StudyCase(c["case"], str(config_file(c["params"])), tuple(c.get("k1", ())))
                 for c in document["cases"]]
        return float(document["duration"]), cases
    except (OSError, yaml.YAMLError, KeyError, TypeError) as error:
        raise ValueError(f"bad study definition {path}: {error!r}") from error


MODEL_BASED = {"static_feedforward": "static feedforward", "lugre_observer": "LuGre observer"}


def describe(case: str, config, regressor) -> dict:
    """The law and regressor columns of a record."""
    adaptive = np.any(np.asarray(config.gamma) > 0)
    law = MODEL_BASED.get(config.compensation.law, "adaptive" if adaptive else "PID-type")
    return {"law": law,
            "regressors": f"RBF x{regressor.size}" if case == "nn" and regressor.centres.size
            else ("none" if regressor.size == 0 else "[" + ", ".join(regressor.terms) + "]")}


def run_offline(case: StudyCase, duration: float, rate: float | None = None) -> list[dict]:
    """All runs of a case through the core (the PID gains as one batch): one record per run."""
    values = case.node_parameters()
    plant = parameters.plant_config(values["plant"])
    reference = parameters.trajectory(values["trajectory"])
    controller, regressor = parameters.controller(values["controller"])
    rate = rate or values["controller"].get("rate", parameters.defaults(parameters.CONTROLLER)["rate"])
    gains = [k for k in case.runs() if k is not None] or [float(controller.k1)]
    run = simulate(plant, replace(controller, k1=np.array(gains)), regressor, reference, duration,
                   rate, batch=len(gains))
    gamma = list(values["controller"].get("gamma", parameters.defaults(parameters.CONTROLLER)["gamma"]))
    return [{"case": case.case, **describe(case.case, controller, regressor), "k1": k1,
             "gamma": gamma[0] if len(gamma) == 1 else gamma, "rate": float(rate),
             **run_metrics(run, b)} for b, k1 in enumerate(gains)]


COLUMNS = [("case", "case", "{}"), ("law", "law", "{}"), ("regressors", "regressors", "{}"),
           ("k1", "k1", "{:g}"), ("gamma", "Gamma", "{}"), ("rms_e", "RMS e", "{:.3e}"),
           ("rms_e_last1s", "RMS e last 1 s", "{:.3e}"),
           ("max_abs_e_last1s", "max|e| last 1 s", "{:.3e}"), ("max_abs_u", "max|u|", "{:.1f}"),
           ("theta_final", "final theta^", "{}"), ("diverged", "diverged", "{}")]


def format_table(records: list[dict], markdown: bool = False) -> str:
    """A plain-text (or Markdown) table of study records; long theta^ vectors are abbreviated."""
    def cell(record, key, fmt):
        value = record[key]
        if key == "theta_final":
            shown = ", ".join(f"{x:.3g}" for x in value[:5])
            return "[" + shown + (f", ... ({len(value)})" if len(value) > 5 else "") + "]"
        if key == "gamma" and isinstance(value, list):
            return "[" + ", ".join(f"{g:g}" for g in value) + "]"
        return fmt.format(value) if key != "gamma" else f"{value:g}"
    rows = [[title for _, title, _ in COLUMNS]] + [[cell(r, k, f) for k, _, f in COLUMNS] for r in records]
    if markdown:
        lines = ["| " + " | ".join(row) + " |" for row in rows]
        lines.insert(1, "|" + "|".join("---" for _ in COLUMNS) + "|")
        return "\n".join(lines)
    widths = [max(len(row[i]) for row in rows) for i in range(len(COLUMNS))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in rows)
