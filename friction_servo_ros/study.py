# SPDX-License-Identifier: Apache-2.0
"""Studies through the offline core: section 4's study, and laws compared over plants.

A study file (config/study.yaml, config/comparison.yaml) names the cases, each with the same
--params-file the ROS nodes take, so the offline study and a run through the nodes use one set
of numbers. Optionally it names plant variants, each a change of the case file's plant
(``scale`` multiplies a value, ``set`` replaces it); every case then runs on every variant.
A ``controller`` mapping changes every case's controller values (config/study.yaml: the paper's
law as section 4 runs it). A case with ``model: identified`` gets the identified axis
(identify's identified.yaml, the plant's own parameter names) for its controller: the
model-based laws compensate with it.
The ``identified`` key says where that comes from: ``identify`` (the nominal plant,
identified first) or a path.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import yaml

from . import parameters
from .core.closed_loop import simulate
from .core.metrics import run_metrics
from .resources import config_file

NOMINAL = "nominal"     # the plant variant that ``identified: identify`` identifies


@dataclass(frozen=True)
class StudyCase:
    case: str                       # pid, case1..case4, nn, or any name the study gives
    params_file: str                # path of its --params-file
    k1: tuple[float, ...] = ()      # gains run one after another; empty: the file's k1
    plant: str = ""                 # name of the plant variant; "" for the file's plant
    plant_changes: dict = field(default_factory=dict, compare=False)   # {scale: {}, set: {}}
    model: bool = False             # the controller takes the identified axis
    controller_changes: dict = field(default_factory=dict, compare=False)   # the study's own

    @property
    def name(self) -> str:
        return f"{self.case}-{self.plant}" if self.plant else self.case

    def node_parameters(self, identified: dict | None = None) -> dict[str, dict]:
        """Return the nodes' values: the case file, and the plant variant over it.

        For a case with ``model``, the identified axis goes over the controller's values.
        """
        values = parameters.load_params_file(self.params_file)
        values["plant"] = vary(values["plant"], self.plant_changes)
        every = parameters.coerce(parameters.CONTROLLER, self.controller_changes)
        values["controller"] = {**values["controller"], **every}
        if self.model:
            if identified is None:
                raise ValueError(f"case {self.case} compensates with the identified model: the "
                                 "study needs one (its 'identified' key)")
            values["controller"] = {**values["controller"], **identified}
        return values

    def runs(self):
        """(k1 override or None) for each run of this case."""
        return self.k1 or (None,)


def vary(plant: dict, changes: dict) -> dict:
    """Return ``plant``'s values with a variant's changes.

    ``scale`` multiplies (the table's default where the file gives none), ``set`` replaces;
    both are checked against the plant's table.
    """
    unknown = set(changes) - {"scale", "set"}
    if unknown:
        raise ValueError(f"a plant variant has scale and set, not {sorted(unknown)}")
    full = {**parameters.defaults(parameters.PLANT), **plant}
    out = dict(plant)
    for name, factor in (changes.get("scale") or {}).items():
        if name not in full or not isinstance(full[name], float):
            raise ValueError(f"cannot scale {name!r}: not a number of the plant")
        out[name] = full[name] * float(factor)
    out.update(parameters.coerce(parameters.PLANT, changes.get("set") or {}))
    parameters.validate(parameters.PLANT, out)
    return out


def load_study(path=None) -> tuple[float, list[StudyCase]]:
    """Load (duration, cases) of a study definition; config/study.yaml by default.

    With plant variants every case is there once per variant, variant by variant.
    """
    path = config_file(path or "study.yaml")
    try:
        document = yaml.safe_load(path.read_text())
        plants = document.get("plants") or {"": {}}
        every = document.get("controller") or {}
        cases = [StudyCase(c["case"], str(config_file(c["params"])), tuple(c.get("k1", ())),
                           plant, changes or {}, c.get("model") == "identified", every)
                 for plant, changes in plants.items() for c in document["cases"]]
        for case in cases:
            case.node_parameters({})        # a bad variant or file fails here, not mid-study
        return float(document["duration"]), cases
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError) as error:
        raise ValueError(f"bad study definition {path}: {error!r}") from error
    except ValueError as error:
        raise ValueError(f"bad study definition {path}: {error}") from error


def identified_source(path=None) -> str | Path | None:
    """Say where the study's identified model comes from.

    "identify" (identify its nominal plant first), the path of an identified.yaml, or None (no
    case uses one).
    """
    path = config_file(path or "study.yaml")
    source = (yaml.safe_load(path.read_text()) or {}).get("identified")
    if source is None or source == "identify":
        return source
    return config_file(str(source))


def nominal_plant(cases: list[StudyCase]) -> dict:
    """Return the plant values of the variant named nominal (else the first case's)."""
    case = next((c for c in cases if c.plant == NOMINAL), cases[0])
    return case.node_parameters({})["plant"]


def load_identified(path) -> dict:
    """Return the controller's values of an identified.yaml."""
    return parameters.load_params_file(path)["controller"]


MODEL_BASED = {"static_feedforward": "static feedforward", "lugre_observer": "LuGre observer"}


def describe(config, regressor) -> dict:
    """Return the law and regressor columns of a record."""
    adaptive = np.any(np.asarray(config.gamma) > 0)
    law = MODEL_BASED.get(config.compensation.law, "adaptive" if adaptive else "PID-type")
    if config.compensation.law != "adaptive":
        return {"law": law, "regressors": f"fixed {config.compensation.model} model"}
    return {"law": law,
            "regressors": f"RBF x{regressor.size}" if regressor.centres.size
            else ("none" if regressor.size == 0 else "[" + ", ".join(regressor.terms) + "]")}


def run_offline(case: StudyCase, duration: float, rate: float | None = None,
                identified: dict | None = None) -> list[dict]:
    """All runs of a case through the core (the PID gains as one batch): one record per run.

    A joint group's case runs each joint alone (the joints are independent), as ``case/joint``.
    """
    values = case.node_parameters(identified)
    grouped = values["controller"].get("joints")
    joints = parameters.joint_names(values["controller"]) if grouped else [None]
    return [record for joint in joints
            for record in _run_joint(case, values, joint, duration, rate)]


def _run_joint(case: StudyCase, values: dict, joint: str | None, duration: float,
               rate: float | None) -> list[dict]:
    if joint is not None:
        values = {node: parameters.joint_values(v, joint) for node, v in values.items()}
    plant = parameters.plant_config(values["plant"])
    reference = parameters.trajectory(values["trajectory"])
    controller, regressor = parameters.controller(values["controller"])
    rate = rate or values["controller"].get(
        "rate", parameters.defaults(parameters.CONTROLLER)["rate"]
    )
    gains = [k for k in case.runs() if k is not None] or [float(controller.k1)]
    run = simulate(plant, replace(controller, k1=np.array(gains)), regressor, reference, duration,
                   rate, batch=len(gains))
    gamma = list(
        values["controller"].get("gamma", parameters.defaults(parameters.CONTROLLER)["gamma"])
    )
    plant_column = {"plant": case.plant} if case.plant else {}
    name = case.case if joint is None else f"{case.case}/{joint}"
    return [{"case": name, **plant_column, **describe(controller, regressor), "k1": k1,
             "gamma": gamma[0] if len(gamma) == 1 else gamma, "rate": float(rate),
             **run_metrics(run, b)} for b, k1 in enumerate(gains)]


COLUMNS = [("case", "case", "{}"), ("law", "law", "{}"), ("regressors", "regressors", "{}"),
           ("k1", "k1", "{:g}"), ("gamma", "Gamma", "{}"), ("rms_e", "RMS e", "{:.3e}"),
           ("rms_e_last1s", "RMS e last 1 s", "{:.3e}"),
           ("max_abs_e_last1s", "max|e| last 1 s", "{:.3e}"), ("max_abs_u", "max|u|", "{:.1f}"),
           ("theta_final", "final theta^", "{}"), ("diverged", "diverged", "{}")]


# A comparison over plants: the plant, the errors over the whole run and the effort.
COMPARISON_COLUMNS = [COLUMNS[0], ("plant", "plant", "{}"), *COLUMNS[1:4],
                      ("rms_e", "RMS e", "{:.3e}"), ("max_abs_e", "max|e|", "{:.3e}"),
                      ("rms_e_last1s", "RMS e last 1 s", "{:.3e}"),
                      ("max_abs_e_last1s", "max|e| last 1 s", "{:.3e}"),
                      ("rms_u", "RMS u", "{:.2f}"), ("max_abs_u", "max|u|", "{:.1f}"),
                      ("diverged", "diverged", "{}")]


def format_table(records: list[dict], markdown: bool = False) -> str:
    """Format study records as a plain-text (or Markdown) table.

    Long theta^ vectors are abbreviated. Records with a plant (a comparison) get the
    comparison's columns.
    """
    columns = COMPARISON_COLUMNS if records and "plant" in records[0] else COLUMNS
    def cell(record, key, fmt):
        value = record[key]
        if key == "theta_final":
            shown = ", ".join(f"{x:.3g}" for x in value[:5])
            return "[" + shown + (f", ... ({len(value)})" if len(value) > 5 else "") + "]"
        if key == "diverged" and record.get("halted_at") is not None:
            return f"halted at {record['halted_at']:.3f} s"
        if key == "gamma" and isinstance(value, list):
            return "[" + ", ".join(f"{g:g}" for g in value) + "]"
        return fmt.format(value) if key != "gamma" else f"{value:g}"

    rows = [[title for _, title, _ in columns]] + [
        [cell(r, k, f) for k, _, f in columns] for r in records
    ]
    return lay_out(rows, markdown)


def lay_out(rows: list[list[str]], markdown: bool = False) -> str:
    """Rows of cells (the first the titles) as aligned plain text, or as a Markdown table."""
    if markdown:    # a bar inside a cell (max|e|) would end it
        lines = ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in rows]
        lines.insert(1, "|" + "|".join("---" for _ in rows[0]) + "|")
        return "\n".join(lines)
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in rows)
