# SPDX-License-Identifier: Apache-2.0
"""The region of attraction of the sampled laws: the initial errors from which a run converges.

The continuous law (33) converges from any initial error; sampled, it converges from a region
around the paper's start. Each setting (a law's --params-file, a control rate, engagement of the
position and velocity on or off, an adaptation step, a loop delay) runs section 4's reference
from a grid of initial states, all in one batch of the core: the axis starts at x(0) = -dx,
x'(0) = -dv, so that (dx, dv) = (0, 0) is section 4's start (at rest at 0, the reference at 0
moving at pi m/s), dx is the initial position error and dv the velocity error beyond the
paper's. A run converges when it has not diverged and its last-second RMS error is within
TOLERANCE (3) times that of the paper's start in the same setting without delay; where the
paper's start itself diverges, nothing converges. The law runs as the paper's, with no limit
on the command and no fault but the core's divergence at 10 m: this is the law's region, not a
drive's.

The delay margin of a setting is the largest command delay (the plant's ``command_delay``, on a
grid of quarter periods up to 8) up to which the paper's start converges at every delay, by the
same rule, and the largest up to which it stays bounded. For a law that tracks to 1e-4 m
without delay, the first is a loss of tracking more than a loss of stability.

The normalised step needs a floor under m^ (core/controller.py): where a law's file sets none,
it runs with ``NORMALIZED_MASS_MIN``. The laws without adaptation (the PID-type law and the
model-based ones) run with the paper's step only, which for them is no step at all.
No ROS here; ``study --region`` runs it and writes the table and the figure.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from . import parameters
from .core.closed_loop import simulate
from .core.controller import DIVERGENCE_LIMIT, ENGAGE_DURATION
from .core.metrics import last_second_rms
from .core.trajectory import Sinusoid
from .resources import config_file
from .study import lay_out

LAWS = ("pid", "case1", "case2", "case3", "case4", "nn", "static_feedforward", "lugre_observer")
RATES = (1000.0, 500.0)
POSITION_ERRORS = np.linspace(0.0, 1.0, 11)     # m: dx, the range 0 to 1 m
VELOCITY_ERRORS = np.linspace(0.0, 2.0, 9)      # m/s: dv, 0 to 2 m/s
DURATION = 5.0                                  # s: the study's run; the last second is judged
TOLERANCE = 3.0                                 # converged: last-second RMS e within 3x nominal
NORMALIZED_MASS_MIN = 0.1                       # kg: a tenth of the paper's 1 kg
DELAY_STEPS = np.arange(0, 8.01, 0.25)          # periods: the delays the margin is sought on


@dataclass(frozen=True)
class Setting:
    law: str                    # a config file's name: pid, case1, ..., lugre_observer
    rate: float                 # Hz
    engage: bool                # engagement over the default engage.duration, or none
    adaptation: str             # gradient or normalized
    delay: float = 0.0          # s: the plant's command_delay

    @property
    def label(self) -> str:
        return (f"{self.rate:g} Hz, {'engaged' if self.engage else 'not engaged'}, "
                f"{self.adaptation}" + (f", delay {self.delay * 1e3:g} ms" if self.delay else ""))


def method() -> str:
    """How the region is measured, as one paragraph (this module's second)."""
    return " ".join(__doc__.split("\n\n")[1].split())


def adapts(law: str) -> bool:
    """Whether the law of config/<law>.yaml adapts theta^ (so that its step matters)."""
    values = {**parameters.defaults(parameters.CONTROLLER), **_controller_values(law)}
    return values["law"] == "adaptive" and any(g > 0 for g in values["gamma"])


def settings(laws=LAWS, rates=RATES, delays=(0.0,)) -> list[Setting]:
    """Every combination that means something: both steps only for the laws that adapt."""
    return [Setting(law, float(rate), engage, adaptation, float(delay))
            for delay in delays for law in laws for rate in rates for engage in (True, False)
            for adaptation in (("gradient", "normalized") if adapts(law) else ("gradient",))]


def _controller_values(law: str) -> dict:
    return parameters.load_params_file(config_file(f"{law}.yaml")).get("controller", {})


def _law(setting: Setting):
    """Return (plant config, controller config, regressor) of a setting, as the paper's law."""
    values = parameters.load_params_file(config_file(f"{setting.law}.yaml"))
    controller = dict(values.get("controller", {}))
    controller["engage.duration"] = ENGAGE_DURATION if setting.engage else 0.0
    controller["engage.velocity"] = setting.engage
    controller["adaptation"] = setting.adaptation
    controller["u_max"], controller["following_error_limit"] = 0.0, DIVERGENCE_LIMIT
    if setting.adaptation == "normalized" and not controller.get("mass_min"):
        controller["mass_min"] = NORMALIZED_MASS_MIN
    plant = replace(parameters.plant_config(values.get("plant", {})),
                    command_delay=setting.delay)
    return (plant, *parameters.controller(controller))


def nominal(setting: Setting, duration: float = DURATION) -> tuple[float, bool]:
    """Return the last-second RMS e from the paper's start without delay, and if it diverged."""
    plant, config, regressor = _law(replace(setting, delay=0.0))
    run = simulate(plant, config, regressor, Sinusoid(), duration, setting.rate)
    rms = float(last_second_rms(run.t, run.e)[0])
    return rms, bool(run.diverged[0]) or not np.isfinite(rms)


def measure(setting: Setting, position_errors=POSITION_ERRORS, velocity_errors=VELOCITY_ERRORS,
            duration: float = DURATION) -> dict:
    """One setting over the grid of initial errors, in one batch: its record."""
    plant, config, regressor = _law(setting)
    dx, dv = (np.asarray(a, dtype=float) for a in (position_errors, velocity_errors))
    if dx[0] != 0.0 or dv[0] != 0.0:
        raise ValueError("the grids start at 0: the paper's start is what the others are "
                         "judged against")
    grid_x, grid_v = np.meshgrid(dx, dv, indexing="ij")
    run = simulate(plant, config, regressor, Sinusoid(), duration, setting.rate,
                   batch=grid_x.size, keep_theta=False, initial=(-grid_x.ravel(), -grid_v.ravel()))
    rms = last_second_rms(run.t, run.e)
    reference, reference_diverged = ((rms[0], False) if setting.delay == 0.0
                                     else nominal(setting, duration))
    ok = ~run.diverged & np.isfinite(rms)
    converged = ((ok & (rms <= TOLERANCE * reference)) if ok[0] and not reference_diverged
                 else np.zeros_like(ok))
    converged = converged.reshape(grid_x.shape)
    return {"law": setting.law, "rate": setting.rate, "engage": setting.engage,
            "adaptation": setting.adaptation, "delay": setting.delay,
            "nominal_rms_e_last1s": float(rms[0]),
            "nominal_diverged": not bool(ok[0]),
            "largest_position_error": largest(converged[:, 0], dx),
            "largest_velocity_error": largest(converged[0, :], dv),
            "converged_share": float(converged.mean()),
            "position_errors": dx.tolist(), "velocity_errors": dv.tolist(),
            "converged": converged.tolist()}


def delay_margin(setting: Setting, steps=DELAY_STEPS, duration: float = DURATION) -> dict:
    """Return the largest delays of ``steps`` (periods) the paper's start survives.

    ``largest_delay``: up to which it converges at every delay (within TOLERANCE of the run
    without delay); ``largest_bounded_delay``: up to which it does not diverge.
    """
    reference, diverged = nominal(setting, duration)
    converged, bounded = [], []
    for periods in steps:
        if diverged:
            break
        plant, config, regressor = _law(replace(setting, delay=float(periods) / setting.rate))
        run = simulate(plant, config, regressor, Sinusoid(), duration, setting.rate,
                       keep_theta=False)
        rms = last_second_rms(run.t, run.e)[0]
        if run.diverged[0] or not np.isfinite(rms):
            break
        bounded.append(float(periods))
        if len(converged) == len(bounded) - 1 and rms <= TOLERANCE * reference:
            converged.append(float(periods))

    def seconds(periods):
        return None if periods is None else periods / setting.rate
    largest = converged[-1] if converged else None
    largest_bounded = bounded[-1] if bounded else None
    return {"law": setting.law, "rate": setting.rate, "engage": setting.engage,
            "adaptation": setting.adaptation, "nominal_rms_e_last1s": reference,
            "largest_delay_periods": largest, "largest_delay": seconds(largest),
            "largest_bounded_delay_periods": largest_bounded,
            "largest_bounded_delay": seconds(largest_bounded),
            "searched_up_to_periods": float(steps[-1])}


def largest(converged, errors) -> float | None:
    """Return the largest error up to which every smaller one on the grid converges.

    None where even the paper's start does not.
    """
    if not converged[0]:
        return None
    failed = np.flatnonzero(~np.asarray(converged, dtype=bool))
    return float(errors[failed[0] - 1] if failed.size else errors[-1])


def region(laws=LAWS, rates=RATES, duration: float = DURATION, progress=None,
           position_errors=POSITION_ERRORS, velocity_errors=VELOCITY_ERRORS,
           delays=(0.0,)) -> list[dict]:
    """Return the records of every setting of ``laws`` at ``rates`` and ``delays`` (s)."""
    chosen = settings(laws, rates, delays)
    records = []
    for i, setting in enumerate(chosen):
        if progress is not None:
            progress(i, len(chosen), f"{setting.law}, {setting.label}")
        records.append(measure(setting, position_errors, velocity_errors, duration))
    return records


def delay_margins(laws=LAWS, rates=RATES, duration: float = DURATION, progress=None,
                  steps=DELAY_STEPS) -> list[dict]:
    """Return the delay margin of every setting of ``laws`` at ``rates``."""
    chosen = settings(laws, rates)
    records = []
    for i, setting in enumerate(chosen):
        if progress is not None:
            progress(i, len(chosen), f"delay margin: {setting.law}, {setting.label}")
        records.append(delay_margin(setting, steps, duration))
    return records


MARGIN_COLUMNS = ("law", "rate", "engaged", "adaptation", "converges up to", "bounded up to",
                  "nominal RMS e last 1 s")


def format_margins(records: list[dict], markdown: bool = False) -> str:
    def delay(record, key):
        periods = record[f"{key}_periods"]
        if periods is None:
            return "none"
        beyond = "+" if periods == record["searched_up_to_periods"] else ""
        return f"{record[key] * 1e3:g} ms ({periods:g}{beyond} T)"
    rows = [[r["law"], f"{r['rate']:g} Hz", "yes" if r["engage"] else "no", r["adaptation"],
             delay(r, "largest_delay"), delay(r, "largest_bounded_delay"),
             f"{r['nominal_rms_e_last1s']:.2e}"]
            for r in records]
    return lay_out([list(MARGIN_COLUMNS), *rows], markdown)


COLUMNS = ("law", "rate", "engaged", "adaptation", "delay", "largest dx at rest",
           "largest dv at dx = 0", "share of the grid", "nominal RMS e last 1 s")


def format_table(records: list[dict], markdown: bool = False) -> str:
    def bound(value, unit):
        return "none" if value is None else f"{value:g} {unit}"
    rows = [[r["law"], f"{r['rate']:g} Hz", "yes" if r["engage"] else "no", r["adaptation"],
             f"{r.get('delay', 0.0) * 1e3:g} ms", bound(r["largest_position_error"], "m"),
             bound(r["largest_velocity_error"], "m/s"),
             f"{r['converged_share']:.0%}",
             "diverged" if r["nominal_diverged"] else f"{r['nominal_rms_e_last1s']:.2e}"]
            for r in records]
    return lay_out([list(COLUMNS), *rows], markdown)


def figure(records: list[dict], path: Path) -> Path:
    """One small map per law (rows) and setting (columns): converged initial errors filled."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    laws = list(dict.fromkeys(r["law"] for r in records))
    columns = list(dict.fromkeys(_column(r) for r in records))
    fig, axes = plt.subplots(len(laws), len(columns), squeeze=False, sharex=True, sharey=True,
                             figsize=(1.6 * len(columns) + 1.5, 1.3 * len(laws) + 1.0))
    for ax in axes.ravel():
        ax.set_axis_off()
    for r in records:
        ax = axes[laws.index(r["law"]), columns.index(_column(r))]
        ax.set_axis_on()
        dx, dv = r["position_errors"], r["velocity_errors"]
        ax.imshow(np.asarray(r["converged"], dtype=float).T, origin="lower", cmap="Greens",
                  vmin=0.0, vmax=1.0, aspect="auto", extent=(dx[0], dx[-1], dv[0], dv[-1]))
        ax.tick_params(labelsize=6)
    for i, law in enumerate(laws):
        axes[i, 0].set_ylabel(f"{law}\ndv, m/s", fontsize=7)
    for j, (rate, engage, adaptation, delay) in enumerate(columns):
        axes[0, j].set_title(f"{rate:g} Hz\n{'engaged' if engage else 'no engage'}\n"
                             f"{adaptation}" + (f"\n{delay * 1e3:g} ms" if delay else ""),
                             fontsize=7)
        axes[-1, j].set_xlabel("dx, m", fontsize=7)
    fig.suptitle("Initial errors from which the sampled law converges (filled)", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _column(record: dict) -> tuple:
    return record["rate"], record["engage"], record["adaptation"], record.get("delay", 0.0)


def margin_figure(records: list[dict], path: Path) -> Path:
    """Draw the delay margin of each law, one bar per setting, in periods."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    laws = list(dict.fromkeys(r["law"] for r in records))
    columns = list(dict.fromkeys(_column(r)[:3] for r in records))
    width = 0.8 / len(columns)
    fig, ax = plt.subplots(figsize=(9.0, 4.6))
    for j, column in enumerate(columns):
        heights = [next((r["largest_bounded_delay_periods"] or 0.0 for r in records
                         if r["law"] == law and _column(r)[:3] == column), 0.0) for law in laws]
        rate, engage, adaptation = column
        ax.bar(np.arange(len(laws)) + (j - (len(columns) - 1) / 2) * width, heights, width,
               label=f"{rate:g} Hz, {'engaged' if engage else 'not engaged'}, {adaptation}")
    ax.set_xticks(np.arange(len(laws)), laws, fontsize=8, rotation=15)
    ax.set_ylabel("largest delay bounded, periods")
    ax.set_title(f"Delay margin from section 4's start, searched up to "
                 f"{records[0]['searched_up_to_periods']:g} periods (0: only without delay, "
                 "or never)", fontsize=9)
    ax.legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.18))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
