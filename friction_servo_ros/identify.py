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

from . import arm
from . import parameters as P
from .core import identification as ID
from .core.closed_loop import sample_times, simulate
from .core.friction import friction_curve
from .core.plant import ServoPlant
from .core.rigid_body import RigidBody

IDENTIFIED = "identified.yaml"
REPORT = "identification.md"
DYNAMIC_MARGIN = 0.2        # s the dynamic run goes on after its profile's last knot


def plant_values(params_file=None) -> dict:
    """Return the plant node's values of a --params-file (its section and /**); {} for none.

    An arm's carry its URDF text and its joints (arm.load).
    """
    return arm.load_params(params_file)["plant"] if params_file else {}


def _robot(plant: dict) -> dict:
    """Return what an arm's controller and force source take of its plant.

    Its URDF, gravity and armature.
    """
    return {"robot_description": arm.description(plant),
            **{k: v for k, v in plant.items() if k in ("gravity", "armature")
               or k.endswith(".armature")}}


def _start_mass_matrix(plant: dict):
    """Return an arm's joints and its mass matrix (armature in) at the start pose."""
    body = arm.body(plant)
    start = [P.joint_values({**P.defaults(P.PLANT), **plant}, joint)["initial_position"]
             for joint in body.names]
    return body.names, body.mass_matrix(start)


def arm_inertia(plant: dict) -> dict:
    """Return each arm joint's own inertia at the start pose, M_jj + armature: its "mass".

    The force experiment weighs it so, the joint alone, the others braked (M_jj does not
    depend on the joint's own angle, only on those beyond it, which rest).
    """
    names, mass = _start_mass_matrix(plant)
    return dict(zip(names, map(float, np.diag(mass))))


def loop_inertia(plant: dict) -> dict:
    """Return the inertia each arm joint's static loop is tuned for, 1 / (M^-1)_jj.

    What a stiff loop sees at the joint with the others free to move: under gains for M_jj
    the two-link arm's elbow (a third of it) rang at the sampling rate.
    """
    names, mass = _start_mass_matrix(plant)
    return dict(zip(names, map(float, 1.0 / np.diag(np.linalg.inv(mass)))))


def braked_joints(plant: dict, joints: list[str]) -> dict:
    """Return an arm's plant values with ``joints`` free, the others braked at the start pose.

    The force experiment drives each joint of an arm so, alone: free, the others' bristles
    would ring with it through the coupling inertia (the UR5 elbow's sigma1 came out 28 %
    high). ``identify --joints`` brakes the joints it does not identify.
    """
    from .core.rigid_body import braked
    start = {**P.defaults(P.PLANT), **plant}
    others = {other: P.joint_values(start, other)["initial_position"]
              for other in P.joint_names(plant) if other not in joints}
    values = {k: v for k, v in joint_group(plant, joints).items()
              if k != "robot_description_file"}
    values["robot_description"] = braked(arm.description(plant), others)
    return values


def friction_side(plant: dict, signals: dict) -> dict:
    """Return each joint's signals as the fits take them: an arm's less its rigid-body torque."""
    if not arm.described(plant):
        return signals
    return ID.without_rigid_body(signals, arm.body(plant))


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


def static_experiment(plant: dict, velocities=None, loop_mass: float | dict | None = None,
                      travel: float = ID.STATIC_TRAVEL) -> tuple[dict, float]:
    """({node: values}, duration) of the static experiment on the plant ``plant``.

    The PID loop is tuned for an axis of ``loop_mass`` kg (``ID.static_controller``; default
    1). A group's joints all run it at once, each on the same sweep, under a loop of its own
    for a {joint: mass} ``loop_mass``. An arm's joints sweep from their start pose, each
    loop tuned for the joint's own inertia there by default, with the URDF's inverse
    dynamics in the loop (``dynamics: model``), as a robot's own controller has it.
    ``travel``: slid on each plateau at least (ID.static_sweep).
    """
    sweep = ID.static_sweep(velocities, travel)
    profile = {"profile": "sweep", "sweep.velocities": list(sweep.velocities),
               "sweep.segment": sweep.segment, "sweep.ramp": sweep.ramp,
               "sweep.travel": sweep.travel}
    robot = {}
    if arm.described(plant):
        loop_mass = loop_inertia(plant) if loop_mass is None else loop_mass
        robot = {"dynamics": "model", **_robot(plant)}
        profile.update({f"{joint}.sweep.start": P.joint_values(plant, joint).get(
            "initial_position", 0.0) for joint in P.joint_names(plant)})
    loop_mass = 1.0 if loop_mass is None else loop_mass
    if isinstance(loop_mass, dict):
        loop = dict(ID.STATIC_CONTROLLER)
        for joint, mass in loop_mass.items():
            gains = ID.static_controller(mass)
            loop.update({f"{joint}.k1": gains["k1"], f"{joint}.ki": gains["ki"]})
    else:
        loop = ID.static_controller(loop_mass)
    values = {"plant": dict(plant), "trajectory": {**_common(plant), **profile},
              "controller": {**_common(plant), **loop, **robot}}
    return values, sweep.duration


