"""``study``: the simulation study of section 4, as one table or as JSON records.

    study --offline            every case through the ROS-free core, printed as a table
    study --offline --json     the same as a JSON list of records
    study [--output DIR]       every case through the ROS nodes, one recorded bag per run, and
                               DIR/report.md: both tables and the paper's figures
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from ..study import format_table, load_study, run_offline


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="study", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--offline", action="store_true",
                        help="run the cases through the offline core (no ROS nodes)")
    parser.add_argument("--json", action="store_true", help="print JSON records instead of a table")
    parser.add_argument("--study", default=None, help="study definition (default: config/study.yaml)")
    parser.add_argument("--cases", nargs="+", default=None, help="run only these cases (pid, case1, ...)")
    parser.add_argument("--duration", type=float, default=None, help="override the run length, s")
    parser.add_argument("--rate", type=float, default=None, help="override every case's control rate, Hz")
    parser.add_argument("--output", default=None,
                        help="directory of the ROS study (default: runs/study-<time>)")
    parser.add_argument("--composed", action="store_true",
                        help="run each case's nodes in one process (servo_loop), faster")
    args = parser.parse_args(argv)
    try:
        duration, cases = load_study(args.study)
        if args.cases:
            unknown = set(args.cases) - {c.case for c in cases}
            if unknown:
                parser.error(f"unknown cases {sorted(unknown)}; the study has "
                             f"{', '.join(c.case for c in cases)}")
            cases = [c for c in cases if c.case in args.cases]
        duration = args.duration or duration
        offline = [record for case in cases for record in run_offline(case, duration, args.rate)]
        if not args.offline:
            output = Path(args.output or Path("runs") / f"study-{time.strftime('%Y%m%d-%H%M%S')}")
            ros = run_through_nodes(cases, duration, output, args.composed)
            write_report(output, ros, offline, args.composed)
            print(f"report: {output / 'report.md'}", file=sys.stderr)
    except (ValueError, FileNotFoundError, RuntimeError) as error:
        print(f"study: {error}", file=sys.stderr)
        return 2
    records = offline if args.offline else ros
    print(json.dumps(records, indent=1) if args.json else format_table(records))
    return 0


def run_through_nodes(cases, duration: float, output: Path, composed: bool = False) -> list[dict]:
    """Each run as a recorded experiment, with a progress bar on stderr; their records."""
    from ..recording.analysis import load_run
    from .analyze import records
    from .experiment import run_experiment
    from .progress import Progress
    runs = [(case, k1) for case in cases for k1 in case.runs()]
    results = []
    bar = Progress(len(runs), interval=0.0)       # a plain line per run off a terminal
    for i, (case, k1) in enumerate(runs):
        name = f"{case.case}" + (f"-k1-{k1:g}" if k1 else "")
        bar.update(i, f"{i}/{len(runs)} {name}")
        extra = ("-p", f"k1:={float(k1)}") if k1 else ()
        bag = run_experiment(Path(case.params_file), duration, output / name, log=lambda _: None,
                             controller_args=extra, composed=composed)
        run = load_run(bag)
        results.append((case.case, run, records([run])[0]))
    bar.update(len(runs), f"{len(runs)}/{len(runs)} done", final=True)
    for case, _, record in results:
        record["case"] = case
    write_figures(output, results)
    return [record for _, _, record in results]


FIGURE_GROUPS = {"pid": ("pid",), "cases": ("case1", "case2", "case3", "case4"), "nn": ("nn",)}


def write_figures(output: Path, results) -> None:
    from ..recording.analysis import figures
    for group, members in FIGURE_GROUPS.items():
        chosen = [run for case, run, _ in results if case in members]
        if chosen:
            figures(chosen, output / "figures" / group)


def write_report(output: Path, ros: list[dict], offline: list[dict], composed: bool = False) -> None:
    where = "in one process (servo_loop)" if composed else "as four processes"
    lines = ["# The section-4 study through the ROS nodes", "",
             f"Each run: the plant, trajectory, controller and recorder nodes {where} in sim-time "
             "lockstep, recorded to its own bag directory beside this report.", "",
             "## Through the nodes", "", format_table(ros, markdown=True), "",
             "## The offline core, same cases", "", format_table(offline, markdown=True), ""]
    for group in FIGURE_GROUPS:
        folder = output / "figures" / group
        if folder.is_dir():
            lines += [f"## Figures: {group}", ""]
            lines += [f"![{png.stem}](figures/{group}/{png.name})" for png in sorted(folder.glob("*.png"))]
            lines.append("")
    (output / "report.md").write_text("\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
