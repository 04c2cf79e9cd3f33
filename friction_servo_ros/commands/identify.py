# SPDX-License-Identifier: Apache-2.0
"""``identify``: identify an axis's friction, the way it is done on a real axis.

    identify [--params-file PLANT.yaml] [--output DIR] [--mass KG] [--loop-mass KG ...]
             [--composed | --offline]
    identify --bags STATIC_BAG [DYNAMIC_BAG] [--output DIR] [--mass KG] [--joint NAME]
             [--command-joints J1 J2 ...]
    identify ... --joints [J1 J2 ...]

The first form runs the two experiments through the ROS nodes, in lockstep, each recorded to
MCAP like any experiment: constant-velocity plateaus under a stiff PID loop (DIR/static/), then
the plant under force_source_node (DIR/dynamic/: a ramp, pulses and small steps, scaled by
the static map's rest level). The static experiment's PID loop is tuned for an axis of
--loop-mass kg (default 1; a rough figure, as a datasheet's, will do: the fits identify the
mass), one for every joint or one per joint of --joints. The plant is the one PLANT.yaml
describes (default: the package's default plant). --composed runs the nodes of each
experiment in one process (servo_loop --record), which is faster; --offline runs the same
experiments through the core.
The second form fits bags already recorded, of any axis that publishes sensor_msgs/JointState
and an effort command: a JointState's effort, or a ros2_control group effort controller's
std_msgs/Float64MultiArray (in --command-joints order); which bag is which is found from the
data. Without a dynamic bag the mass must be given. --joints identifies each joint of a robot:
through the nodes every joint of the group runs each experiment at once (one many-joint
joint_states, one group command), offline each joint runs alone, and from bags each joint is
fitted from the robot's recordings; without names, every joint of the plant's ``joints`` (of the
bags' first joint_states).

Writes DIR/identified.yaml (a --params-file in the plant's own names, for plant_node or the
model-based laws of controller_node; a robot's in the <joint>.<name> scheme), DIR/identification.md
(identified against true where the truth is known, the ranking of the section-2.2 models, the
cost; a section per joint) and DIR/figures/ (DIR/figures/<joint>/).
"""
from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time

from .. import arm
from .. import identify as I
from ..core import identification as ID
from ..recording.analysis import PARAMS_COPY
from ..recording.bag import BagError
from ..recording.signals import joint_signals
from ..resources import config_file


def through_nodes(plant: dict, output: Path, mass: float | None, composed: bool = False,
                  **sweep):
    """Both experiments through the nodes; ({joint: (identification, dynamic signals)}, costs).

    A group's joints (``joints`` of ``plant``) run each experiment at once; a single axis's
    result is under its joint_name; an arm's force experiment is a run per joint
    (I.identify_experiments). ``composed``: the nodes of each experiment in one process,
    recording there. ``sweep``: the static sweep's loop_mass, velocities and travel.
    """
    from .experiment import run_experiment
    joints = I.P.joint_names(plant) if plant.get("joints") else None
    costs = []

    def experiment(name, values, duration, **options):
        params = I.P.write_params_file(
            output / f"{name}.yaml",
            values,
            f"The {name} identification experiment, written by identify.",
        )
        started = time.monotonic()
        bag = run_experiment(params, duration, output / name, log=lambda _: None, progress=True,
                             composed=composed, **options)
        signals = joint_signals(bag, list(I.P.joint_names(values["plant"])) if joints else None)
        samples = sum(s.t.size for s in signals.values())
        costs.append(I.Cost(name, duration, time.monotonic() - started, samples))
        return signals
    return I.identify_experiments(plant, experiment, mass, **sweep), costs


def offline(plant: dict, mass: float | None, **sweep):
    """Both experiments through the core; ({joint: (identification, dynamic)}, costs).

    A group's joints run one at a time, each alone; an arm's as through the nodes.
    """
    started = time.monotonic()
    if arm.described(plant):
        found = I.identify_arm_offline(plant, **sweep)
        runs = [(dynamic, dynamic) for _, dynamic in found.values()]
    else:
        joints = I.P.joint_names(plant) if plant.get("joints") else [None]
        found, runs = {}, []
        loop_mass = sweep.pop("loop_mass", None)
        for joint in joints:
            axis = plant if joint is None else I.joint_plant(plant, joint)
            result, (static, dynamic) = I.identify_offline(
                axis, mass, loop_mass[joint] if isinstance(loop_mass, dict) else loop_mass,
                **sweep)
            found[joint] = (result, dynamic)
            runs.append((static, dynamic))
    samples = sum(s.t.size for run in runs for s in run)
    sim = sum(s.t[-1] for run in runs for s in run)
    costs = [I.Cost("static and dynamic, offline core (wall: with the fits)", sim,
                    time.monotonic() - started, samples)]
    return found, costs


