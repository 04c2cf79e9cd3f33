# SPDX-License-Identifier: Apache-2.0
"""``analyze``: metrics, parameter changes and the paper's figures from recorded bags.

    analyze BAG [BAG ...] [--json] [--figures DIR]

BAG is a bag directory (or its .mcap file). The table has the columns of ``study``, a row per
bag, or per joint of a joint group's bag; with several bags the figures overlay them (the six
PID gains, cases 1-4), a joint group's in a directory per joint.
"""
from __future__ import annotations

import argparse
import json
import sys
import warnings

from ..recording.analysis import joint_figures, load_runs
from ..recording.bag import BagCutShort, BagError, is_closed
from ..study import MODEL_BASED, format_table


def records(runs) -> list[dict]:
    """Return the study's record per run; k1 and Gamma as the controller declared them."""
    out = []
    for run in runs:
        declared = run.controller_parameters
        gamma = declared.get("gamma") or [float("nan")]
        adaptive = any(g > 0 for g in gamma)
        law = MODEL_BASED.get(declared.get("law"), "adaptive" if adaptive else "PID-type")
        regressors = (
            f"fixed {declared.get('friction.model')} model"
            if declared.get("law") in MODEL_BASED
            else declared.get("regressor", ", ".join(run.theta_labels[1:]) or "none")
        )
        out.append({"case": run.name, "law": law, "regressors": regressors,
                    "k1": float(declared.get("k1", float("nan"))),
                    "gamma": gamma[0] if len(gamma) == 1 else gamma, **run.metrics()})
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="analyze", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bags", nargs="+", help="bag directories or .mcap files")
    parser.add_argument(
        "--json", action="store_true", help="print JSON records instead of a table"
    )
    parser.add_argument("--figures", default=None, help="write PNG figures into this directory")
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings(record=True) as cut_short:
            warnings.simplefilter("always", BagCutShort)     # one line per bag, not per call site
            by_bag = {bag: load_runs(bag) for bag in args.bags}
        for w in cut_short:
            if issubclass(w.category, BagCutShort):
                print(f"analyze: {w.message}", file=sys.stderr)
            else:
                warnings.showwarning(w.message, w.category, w.filename, w.lineno)
        for bag, (run, *_) in by_bag.items():
            if not is_closed(bag):
                print(f"analyze: {bag} was not closed by its recorder (killed?); analysing the "
                      f"{run.t.size} cycles up to its last complete chunk", file=sys.stderr)
    except BagError as error:
        print(f"analyze: {error}", file=sys.stderr)
        return 2
    runs = [run for bag_runs in by_bag.values() for run in bag_runs]
    table = records(runs)
    print(json.dumps(table, indent=1) if args.json else format_table(table))
    for bag_runs in by_bag.values():
        for t_ns, node, name, value in bag_runs[0].parameter_changes:
            print(f"{bag_runs[0].name}: {node} set {name} = {value} at wall time "
                  f"{t_ns / 1e9:.3f} s",
                  file=sys.stderr if args.json else sys.stdout)
    if args.figures:
        for path in joint_figures(runs, args.figures):
            print(f"figure: {path}", file=sys.stderr if args.json else sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
