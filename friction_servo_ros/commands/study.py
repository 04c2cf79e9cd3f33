# SPDX-License-Identifier: Apache-2.0
"""``study``: the simulation study of section 4, as one table or as JSON records.

    study --offline            every case through the ROS-free core, printed as a table
    study --offline --json     the same as a JSON list of records
    study [--output DIR]       every case through the ROS nodes, one recorded bag per run, and
                               DIR/report.md: both tables and the paper's figures
    study --study comparison.yaml [--offline]
                               identify-and-compensate against adapt: the model-based laws with
                               the identified axis and the paper's laws, on the nominal plant,
                               the plant changed after identification, and a disturbed one
    study --region [--delay D ...] [--grid NX NV] [--output DIR]
                               the region of attraction of every law (friction_servo_ros/
                               region.py) at 1 kHz and 500 Hz, engaged or not, with each
                               adaptation step, at each loop delay D (s; default 0), and the
                               largest delay each survives from section 4's start:
                               DIR/region.md, DIR/figures/region.png, DIR/figures/delay.png
    study --study arm.yaml [--offline] [--composed]
                               a robot arm's study (arm_study.py): each case and condition
                               through the nodes, recorded, with the core's table beside it
                               (DIR/arm.md), or the core alone

A study that names an identified model (``identified: identify``) first identifies its nominal
plant: through the nodes (DIR/identify/, as ``identify`` does) or, with --offline, in the core.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
import time

import numpy as np

from ..arm_study import is_arm_study
from ..recording.bag import BagError
from ..study import (
    format_table,
    identified_source,
    load_identified,
    load_study,
    nominal_plant,
    run_offline,
)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="study", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--offline", action="store_true",
                        help="run the cases through the offline core (no ROS nodes)")
    parser.add_argument(
        "--json", action="store_true", help="print JSON records instead of a table"
    )
    parser.add_argument(
        "--study", default=None, help="study definition (default: config/study.yaml)"
    )
    parser.add_argument(
        "--cases", nargs="+", default=None, help="run only these cases (pid, case1, ...)"
    )
    parser.add_argument("--duration", type=float, default=None, help="override the run length, s")
    parser.add_argument(
        "--rate", type=float, default=None, help="override every case's control rate, Hz"
    )
    parser.add_argument("--output", default=None,
                        help="directory of the ROS study (default: runs/study-<time>)")
    parser.add_argument("--composed", action="store_true",
                        help="run each case's nodes in one process (servo_loop), faster")
    parser.add_argument("--region", action="store_true",
                        help="measure the region of attraction of every law instead (offline)")
    parser.add_argument("--grid", type=int, nargs=2, default=None, metavar=("NX", "NV"),
                        help="with --region: points along the position and velocity errors "
                        "(default 11 9)")
    parser.add_argument("--delay", type=float, nargs="+", default=None, metavar="D",
                        help="with --region: the loop delays (the plant's command_delay, s) to "
                        "measure the region at (default 0)")
    args = parser.parse_args(argv)
    if args.region:
        return region_study(args)
    try:
        robot = args.study is not None and is_arm_study(args.study)
    except (OSError, ValueError) as error:
        print(f"study: {error}", file=sys.stderr)
        return 2
    if robot:
        return arm_study(args)
    try:
        duration, cases = load_study(args.study)
        if args.cases:
            unknown = set(args.cases) - {c.case for c in cases}
            if unknown:
                parser.error(f"unknown cases {sorted(unknown)}; the study has "
                             f"{', '.join(c.case for c in cases)}")
            cases = [c for c in cases if c.case in args.cases]
        duration = args.duration or duration
        output = Path(args.output or Path("runs") / f"study-{time.strftime('%Y%m%d-%H%M%S')}")
        identified = identification(args.study, cases, None if args.offline else output)
        offline = [record for case in cases
                   for record in run_offline(case, duration, args.rate, identified)]
        if not args.offline:
            ros = run_through_nodes(cases, duration, output, args.composed, identified)
            write_report(output, ros, offline, args.composed, identified)
            print(f"report: {output / 'report.md'}", file=sys.stderr)
    except (ValueError, FileNotFoundError, RuntimeError, BagError) as error:
        print(f"study: {error}", file=sys.stderr)
        return 2
    records = offline if args.offline else ros
    print(json.dumps(records, indent=1) if args.json else format_table(records))
    return 0


def arm_study(args) -> int:
    """Run a robot's study (``study --study arm.yaml``): the table, DIR/arm.md.

    Through the nodes, each case and condition a recorded experiment in DIR/<case>-<condition>/,
    with the offline core's table beside it; with --offline, the core alone.
    """
    from .. import arm_study as study
    from ..core.rigid_body import RobotDescriptionError
    from .progress import Progress
    output = Path(args.output or Path("runs") / f"arm-{time.strftime('%Y%m%d-%H%M%S')}")
    try:
        definition = study.load_arm_study(args.study)
        cases = [c for c in definition.cases if not args.cases or c.case in args.cases]
        if args.cases and len(cases) != len(set(args.cases)):
            raise ValueError(f"unknown cases; the study has "
                             f"{', '.join(c.case for c in definition.cases)}")
        runs = [(case, condition) for case in cases for condition in definition.conditions(case)]
        bar = Progress(len(runs), interval=0.0)
        records, ros = [], []
        for i, (case, condition) in enumerate(runs):
            bar.update(i, f"{case.case} {condition}")
            records.append(study.run_case(definition, case, condition, args.duration)[0])
            if not args.offline:
                ros.append(arm_case_through_nodes(definition, case, condition, output,
                                                  args.duration or definition.duration,
                                                  args.composed))
        bar.update(len(runs), "done", final=True)
    except (ValueError, FileNotFoundError, RobotDescriptionError, RuntimeError) as error:
        print(f"study: {error}", file=sys.stderr)
        return 2
    shown = records if args.offline else ros
    figure = study.figure(shown, output / "figures" / "arm.png")
    where = ("the offline core" if args.offline else
             "the nodes in lockstep" + (", each run in one process" if args.composed else ""))
    lines = [f"# The study on {definition.robot.name}", "",
             f"Reproduce: `study --study {args.study}"
             + (" --offline" if args.offline else " --composed" if args.composed else "") + "`",
             "", f"Through {where}:", "", study.format_table(shown, markdown=True), "",
             f"![every joint's last-second RMS e](figures/{figure.name})", ""]
    if not args.offline:
        lines += ["The offline core, same cases:", "",
                  study.format_table(records, markdown=True), ""]
    (output / "arm.md").write_text("\n".join(lines))
    (output / "records.json").write_text(json.dumps(shown, indent=1))
    print(json.dumps(shown, indent=1) if args.json else study.format_table(shown))
    print(f"report: {output / 'arm.md'}", file=sys.stderr)
    return 0    # a faulted case is a result of the study, marked in its table


def arm_case_through_nodes(definition, case, condition: str, output: Path, duration: float,
                           composed: bool = False) -> dict:
    """Run one case of a robot's study as a recorded experiment; its record, from the bag."""
    from .. import arm_study as study
    from .. import parameters as P
    from .experiment import run_experiment
    name = f"{case.case}-{condition}"
    values = definition.values(case, condition)
    (output / name).mkdir(parents=True, exist_ok=True)
    params = P.write_params_file(output / name / "params-in.yaml", values,
                                 f"{definition.robot.name} with the study's changes: {name}")
    bag = run_experiment(params, duration, output / name, log=lambda _: None, composed=composed)
    return study.bag_record(case, condition, values["controller"]["dynamics"], bag)


