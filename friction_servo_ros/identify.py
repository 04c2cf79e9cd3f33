# SPDX-License-Identifier: Apache-2.0
"""Friction identification of an axis: the experiments and what ``identify`` writes.

The experiments' parameter files, their offline twins, and identified.yaml,
identification.md and the figures. No ROS here.

The experiments are defined once, as the nodes' parameter values: the static one is the loop
of plant, trajectory (a constant-velocity sweep) and a stiff PID controller; the dynamic one is
the plant driven by force_source_node. ``identify`` runs them through the nodes; the offline
functions run the same values through the core (tests, quick looks). Either way the fits see
only the sampled signals (core/identification.py).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import parameters as P
from .core import identification as ID
from .core.closed_loop import sample_times, simulate
from .core.friction import friction_curve
from .core.plant import ServoPlant

IDENTIFIED = "identified.yaml"
REPORT = "identification.md"
DYNAMIC_MARGIN = 0.2        # s the dynamic run goes on after its profile's last knot


def plant_values(params_file=None) -> dict:
    """Return the plant node's values of a --params-file (its section and /**); {} for none."""
    return P.load_params_file(params_file)["plant"] if params_file else {}


def _common(plant: dict) -> dict:
    """Return what each node of an experiment takes from the plant: rate, a group's joints."""
    return {k: plant[k] for k in ("rate", "joints") if k in plant}


def joint_plant(plant: dict, joint: str) -> dict:
    """Return ``joint``'s plant values of a group's, under the plain names: one axis alone."""
    others = tuple(f"{j}." for j in P.joint_names(plant))
    return {k: v for k, v in P.joint_values(plant, joint).items()
            if k not in ("joints", "joint_name") and not k.startswith(others)}


def joint_group(plant: dict, joints: list[str]) -> dict:
    """Return a group's plant values with ``joints`` alone: the joints to identify."""
    unknown = [j for j in joints if j not in P.joint_names(plant)]
    if unknown:
        raise ValueError(f"no joint {', '.join(unknown)} in the plant's joints "
                         f"{P.joint_names(plant)}")
    others = tuple(f"{j}." for j in P.joint_names(plant) if j not in joints)
    return {**{k: v for k, v in plant.items() if not k.startswith(others)}, "joints": joints}


def static_experiment(plant: dict, velocities=None,
                      loop_mass: float | dict = 1.0) -> tuple[dict, float]:
    """({node: values}, duration) of the static experiment on the plant ``plant``.

    The PID loop is tuned for an axis of ``loop_mass`` kg (``ID.static_controller``). A group's
    joints all run it at once, each on the same sweep, under a loop of its own for a
    {joint: mass} ``loop_mass``.
    """
    sweep = ID.static_sweep(velocities)
    profile = {"profile": "sweep", "sweep.velocities": list(sweep.velocities),
               "sweep.segment": sweep.segment, "sweep.ramp": sweep.ramp,
               "sweep.travel": sweep.travel}
    if isinstance(loop_mass, dict):
        loop = dict(ID.STATIC_CONTROLLER)
        for joint, mass in loop_mass.items():
            gains = ID.static_controller(mass)
            loop.update({f"{joint}.k1": gains["k1"], f"{joint}.ki": gains["ki"]})
    else:
        loop = ID.static_controller(loop_mass)
    values = {"plant": dict(plant), "trajectory": {**_common(plant), **profile},
              "controller": {**_common(plant), **loop}}
    return values, sweep.duration


def dynamic_experiment(plant: dict, level: float | dict) -> tuple[dict, float]:
    """({node: values}, duration) of the force experiment, scaled by the friction at rest.

    ``level`` is the rest level, or a group's {joint: rest level}: each joint gets its own
    profile, all at once.
    """
    levels = level if isinstance(level, dict) else {None: level}
    source = _common(plant)
    end = 0.0
    for joint, rest in levels.items():
        profile = ID.dynamic_profile(rest)
        prefix = f"{joint}." if joint is not None else ""
        source[f"{prefix}profile.times"] = list(profile.times)
        source[f"{prefix}profile.forces"] = list(profile.forces)
        end = max(end, profile.end)
    return {"plant": dict(plant), "force_source": source}, end + DYNAMIC_MARGIN


def run_static_offline(values: dict, duration: float) -> ID.Signals:
    controller, regressor = P.controller(values["controller"])
    rate = values["plant"].get("rate", P.defaults(P.PLANT)["rate"])
    run = simulate(P.plant_config(values["plant"]), controller, regressor,
                   P.trajectory(values["trajectory"]), duration, rate)
    return ID.Signals(run.t, run.x[:, 0], run.v[:, 0], run.u[:, 0])


