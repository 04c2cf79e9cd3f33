# SPDX-License-Identifier: Apache-2.0
"""Benchmark: the section-4 study through the core against the scipy oracle, and a 100-point sweep.

    .venv/bin/python test/benchmark_core.py        (or: make bench)

Prints wall times and their ratios, measured in the same run (this machine is noisy: the ratios
are the figures to compare). Targets: the core at least 10x faster than the oracle for the
whole study at equal accuracy; a 100-point case-3 sweep in no more time than one oracle run.
"""
from pathlib import Path
import sys
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import benchmark_record  # noqa: E402

from friction_servo_ros import parameters as P  # noqa: E402
from friction_servo_ros.core.closed_loop import simulate  # noqa: E402
from friction_servo_ros.core.metrics import run_metrics, tracking_metrics  # noqa: E402
from friction_servo_ros.core.sweep import sweep  # noqa: E402

from oracle import oracle_run  # noqa: E402
from test_oracle_agreement import DURATION, RUNS, full_values  # noqa: E402


def timed(function, repeat=1):
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return best, result


def main():
    print(benchmark_record.header(), flush=True)
    print(f"{'case':8} {'k1':>5} {'core s':>8} {'oracle s':>9} {'ratio':>7} "
          f"{'RMS e core':>11} {'RMS e oracle':>12} {'last 1 s core':>13} {'last 1 s oracle':>15}")
    totals = np.zeros(2)
    case3 = None
    for case, k1 in RUNS:
        values = full_values(case.node_parameters(), **({"k1": float(k1)} if k1 else {}))
        control, regressor = P.controller(values["controller"])
        plant, reference = P.plant_config(values["plant"]), P.trajectory(values["trajectory"])
        rate = values["controller"]["rate"]
        simulate(plant, control, regressor, reference, 0.01, rate)  # compile outside the timing
        core_s, run = timed(
            lambda: simulate(plant, control, regressor, reference, DURATION, rate), 3
        )
        oracle_s, o = timed(lambda: oracle_run(values, DURATION, 1000.0))
        core, oracle = run_metrics(run), tracking_metrics(o.t, o.e, o.u, o.theta)
        totals += core_s, oracle_s
        if case.case == "case3":
            case3 = (plant, control, regressor, reference, rate, oracle_s)
        print(f"{case.case:8} {k1 or float(control.k1):5g} {core_s:8.4f} {oracle_s:9.3f} "
              f"{oracle_s / core_s:7.0f} {core['rms_e']:11.3e} {oracle['rms_e']:12.3e} "
              f"{core['rms_e_last1s']:13.3e} {oracle['rms_e_last1s']:15.3e}")
    print(f"\nwhole study: core {totals[0]:.3f} s, oracle {totals[1]:.2f} s, "
          f"oracle / core = {totals[1] / totals[0]:.0f} (target >= 10)")

    plant, control, regressor, reference, rate, oracle_s = case3
    k1s, gammas = np.linspace(10, 200, 10), np.geomspace(0.1, 100, 10)
    sweep(plant, control, regressor, reference, 0.01, k1s[:2], gammas[:1], rate)   # compile
    sweep_s, records = timed(lambda: sweep(plant, control, regressor, reference, DURATION, k1s,
                                           gammas, rate))
    best = min(records, key=lambda r: r["rms_e_last1s"] if not r["diverged"] else np.inf)
    print(f"100-point case-3 sweep (k1 x Gamma): {sweep_s:.3f} s, one oracle run of case 3: "
          f"{oracle_s:.3f} s, sweep / oracle = {sweep_s / oracle_s:.2f} (target <= 1); "
          f"{sum(r['diverged'] for r in records)} diverged; best last-second RMS e "
          f"{best['rms_e_last1s']:.2e} at k1 = {best['k1']:g}, Gamma = {best['gamma']:.3g}")


if __name__ == "__main__":
    main()