def region_study(args) -> int:
    """Run ``study --region``: the table on stdout (JSON records with --json), and region.md.

    DIR/region.md holds the table and the figure.
    """
    from .. import region
    from .progress import Progress
    output = Path(args.output or Path("runs") / f"region-{time.strftime('%Y%m%d-%H%M%S')}")
    rates = (args.rate,) if args.rate else region.RATES
    delays = tuple(args.delay or (0.0,))
    try:
        if not all(np.isfinite(d) and d >= 0 for d in delays):
            raise ValueError(f"--delay needs delays >= 0, got {list(delays)}")
        laws = tuple(args.cases or region.LAWS)
        margin_settings = len(region.settings(laws, rates))
        bar = Progress(len(region.settings(laws, rates, delays)) + margin_settings, interval=0.0)
        grid = {}
        if args.grid:
            if min(args.grid) < 1:
                raise ValueError(f"--grid needs at least one point each way, got {args.grid}")
            grid = {"position_errors": np.linspace(0.0, region.POSITION_ERRORS[-1], args.grid[0]),
                    "velocity_errors": np.linspace(0.0, region.VELOCITY_ERRORS[-1], args.grid[1])}
        duration = args.duration or region.DURATION
        records = region.region(laws, rates, duration,
                                progress=lambda i, n, what: bar.update(i, f"{i}/{n} {what}"),
                                delays=delays, **grid)
        margins = region.delay_margins(
            laws, rates, duration,
            progress=lambda i, n, what: bar.update(len(records) + i, f"{i}/{n} {what}"))
        bar.update(len(records) + len(margins), "done", final=True)
    except (ValueError, FileNotFoundError) as error:
        print(f"study: {error}", file=sys.stderr)
        return 2
    figure = region.figure(records, output / "figures" / "region.png")
    margin_figure = region.margin_figure(margins, output / "figures" / "delay.png")
    (output / "region.md").write_text("\n".join([
        "# The region of attraction of the sampled laws", "",
        region.method(), "",
        "Reproduce: `study --region" + (f" --rate {args.rate:g}" if args.rate else "")
        + (f" --cases {' '.join(laws)}" if args.cases else "")
        + (f" --delay {' '.join(f'{d:g}' for d in delays)}" if args.delay else "")
        + (f" --grid {args.grid[0]} {args.grid[1]}" if args.grid else "") + "`.", "",
        region.format_table(records, markdown=True), "",
        f"![region of attraction](figures/{figure.name})", "",
        "## The delay margin", "",
        " ".join(region.__doc__.split("\n\n")[2].split()), "",
        region.format_margins(margins, markdown=True), "",
        f"![delay margin](figures/{margin_figure.name})", ""]))
    print(f"report: {output / 'region.md'}", file=sys.stderr)
    print(json.dumps({"region": records, "delay_margin": margins}, indent=1) if args.json
          else region.format_table(records) + "\n\n" + region.format_margins(margins))
    return 0


