"""``study``: the simulation study of section 4, as one table or as JSON records.

    study --offline            every case through the ROS-free core, printed as a table
    study --offline --json     the same as a JSON list of records
"""
from __future__ import annotations

import argparse
import json
import sys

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
    args = parser.parse_args(argv)
    if not args.offline:
        parser.error("only --offline is available: the study through the ROS nodes is not built yet")
    try:
        duration, cases = load_study(args.study)
        if args.cases:
            unknown = set(args.cases) - {c.case for c in cases}
            if unknown:
                parser.error(f"unknown cases {sorted(unknown)}; the study has "
                             f"{', '.join(c.case for c in cases)}")
            cases = [c for c in cases if c.case in args.cases]
        records = [record for case in cases
                   for record in run_offline(case, args.duration or duration, args.rate)]
    except (ValueError, FileNotFoundError) as error:
        print(f"study: {error}", file=sys.stderr)
        return 2
    print(json.dumps(records, indent=1) if args.json else format_table(records))
    return 0


if __name__ == "__main__":
    sys.exit(main())