def dynamic_experiment(plant: dict, level: float | dict) -> tuple[dict, float]:
    """({node: values}, duration) of the force experiment, scaled by the friction at rest.

    ``level`` is the rest level, or a group's {joint: rest level}: each joint gets its own
    profile, all at once. On an arm (one joint free, ``braked_joints``) the force source adds
    the arm's holding torque, gravity and Coriolis, as a torque-controlled arm's own gravity
    compensation does: the profile then acts on the joint's friction and inertia alone.
    """
    levels = level if isinstance(level, dict) else {None: level}
    source = {**_common(plant), **(_robot(plant) if arm.described(plant) else {})}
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


def run_arm_offline(values: dict, duration: float,
                    force_source: bool = False) -> dict[str, ID.Signals]:
    """Run an arm's experiment through the core, sample by sample as the lockstep nodes do.

    The static loop (plant, trajectory, controller), or with ``force_source`` each joint's
    profile plus the arm's holding torque at the measured state; {joint: signals}.
    """
    from .core.arm_loop import simulate_arm
    rate = values["plant"].get("rate", P.defaults(P.PLANT)["rate"])
    plant = arm.plant(values["plant"])
    if force_source:
        source = values["force_source"]
        profiles, body = P.per_joint(P.force_profile, source), arm.body(source)
        t, period = sample_times(duration, rate)
        x, v, u = (np.empty((t.size, body.size)) for _ in range(3))
        for k, tk in enumerate(t):
            x[k], v[k] = plant.q, plant.v
            u[k] = [float(profile(tk)) for profile in profiles] + body.holding_torque(
                x[k], v[k], period)
            plant.step(u[k], period, float(tk))
    else:
        run = simulate_arm(plant, arm.laws(values["controller"]),
                           arm.references(values["trajectory"]), duration, rate)
        t, x, v, u = run.t, run.x, run.v, run.u
    return {joint: ID.Signals(t, x[:, j], v[:, j], u[:, j])
            for j, joint in enumerate(plant.body.names)}


def identify_experiments(plant: dict, run, mass: float | None = None,
                         loop_mass: float | dict | None = None, velocities=None,
                         travel: float = ID.STATIC_TRAVEL) -> dict:
    """Both experiments of a group or an arm by ``run``, and the fits; {joint: (result, dynamic)}.

    ``run(name, values, duration, force_source=False)`` runs one experiment's node values and
    returns {joint: signals}; a single axis's are under its joint_name. An arm's joints
    sweep together; the force experiment then drives each alone, the others braked, one run
    (``dynamic-<joint>``) per joint. Its signals lose the arm's rigid-body torque before they
    are fitted (``friction_side``).
    """
    grouped = bool(plant.get("joints"))
    statics = friction_side(plant, run("static", *static_experiment(
        plant, velocities, loop_mass, travel)))
    results = {joint: ID.identify_static_map(static, mass) for joint, static in statics.items()}
    levels = {joint: ID.rest_level(result.static) for joint, result in results.items()}
    if arm.described(plant):
        dynamics = {}
        for joint, level in levels.items():
            alone = braked_joints(plant, [joint])
            values, duration = dynamic_experiment(alone, {joint: level})
            dynamics.update(friction_side(alone, run(f"dynamic-{joint}", values, duration,
                                                     force_source=True)))
    else:
        values, duration = dynamic_experiment(plant, levels if grouped else levels.popitem()[1])
        dynamics = run("dynamic", values, duration, force_source=True)
    return {joint: (ID.add_dynamic(results[joint], statics[joint], dynamics[joint]),
                    dynamics[joint]) for joint in statics}


def identify_arm_offline(plant: dict, **sweep) -> dict:
    """Run an arm's experiments through the core, and fit them (``sweep``: the sweep's)."""
    return identify_experiments(
        plant, lambda name, values, duration, force_source=False:
        run_arm_offline(values, duration, force_source), **sweep)


def identify_offline(plant: dict, mass: float | None = None, loop_mass: float | None = None,
                     velocities=None, travel: float = ID.STATIC_TRAVEL
                     ) -> tuple[ID.Identification, tuple]:
    """Both experiments through the core, and the fits; (identification, (static, dynamic)).

    ``loop_mass``: the static experiment's loop is tuned for an axis of that many kg (1);
    ``velocities`` and ``travel``: its sweep's.
    """
    values, duration = static_experiment(plant, velocities, loop_mass, travel)
    static = run_static_offline(values, duration)
    result = ID.identify_static_map(static, mass)
    values, duration = dynamic_experiment(plant, ID.rest_level(result.static))
    dynamic = run_dynamic_offline(values, duration)
    return ID.add_dynamic(result, static, dynamic), (static, dynamic)