def run_dynamic_offline(values: dict, duration: float) -> ID.Signals:
    """Run the plant under the force profile, sample by sample as the lockstep nodes run it."""
    profile = P.force_profile(values["force_source"])
    plant = ServoPlant(P.plant_config(values["plant"]))
    t, period = sample_times(duration, values["plant"].get("rate", P.defaults(P.PLANT)["rate"]))
    x, v, u = (np.empty(t.size) for _ in range(3))
    for k, tk in enumerate(t):
        (x[k],), (v[k],) = plant.measure()
        u[k] = float(profile(tk))
        plant.step(u[k], period, float(tk))
    return ID.Signals(t, x, v, u)


def identify_offline(plant: dict, mass: float | None = None,
                     loop_mass: float = 1.0) -> tuple[ID.Identification, tuple]:
    """Both experiments through the core, and the fits; (identification, (static, dynamic)).

    ``loop_mass``: the static experiment's loop is tuned for an axis of that many kg.
    """
    values, duration = static_experiment(plant, loop_mass=loop_mass)
    static = run_static_offline(values, duration)
    result = ID.identify_static_map(static, mass)
    values, duration = dynamic_experiment(plant, ID.rest_level(result.static))
    dynamic = run_dynamic_offline(values, duration)
    return ID.add_dynamic(result, static, dynamic), (static, dynamic)


# --- the truth and the report ----------------------------------------------------------------

def truth(plant: dict) -> dict:
    """Return the plant's parameters in identified.yaml's names: what the simulator knows."""
    v = {**P.defaults(P.PLANT), **plant}
    return {"mass": v["mass"], "friction.model": v["friction.model"],
            **{k: v[k] for k in v if k.startswith("friction.") and k != "friction.model"}}


def comparison(found: dict, true: dict | None) -> list[tuple]:
    """(name, identified, true, relative error) per identified parameter."""
    rows = []
    for name, value in found.items():
        t = (true or {}).get(name)
        if isinstance(value, str):
            rows.append((name, value, t, None if t is None else (value == t)))
        else:
            rel = None if t is None or t == 0 else (value - t) / abs(t)
            rows.append((name, value, t, rel))
    return rows


def write_identified(path: Path, result: ID.Identification | dict, source: str) -> Path:
    """Write identified.yaml: one axis's result, or a group's {joint: result}.

    A group's goes in the <joint>.<name> scheme with its ``joints``.
    """
    if isinstance(result, dict):
        models = ", ".join(f"{joint} {r.model}" for joint, r in result.items())
        values = {"joints": list(result), **{f"{joint}.{name}": value
                                             for joint, r in result.items()
                                             for name, value in r.parameters().items()}}
    else:
        models, values = result.model, result.parameters()
    comment = (f"Identified by friction_servo_ros identify from {source}.\n"
               f"Model {models}; the plant's own parameter names, so this is a "
               "--params-file\nfor plant_node (a simulator of the identified axis) and for "
               "controller_node's\nmodel-based laws (law: static_feedforward or lugre_observer).")
    return P.write_params_file(path, {"/**": values}, comment)


@dataclass
class Cost:
    experiment: str
    sim_seconds: float
    wall_seconds: float
    samples: int


