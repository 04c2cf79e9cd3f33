# SPDX-License-Identifier: Apache-2.0
"""``identify``: identify an axis's friction, the way it is done on a real axis.

    identify [--params-file PLANT.yaml] [--output DIR] [--mass KG] [--composed | --offline]
    identify --bags STATIC_BAG [DYNAMIC_BAG] [--output DIR] [--mass KG] [--joint NAME]
             [--command-joints J1 J2 ...]

The first form runs the two experiments through the ROS nodes, in lockstep, each recorded to
MCAP like any experiment: constant-velocity plateaus under a stiff PID loop (DIR/static/), then
the plant under force_source_node (DIR/dynamic/: a ramp, pulses and small steps, scaled by
the static map's rest level). The plant is the one PLANT.yaml describes (default: the
package's default plant). --composed runs the nodes of each experiment in one process
(servo_loop --record), which is faster; --offline runs the same experiments through the core.
The second form fits bags already recorded, of any axis that publishes sensor_msgs/JointState
and an effort command: a JointState's effort, or a ros2_control group effort controller's
std_msgs/Float64MultiArray (in --command-joints order); which bag is which is found from the
data. Without a dynamic bag the mass must be given.

Writes DIR/identified.yaml (a --params-file in the plant's own names, for plant_node or the
model-based laws of controller_node), DIR/identification.md (identified against true where the
truth is known, the ranking of the section-2.2 models, the cost) and DIR/figures/.
"""
from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time

from .. import identify as I
from ..core import identification as ID
from ..recording.analysis import PARAMS_COPY
from ..recording.bag import BagError
from ..recording.signals import load_signals
from ..resources import config_file


def through_nodes(plant: dict, output: Path, mass: float | None, composed: bool = False):
    """Both experiments through the nodes; (identification, dynamic signals, costs).

    ``composed``: the nodes of each experiment in one process, recording there.
    """
    from .experiment import run_experiment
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
        signals = load_signals(bag)
        costs.append(I.Cost(name, duration, time.monotonic() - started, signals.t.size))
        return signals
    static = experiment("static", *I.static_experiment(plant))
    result = ID.identify_static_map(static, mass)
    values, duration = I.dynamic_experiment(plant, I.rest_level(result.static))
    dynamic = experiment("dynamic", values, duration, force_source=True)
    return ID.add_dynamic(result, static, dynamic), dynamic, costs


def offline(plant: dict, mass: float | None):
    started = time.monotonic()
    result, (static, dynamic) = I.identify_offline(plant, mass)
    wall = time.monotonic() - started
    sim = static.t[-1] + dynamic.t[-1]
    costs = [I.Cost("static and dynamic, offline core (wall: with the fits)", sim, wall,
                    static.t.size + dynamic.t.size)]
    return result, dynamic, costs


def from_bags(bags, mass: float | None, joint: str | None, command_joints=None):
    """Which bag is the static experiment: the one with plateaus in both directions."""
    signals = [load_signals(bag, joint, command_joints=command_joints) for bag in bags]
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
        return result, None, []
    return ID.add_dynamic(result, static, others[0]), others[0], []


def bag_truth(bags) -> dict | None:
    """Return the plant's parameters where the bags were recorded by ``experiment``.

    ``experiment`` keeps the run's parameter file beside the bag: the truth of a simulated axis.
    """
    for bag in bags:
        copy = Path(bag).parent / PARAMS_COPY
        if copy.is_file():
            return I.truth(I.plant_values(copy))
    return None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="identify", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--params-file", default=None,
                        help="the plant to identify (a name in config/ or a path; default: the "
                             "package's default plant)")
    parser.add_argument("--bags", nargs="+", default=None, help="fit these recorded bags instead")
    parser.add_argument("--output", default=None, help="directory (default: runs/identify-<time>)")
    parser.add_argument("--mass", type=float, default=None, help="the axis's mass, kg, if known")
    parser.add_argument("--composed", action="store_true",
                        help="the nodes of each experiment in one process (servo_loop)")
    parser.add_argument("--offline", action="store_true", help="run the experiments in the core")
    parser.add_argument("--joint", default=None, help="joint of the bags (default: the first)")
    parser.add_argument("--command-joints", nargs="+", default=None,
                        help="joint order of a std_msgs/Float64MultiArray command (a ros2_control "
                             "group effort controller's); not needed for one joint")
    args = parser.parse_args(argv)
    if args.mass is not None and not args.mass > 0:
        parser.error(f"--mass must be > 0, got {args.mass}")
    if args.bags and (args.params_file or args.offline or args.composed):
        parser.error("--bags fits recordings; --params-file, --composed and --offline run "
                     "experiments")
    if args.composed and args.offline:
        parser.error("--composed runs the nodes, --offline the core: one of them")
    output = Path(args.output or Path("runs") / f"identify-{time.strftime('%Y%m%d-%H%M%S')}")
    if (output / I.IDENTIFIED).exists():
        parser.error(f"{output / I.IDENTIFIED} exists already")
    output.mkdir(parents=True, exist_ok=True)
    try:
        if args.bags:
            result, dynamic, costs = from_bags(args.bags, args.mass, args.joint,
                                               args.command_joints)
            true, source = bag_truth(args.bags), ", ".join(map(str, args.bags))
        else:
            params = config_file(args.params_file) if args.params_file else None
            if params is not None and not params.is_file():
                parser.error(f"no parameter file {args.params_file}")
            plant = I.plant_values(params)
            run = offline if args.offline else (
                lambda p, m: through_nodes(p, output, m, args.composed))
            result, dynamic, costs = run(plant, args.mass)
            true, source = I.truth(plant), str(params or "the default plant")
    except (ValueError, BagError, RuntimeError) as error:
        print(f"identify: {error}", file=sys.stderr)
        return 2
    identified = I.write_identified(output / I.IDENTIFIED, result, source)
    text = I.report(result, true, costs, source)
    (output / I.REPORT).write_text(text)
    print(text.split("\n## ")[0])
    for path in I.figures(output / "figures", result, dynamic, true):
        print(f"figure: {path}")
    print(f"identified: {identified}")
    print(f"report: {output / I.REPORT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