# --- the truth and the report ----------------------------------------------------------------

def truth(plant: dict, mass: float | None = None) -> dict:
    """Return the plant's parameters in identified.yaml's names: what the simulator knows.

    ``mass``: what the axis weighs where ``plant`` does not say (an arm joint's inertia).
    """
    v = {**P.defaults(P.PLANT), **plant}
    return {"mass": v["mass"] if mass is None else mass, "friction.model": v["friction.model"],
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


# what an axis's and a prismatic joint's figures are in, and a revolute or continuous one's
LINEAR = {"velocity": "m/s", "force": "N", "stiffness": "N/m", "damping": "N s/m",
          "mass": "kg", "displacement": "um"}
ROTARY = {"velocity": "rad/s", "force": "N m", "stiffness": "N m/rad",
          "damping": "N m s/rad", "mass": "kg m^2", "displacement": "urad"}


def joint_units(description: str | None, joints) -> dict[str, dict]:
    """Return each joint's units: by its type in the URDF ``description``; an axis's: LINEAR."""
    types = {} if description is None else {j.name: j.type for j in RigidBody(description).joints}
    return {joint: ROTARY if types.get(joint, "prismatic") != "prismatic" else LINEAR
            for joint in joints}


@dataclass
class Cost:
    experiment: str
    sim_seconds: float
    wall_seconds: float
    samples: int


def report(result: ID.Identification, true: dict | None, costs: list[Cost], source: str,
           units: dict = LINEAR) -> str:
    """identification.md: identified against true, the model ranking, the fits, the cost.

    ``units``: LINEAR, or ROTARY for a revolute joint's (joint_units).
    """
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
        f"{max(abs(p.velocity) for p in result.plateaus):.3g} {units['velocity']}.",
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
        lines.append(f"- breakaway on the ramp at u = {pre.breakaway:.4g} {units['force']}")
        if pre.sigma0 is None:
            lines.append("- no pre-sliding motion beyond the noise: a static friction model")
        else:
            lines.append(f"- pre-sliding stiffness sigma0 = {pre.sigma0:.5g} ± "
                         f"{pre.sigma0_half_width:.2g} {units['stiffness']} (ramp up to 0.7 of "
                         "the rest level)")
        if ring is not None:
            lines.append(
                f"- bristle ring over {ring.steps} small steps: omega_n = {ring.omega:.4g} "
                f"rad/s (m omega_n^2 = {result.mass * ring.omega**2:.4g} "
                f"{units['stiffness']}), zeta = "
                f"{ring.zeta:.3f}, so sigma1 + sigma2 = 2 m zeta omega_n = "
                f"{2 * result.mass * ring.decay_rate:.4g} {units['damping']}"
            )
    lines.append(f"- mass {'given' if result.mass_given else 'from the pulses and coasting'}: "
                 f"{result.mass:.6g} {units['mass']}")
    if costs:       # a robot's joints share the experiments: under the last joint's section
        lines += ["", "## What the experiments cost", "",
                  "| experiment | sim s | wall s | samples |", "|---|---|---|---|"]
        lines += [f"| {c.experiment} | {c.sim_seconds:.1f} | {c.wall_seconds:.1f} | {c.samples} |"
                  for c in costs]
    return "\n".join(lines) + "\n"


def figures(directory: Path, result: ID.Identification, dynamic: ID.Signals | None,
            true: dict | None, units: dict = LINEAR) -> list[Path]:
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
    ax.set(xscale="log", xlabel=f"|x'| [{units['velocity']}]", ylabel=f"|F| [{units['force']}]",
           title="Friction-velocity map")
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
    left.set(xlabel=f"displacement [{units['displacement']}]", ylabel=f"u [{units['force']}]",
             title="Pre-sliding on the ramp")
    left.legend(fontsize=8)
    if ring is not None:
        tau = 1e3 * np.arange(ring.window + 1) * dynamic.period
        right.plot(tau, 1e6 * ring.responses.T, color="0.8", lw=0.5)
        right.plot(tau, 1e6 * ring.responses.mean(axis=0), "o", ms=3, label="mean of the steps")
        right.plot(tau, 1e6 * ring.fitted, "-", label=f"fit: zeta {ring.zeta:.2f}")
        right.set(xlabel="t after the step [ms]",
                  ylabel=f"x / u [{units['displacement']}/{units['force']}]", title="Bristle ring")
        right.legend(fontsize=8)
    fig.tight_layout()
    written.append(directory / "presliding.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)
    return written