def identification(study, cases, output: Path | None) -> dict | None:
    """Return the identified axis the study's model-based cases use (None if none does).

    It comes from its file, or is identified now, through the nodes into output/identify/ (in
    the core without ``output``).
    """
    if not any(case.model for case in cases):
        return None
    source = identified_source(study)
    if source is None:
        raise ValueError("the study's model-based cases need an identified model: give the "
                         "study an 'identified' key (identify, or an identified.yaml)")
    if source != "identify":
        return load_identified(source)
    from .. import identify as I
    plant = nominal_plant(cases)
    if output is None:
        return I.identify_offline(plant)[0].parameters()
    from .identify import through_nodes
    folder = output / "identify"
    folder.mkdir(parents=True, exist_ok=True)
    found, costs = through_nodes(plant, folder, None)
    (result, _), = found.values()       # the nominal plant is one axis
    I.write_identified(folder / I.IDENTIFIED, result, "the study's nominal plant")
    (folder / I.REPORT).write_text(I.report(result, I.truth(plant), costs,
                                            "the study's nominal plant"))
    return result.parameters()


def run_through_nodes(cases, duration: float, output: Path, composed: bool = False,
                      identified: dict | None = None) -> list[dict]:
    """Each run as a recorded experiment, with a progress bar on stderr; their records."""
    from .. import parameters as P
    from ..recording.analysis import load_runs
    from .analyze import records
    from .experiment import run_experiment
    from .progress import Progress
    runs = [(case, k1) for case in cases for k1 in case.runs()]
    results = []
    bar = Progress(len(runs), interval=0.0)       # a plain line per run off a terminal
    for i, (case, k1) in enumerate(runs):
        name = case.name + (f"-k1-{k1:g}" if k1 else "")
        bar.update(i, f"{i}/{len(runs)} {name}")
        values = case.node_parameters(identified)
        if k1:
            # in the file, not as -p: next to a /** section in the file, rcl lets the file's
            # controller section win over a plain -p rule (doc/arm.md)
            values["controller"]["k1"] = float(k1)
        (output / name).mkdir(parents=True, exist_ok=True)
        params = P.write_params_file(output / name / "params-in.yaml", values,
                                     f"{case.params_file} with the study's changes: {name}")
        bag = run_experiment(params, duration, output / name, log=lambda _: None,
                             composed=composed)
        results += [(case, run, records([run])[0]) for run in load_runs(bag)]
    bar.update(len(runs), f"{len(runs)}/{len(runs)} done", final=True)
    for case, run, record in results:
        record["case"] = case.case + (f"/{run.joint}" if run.joint else "")
        if case.plant:
            record["plant"] = case.plant
    write_figures(output, results)
    return [record for _, _, record in results]