def from_bags(bags, mass: float | None, joints: list | None, command_joints=None):
    """Fit each of ``joints`` (None: the first joint) from the bags; {joint: (result, dynamic)}.

    Each joint's static experiment is the bag with its plateaus in both directions, its
    dynamic one another bag that holds it. A bag with a /robot_description is an arm's: its
    commands lose the arm's rigid-body torque first (ID.without_rigid_body).
    """
    signals = [bag_signals(bag, joints, command_joints) for bag in bags]
    found = {}
    for joint in joints or list(signals[0]):
        holding = [(bag, s[joint]) for bag, s in zip(bags, signals) if joint in s]
        if not holding:
            raise BagError(f"no bag of {', '.join(map(str, bags))} holds joint {joint!r}")
        found[joint] = fit_bags(*zip(*holding), mass)
    return found


def bag_signals(bag, joints: list | None, command_joints=None) -> dict:
    """{joint: signals} of those of ``joints`` the bag holds, as the fits take them."""
    if joints is not None:
        present = bag_joints([bag])
        joints = [joint for joint in joints if joint in present]
    signals = joint_signals(bag, joints or None, command_joints=command_joints)
    description = recorded_description(bag)
    if description is None:
        return signals
    from ..core.rigid_body import RigidBody
    plant = bag_plant([bag]) or {}
    return ID.without_rigid_body(signals, RigidBody(description, list(signals),
                                                    plant.get("gravity", I.P.STANDARD_GRAVITY)))


def recorded_description(bag) -> str | None:
    """Return the URDF a bag's /robot_description holds (an arm's recording), else None."""
    from ..recording.bag import read_messages
    for _, _, msg in read_messages(bag, topics=["/robot_description"]):
        return msg.data
    return None


def fit_bags(bags, signals, mass: float | None):
    """Which bag is the static experiment: the one with plateaus in both directions."""
    static_found = []
    for bag, s in zip(bags, signals):
        try:
            static_found.append((bag, s, ID.identify_static_map(s, mass)))
        except ValueError:
            continue
    if not static_found:
        raise ValueError(f"none of {', '.join(map(str, bags))} holds constant-velocity plateaus "
                         "in both directions (the static experiment)")
    bag, static, result = static_found[0]
    others = [s for b, s in zip(bags, signals) if b != bag]
    if not others:
        if mass is None:
            raise ValueError("with the static experiment alone the mass must be given (--mass)")
        return result, None
    return ID.add_dynamic(result, static, others[0]), others[0]


def loop_masses(masses, joints) -> float | dict | None:
    """Return --loop-mass as the experiments take it: None, one mass, or {joint: mass}.

    None leaves it to the experiment: 1 kg, an arm joint's own inertia.
    """
    if not masses:
        return None
    if any(not m > 0 for m in masses):
        raise ValueError(f"--loop-mass must be > 0 kg, got {masses}")
    if len(masses) == 1:
        return masses[0]
    if joints is None or len(masses) != len(joints):
        raise ValueError(f"--loop-mass takes one mass, or one per joint of --joints "
                         f"({len(joints or [])}), got {len(masses)}")
    return dict(zip(joints, masses))


def bag_plant(bags) -> dict | None:
    """Return the plant's values where the bags were recorded by ``experiment``.

    ``experiment`` keeps the run's parameter file beside the bag: the truth of a simulated axis.
    """
    for bag in bags:
        copy = Path(bag).parent / PARAMS_COPY
        if copy.is_file():
            return I.plant_values(copy)
    return None


def truths(plant: dict | None, joints) -> dict:
    """Return {joint: the plant's parameters of it} of a known plant, else {joint: None}."""
    if plant is None:
        return {joint: None for joint in joints}
    grouped = plant.get("joints")
    inertia = I.arm_inertia(plant) if arm.described(plant) else {}
    return {joint: I.truth(I.joint_plant(plant, joint) if grouped and joint in
                           I.P.joint_names(plant) else plant, inertia.get(joint))
            for joint in joints}