def report(result: ID.Identification, true: dict | None, costs: list[Cost], source: str) -> str:
    """identification.md: identified against true, the model ranking, the fits, the cost."""
    def number(x):
        return "" if x is None else (x if isinstance(x, str) else f"{x:.6g}")

    def relative(r):
        if r is None:
            return ""
        return ("yes" if r else "NO") if isinstance(r, bool) else f"{100 * r:+.3f} %"
    lines = [f"# Friction identification of {source}", "",
             f"Identified model: **{result.model}**" + ("" if true is None else
                                                        f" (true: {true['friction.model']})"), "",
             "| parameter | identified | true | error |", "|---|---|---|---|"]
    lines += [f"| `{n}` | {number(v)} | {number(t)} | {relative(r)} |"
              for n, v, t, r in comparison(result.parameters(), true)]
    pre, ring = result.presliding, result.ring
    lines += [
        "",
        "## Static map: the models ranked (BIC; chi^2 with each plateau's uncertainty)",
        "",
        f"{len(result.plateaus)} constant-velocity plateaus, "
        f"{min(abs(p.velocity) for p in result.plateaus):.3g} to "
        f"{max(abs(p.velocity) for p in result.plateaus):.3g} m/s.",
        "",
        "| rank | model | parameters (95 % interval) | chi^2 | AIC | BIC |",
        "|---|---|---|---|---|---|",
    ]
    for i, fit in enumerate(result.ranking, 1):
        shown = ", ".join(f"{k} {v:.5g} ± {fit.half_width[k]:.2g}" for k, v in fit.values.items())
        lines.append(
            f"| {i} | {fit.model} | {shown} | {fit.chi2:.4g} | {fit.aic:.4g} | {fit.bic:.4g} |"
        )
    lines += ["", "## Dynamic experiment", ""]
    if pre is None:
        lines.append("Not run: the mass was given and no force experiment recorded.")
    else:
        lines.append(f"- breakaway on the ramp at u = {pre.breakaway:.4g} N")
        if pre.sigma0 is None:
            lines.append("- no pre-sliding motion beyond the noise: a static friction model")
        else:
            lines.append(f"- pre-sliding stiffness sigma0 = {pre.sigma0:.5g} ± "
                         f"{pre.sigma0_half_width:.2g} N/m (ramp up to 0.7 of the rest level)")
        if ring is not None:
            lines.append(
                f"- bristle ring over {ring.steps} small steps: omega_n = {ring.omega:.4g} "
                f"rad/s (m omega_n^2 = {result.mass * ring.omega**2:.4g} N/m), zeta = "
                f"{ring.zeta:.3f}, so sigma1 + sigma2 = 2 m zeta omega_n = "
                f"{2 * result.mass * ring.decay_rate:.4g} N s/m"
            )
    lines.append(f"- mass {'given' if result.mass_given else 'from the pulses and coasting'}: "
                 f"{result.mass:.6g} kg")
    if costs:       # a robot's joints share the experiments: under the last joint's section
        lines += ["", "## What the experiments cost", "",
                  "| experiment | sim s | wall s | samples |", "|---|---|---|---|"]
        lines += [f"| {c.experiment} | {c.sim_seconds:.1f} | {c.wall_seconds:.1f} | {c.samples} |"
                  for c in costs]
    return "\n".join(lines) + "\n"


def figures(directory: Path, result: ID.Identification, dynamic: ID.Signals | None,
            true: dict | None) -> list[Path]:
    """static_map.png (plateaus, fitted and true maps) and presliding.png (ramp and ring fits)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    speeds = np.geomspace(min(abs(p.velocity) for p in result.plateaus) / 2,
                          max(abs(p.velocity) for p in result.plateaus) * 1.5, 400)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for sign, marker in ((1, "o"), (-1, "s")):
        pts = [p for p in result.plateaus if np.sign(p.velocity) == sign]
        ax.plot([abs(p.velocity) for p in pts], [abs(p.force) for p in pts], marker, mfc="none",
                label=f"measured, x' {'>' if sign > 0 else '<'} 0")
    ax.plot(speeds, result.static(speeds), "-", label=f"fitted {result.static.model}")
    if true is not None:
        ax.plot(speeds, friction_curve(true["friction.model"], speeds,
                                       P.plant_config(true).friction), "k--", lw=1, label="true")
    ax.set(xscale="log", xlabel="|x'| [m/s]", ylabel="|F| [N]", title="Friction-velocity map")
    ax.legend(fontsize=8)
    fig.tight_layout()
    written.append(directory / "static_map.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)
    pre, ring = result.presliding, result.ring
    if dynamic is None or pre is None:
        return written
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    first, end = pre.fit_window
    u = dynamic.u[first:end] - dynamic.u[first]
    left.plot(1e6 * (dynamic.x[first:end] - dynamic.x[first]), u, ".", ms=2, label="measured")
    level = pre.level
    if pre.sigma0 is not None:
        left.plot(-1e6 * level / pre.sigma0 * np.log1p(-u / level), u, "-", label="fit")
    if true is not None and "friction.sigma0" in true and true["friction.model"] == "lugre":
        left.plot(-1e6 * level / true["friction.sigma0"] * np.log1p(-u / level), u, "k--", lw=1,
                  label="true sigma0")
    left.set(xlabel="displacement [um]", ylabel="u [N]", title="Pre-sliding on the ramp")
    left.legend(fontsize=8)
    if ring is not None:
        tau = 1e3 * np.arange(ring.window + 1) * dynamic.period
        right.plot(tau, 1e6 * ring.responses.T, color="0.8", lw=0.5)
        right.plot(tau, 1e6 * ring.responses.mean(axis=0), "o", ms=3, label="mean of the steps")
        right.plot(tau, 1e6 * ring.fitted, "-", label=f"fit: zeta {ring.zeta:.2f}")
        right.set(xlabel="t after the step [ms]", ylabel="x / u [um/N]", title="Bristle ring")
        right.legend(fontsize=8)
    fig.tight_layout()
    written.append(directory / "presliding.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)
    return written