# The section-4 study's figures, by the paper's groups; a study over plants overlays every law
# on each plant.
FIGURE_GROUPS = {"pid": ("pid",), "cases": ("case1", "case2", "case3", "case4"), "nn": ("nn",)}


def figure_groups(results) -> dict[str, list]:
    plants = sorted({case.plant for case, _, _ in results if case.plant})
    if plants:
        return {p: [run for case, run, _ in results if case.plant == p] for p in plants}
    return {group: [run for case, run, _ in results if case.case in members]
            for group, members in FIGURE_GROUPS.items()}


def write_figures(output: Path, results) -> None:
    from ..recording.analysis import figures
    for group, runs in figure_groups(results).items():
        if runs:
            figures(runs, output / "figures" / group)


def write_report(output: Path, ros: list[dict], offline: list[dict], composed: bool = False,
                 identified: dict | None = None) -> None:
    where = "in one process (servo_loop)" if composed else "as four processes"
    over_plants = bool(ros) and "plant" in ros[0]
    title = ("A comparison of laws over plants" if over_plants else "The section-4 study") + \
        " through the ROS nodes"
    lines = [f"# {title}", "",
             f"Each run: the plant, trajectory, controller and recorder nodes {where} in sim-time "
             "lockstep, recorded to its own bag directory beside this report.", ""]
    if identified is not None:
        shown = ", ".join(f"{k} {v:.5g}" if isinstance(v, float) else f"{k} {v}"
                          for k, v in identified.items())
        lines += [
            "The model-based laws compensate with the identified axis: "
            + shown
            + (" (identify/identification.md)." if (output / "identify").is_dir() else "."),
            "",
        ]
    lines += ["## Through the nodes", "", format_table(ros, markdown=True), "",
              "## The offline core, same cases", "", format_table(offline, markdown=True), ""]
    for folder in sorted((output / "figures").glob("*")) if (output / "figures").is_dir() else ():
        group = folder.name
        if folder.is_dir():
            lines += [f"## Figures: {group}", ""]
            lines += [
                f"![{png.stem}](figures/{group}/{png.name})"
                for png in sorted(folder.glob("*.png"))
            ]
            lines.append("")
    (output / "report.md").write_text("\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