def bag_joints(bags) -> list[str]:
    """Return the joints of the first bag's first joint_states: a robot's every joint."""
    from ..recording.bag import read_messages
    for _, _, msg in read_messages(bags[0], topics=["/joint_states"]):
        return list(msg.name)
    raise BagError(f"{bags[0]} holds no /joint_states")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="identify", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--params-file", default=None,
                        help="the plant to identify (a name in config/ or a path; default: the "
                             "package's default plant)")
    parser.add_argument("--bags", nargs="+", default=None, help="fit these recorded bags instead")
    parser.add_argument("--output", default=None, help="directory (default: runs/identify-<time>)")
    parser.add_argument("--mass", type=float, default=None, help="the axis's mass, kg, if known")
    parser.add_argument("--loop-mass", type=float, nargs="+", default=None, metavar="KG",
                        help="the mass the static experiment's PID loop is tuned for (default "
                             "1 kg): one, or one per joint of --joints")
    parser.add_argument("--lowest", type=float, default=ID.STATIC_LOWEST, metavar="VELOCITY",
                        help="the static sweep's slowest plateau, m/s or rad/s (default "
                             f"{ID.STATIC_LOWEST:g}); it goes up to {ID.STATIC_HIGHEST:g}")
    parser.add_argument("--travel", type=float, default=ID.STATIC_TRAVEL, metavar="DISTANCE",
                        help="slid on each plateau at least, m or rad (default "
                             f"{ID.STATIC_TRAVEL:g}): a dozen of the axis's rest deflections "
                             "G / sigma0, so that the bristles settle")
    parser.add_argument("--composed", action="store_true",
                        help="the nodes of each experiment in one process (servo_loop)")
    parser.add_argument("--offline", action="store_true", help="run the experiments in the core")
    parser.add_argument("--joint", default=None, help="joint of the bags (default: the first)")
    parser.add_argument("--command-joints", nargs="+", default=None,
                        help="joint order of a std_msgs/Float64MultiArray command (a ros2_control "
                             "group effort controller's); not needed for one joint")
    parser.add_argument("--joints", nargs="*", default=None,
                        help="identify each of these joints of a robot (no names: every joint "
                             "of the plant's joints, or of the bags' joint_states)")
    args = parser.parse_args(argv)
    if args.mass is not None and not args.mass > 0:
        parser.error(f"--mass must be > 0, got {args.mass}")
    sweep_given = (args.lowest, args.travel) != (ID.STATIC_LOWEST, ID.STATIC_TRAVEL)
    if args.bags and (args.params_file or args.offline or args.composed or args.loop_mass
                      or sweep_given):
        parser.error("--bags fits recordings; --params-file, --loop-mass, --lowest, --travel, "
                     "--composed and --offline run experiments")
    if not 0 < args.lowest < ID.STATIC_HIGHEST:
        parser.error(f"--lowest must be > 0 and below {ID.STATIC_HIGHEST:g}, got {args.lowest}")
    if not args.travel >= 0:
        parser.error(f"--travel must be >= 0, got {args.travel}")
    if args.composed and args.offline:
        parser.error("--composed runs the nodes, --offline the core: one of them")
    group = args.joints is not None
    if group and args.joint:
        parser.error("--joint fits one joint, --joints several: one of them")
    if group and args.mass is not None:
        parser.error("--mass is one axis's: with --joints each joint's mass is identified")
    output = Path(args.output or Path("runs") / f"identify-{time.strftime('%Y%m%d-%H%M%S')}")
    if (output / I.IDENTIFIED).exists():
        parser.error(f"{output / I.IDENTIFIED} exists already")
    try:
        if args.bags:
            joints = (args.joints or bag_joints(args.bags)) if group \
                else ([args.joint] if args.joint else None)
            found = from_bags(args.bags, args.mass, joints, args.command_joints)
            costs: list = []
            plant, source = bag_plant(args.bags), ", ".join(map(str, args.bags))
            description = next(filter(None, map(recorded_description, args.bags)), None)
        else:
            params = config_file(args.params_file) if args.params_file else None
            if params is not None and not params.is_file():
                parser.error(f"no parameter file {args.params_file}")
            plant = I.plant_values(params)
            group = group or arm.described(plant)
            if group:
                if not plant.get("joints"):
                    parser.error("--joints identifies a robot's joints: the --params-file must "
                                 "give the plant's joints")
                chosen = args.joints or I.P.joint_names(plant)
                plant = (I.braked_joints if arm.described(plant) else I.joint_group)(plant, chosen)
            sweep = {"loop_mass": loop_masses(args.loop_mass,
                                              I.P.joint_names(plant) if group else None),
                     "velocities": ID.static_velocities(args.lowest), "travel": args.travel}
            output.mkdir(parents=True, exist_ok=True)
            found, costs = (offline(plant, args.mass, **sweep) if args.offline else
                            through_nodes(plant, output, args.mass, args.composed, **sweep))
            description = arm.description(plant) if arm.described(plant) else None
            source = str(params or "the default plant")
        true = truths(plant, found)
    except (ValueError, BagError, RuntimeError) as error:
        print(f"identify: {error}", file=sys.stderr)
        return 2
    output.mkdir(parents=True, exist_ok=True)
    results = {joint: result for joint, (result, _) in found.items()}
    identified = I.write_identified(output / I.IDENTIFIED,
                                    results if group else next(iter(results.values())), source)
    last = list(found)[-1]
    units = I.joint_units(description, results)
    sections = [I.report(result, true[joint], costs if joint == last else [],
                         f"{joint} of {source}" if group else source, units[joint])
                for joint, result in results.items()]
    (output / I.REPORT).write_text("\n".join(sections))
    for (joint, (result, dynamic)), section in zip(found.items(), sections):
        print(section.split("\n## ")[0])
        folder = output / "figures" / (joint if group else "")
        for path in I.figures(folder, result, dynamic, true[joint], units[joint]):
            print(f"figure: {path}")
    print(f"identified: {identified}")
    print(f"report: {output / I.REPORT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
