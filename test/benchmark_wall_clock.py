# SPDX-License-Identifier: Apache-2.0
"""Benchmark: every shipped single-axis configuration on the wall clock, run after run.

    .venv/bin/python test/benchmark_wall_clock.py [--runs 10] [--seconds 20] [--configs ...]

Each configuration runs with ``lockstep: false`` as three node processes and the recorder
(``experiment``), --runs times in a row for --seconds each. Per configuration it prints how
many runs halted (experiment's exit status 3) or failed, the last-second RMS e of each run, and
the loop's delay as the plant measured it (state stamp to the command's arrival, p50), and each
run's longest gap between two commands (command_gap_max_ms on the plant's /diagnostics). Beside
them, the same configuration in lockstep with the plant's ``command_delay`` at that measured
delay (the offline core, which lockstep equals bit for bit). The target (<= 3) is on each
run's ratio to lockstep at that run's own delay, which moves from run to run with the host;
the worst of those is printed, and the worst run's ratio to lockstep at the median delay.
Also the machine's load average before and after, and a bare Python loop's share of late 1 ms
ticks, the machine's own timing floor, measured in the same run.
The logs and the bag of a run that halted or failed are kept (--keep), to say why.
"""
import argparse
import math
import os
from pathlib import Path
import shutil
import statistics
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchmark_lockstep import bare_loop  # noqa: E402
import benchmark_record  # noqa: E402

from ros_harness import CONFIG, NodeProcess, executable, figures  # noqa: E402
from shared_memory import remove_zombies  # noqa: E402

CONFIGS = ("case1", "case2", "case3", "case4", "pid", "nn", "nn_normalized", "lugre_observer",
           "static_feedforward")
HALTED = 3          # experiment's exit status for a halted run


def wall_clock_params(config: str, path: Path) -> Path:
    """Write config/<config>.yaml with ``lockstep: false`` to ``path``, and return it."""
    from friction_servo_ros import parameters as P
    values = P.load_params_file(CONFIG / f"{config}.yaml")
    values["/**"] = {**values.get("/**", {}), "lockstep": False}
    return P.write_params_file(path, values, f"{config} on the wall clock")


def experiment(params: Path, seconds: float, output: Path, env: dict | None = None,
               meanwhile=lambda: None) -> tuple[int, str]:
    """Run ``experiment`` of ``params``; return its exit status and, if not 0, its last line.

    It runs in a process group of its own with its nodes, stopped by that group if it
    overruns (and the overrun raised). ``meanwhile()`` is called once it has started. What a
    node that experiment killed left in /dev/shm is removed first: a later run's nodes could
    take a minute to discover one another, past experiment's wait for the recorder.
    """
    remove_zombies()
    run = NodeProcess("experiment", log_dir=output.parent, env=env, command=[
        str(executable("experiment")), "--params-file", str(params), "--duration", str(seconds),
        "--output", str(output)])
    try:
        meanwhile()
        code = run.wait(timeout=seconds * 4 + 180)
    finally:
        run.stop()
    lines = run.output().strip().splitlines()
    return code, lines[-1] if code and lines else ""


def outcome(code: int) -> str:
    """Return what experiment's exit status ``code`` says of its run."""
    return {0: "ok", HALTED: "halted"}.get(code, f"failed ({code})")


def plant_figures(output: Path) -> dict:
    """Return the figures the plant of the run in ``output`` printed as it shut down."""
    return figures((output / "logs" / "plant.log").read_text(), "plant")


def longest_gap(plant: dict) -> float:
    """Return the plant's longest gap between two commands, s (0: none over 20 periods)."""
    return float(plant.get("command_gap_max_ms", 0.0)) / 1e3


def keep_run(output: Path, keep: Path) -> str:
    """Copy a run's logs and bag from ``output`` to ``keep``; return where, for its reason.

    The bag too: whether the command in force was old before a fault (a stall of the host) is
    in the plant's applied effort against the controller's cycles.
    """
    kept = [part for part in ("logs", "bag") if (output / part).is_dir()]
    for part in kept:
        shutil.copytree(output / part, keep / part, dirs_exist_ok=True)
    return f" ({' and '.join(kept)}: {keep})" if kept else ""


def wall_run(config: str, seconds: float, folder: Path, index: int, keep: Path) -> dict:
    """One recorded wall-clock run of config/<config>.yaml: its outcome and figures.

    A run that did not end well leaves its logs in ``keep``.
    """
    from friction_servo_ros.commands.analyze import records
    from friction_servo_ros.recording.analysis import load_runs
    params = wall_clock_params(config, folder / f"{config}-{index}.yaml")
    output = folder / f"{config}-{index}"
    code, reason = experiment(params, seconds, output)
    result = {"outcome": outcome(code), "rms": float("nan"), "delay": float("nan"),
              "delay_p99": float("nan"), "gap": float("nan"), "reason": reason}
    if code:
        result["reason"] += keep_run(output, keep / f"{config}-{index}")
    if code in (0, HALTED):
        record = records(load_runs(output / "bag"))[0]
        plant = plant_figures(output)
        result.update(rms=record["rms_e_last1s"],
                      delay=float(plant.get("command_delay_p50_us", "nan")) / 1e6,
                      delay_p99=float(plant.get("command_delay_p99_us", "nan")) / 1e6,
                      gap=longest_gap(plant))
    return result


def lockstep_rms(config: str, seconds: float, delay: float) -> float:
    """Return the last-second RMS e in lockstep with ``command_delay`` = ``delay``."""
    from dataclasses import replace

    from friction_servo_ros import parameters as P
    from friction_servo_ros.core.closed_loop import simulate
    from friction_servo_ros.core.metrics import last_second_rms
    values = P.load_params_file(CONFIG / f"{config}.yaml")
    plant = replace(P.plant_config(values.get("plant", {})), command_delay=round(delay, 6))
    control, regressor = P.controller(values.get("controller", {}))
    rate = values.get("controller", {}).get("rate", P.defaults(P.CONTROLLER)["rate"])
    run = simulate(plant, control, regressor, P.trajectory(values.get("trajectory", {})),
                   seconds, rate, keep_theta=False)
    return last_second_rms(run.t, run.e[:, 0])


def largest(results, key: str) -> float:
    """Return the largest ``key`` of the runs that measured it (NaN if none did)."""
    return max((r[key] for r in results if not math.isnan(r[key])), default=float("nan"))


def add_keep(parser, name: str) -> None:
    parser.add_argument("--keep", type=Path,
                        default=Path("runs") / time.strftime(f"{name}-%Y%m%d-%H%M%S"),
                        help="where the logs and bag of a run that halted or failed are kept")


def print_machine() -> None:
    """Print the machine and commit, a bare 1 ms loop's late ticks and the load average."""
    print(benchmark_record.header(), flush=True)
    floor = bare_loop(10.0)
    print(f"bare 1 ms loop over 10 s: {floor['late_ticks']} of {floor['cycles']} ticks late "
          f"(> 1.5 ms), period p99 {floor['period_p99_us']:.0f} us")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} "
          f"({os.cpu_count()} cores)", flush=True)


def print_failures(label: str, results) -> None:
    """Print each run that halted or failed, with its reason."""
    for r in results:
        if r["outcome"] != "ok":
            print(f"  {label}: {r['outcome']}: {r['reason']}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10, help="runs in a row of each config")
    parser.add_argument("--seconds", type=float, default=20.0, help="sim seconds of each run")
    parser.add_argument("--configs", nargs="+", default=list(CONFIGS))
    add_keep(parser, "bench-wall")
    args = parser.parse_args()
    print_machine()
    started = time.monotonic()
    rows, worst = [], 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for config in args.configs:
            results = [wall_run(config, args.seconds, Path(tmp), i, args.keep)
                       for i in range(args.runs)]
            halted = sum(r["outcome"] == "halted" for r in results)
            failed = [r for r in results if r["outcome"].startswith("failed")]
            measured = [r["rms"] for r in results if r["outcome"] == "ok"]
            delays = [r["delay"] for r in results if not math.isnan(r["delay"])]
            delay = statistics.median(delays) if delays else float("nan")
            tail, gap = largest(results, "delay_p99"), largest(results, "gap")
            reference = lockstep_rms(config, args.seconds, delay) if delays else float("nan")
            ratio = max(measured) / reference if measured else float("nan")
            # Each run against lockstep at its own delay: the delay moves from run to run
            # with the host, and the delay-sensitive laws' error with it.
            own = max((r["rms"] / lockstep_rms(config, args.seconds, r["delay"])
                       for r in results if r["outcome"] == "ok"), default=float("nan"))
            worst = max(worst, float("inf") if math.isnan(own) else own)
            rows.append((config, len(results), halted, len(failed),
                         statistics.median(measured) if measured else float("nan"),
                         max(measured) if measured else float("nan"), delay, reference, ratio,
                         own))
            print(f"  {config}: longest command gap of each run, ms: "
                  + " ".join(f"{r['gap'] * 1e3:.0f}" for r in results), flush=True)
            print_failures(config, results)
            print(f"{config}: {args.runs} runs, {halted} halted, {len(failed)} failed, RMS e last "
                  f"1 s median {rows[-1][4]:.3e} max {rows[-1][5]:.3e}; loop delay p50 "
                  f"{delay * 1e6:.0f} us, p99 of the worst run {tail * 1e6:.0f} us; longest "
                  f"command gap {gap * 1e3:.0f} ms; lockstep "
                  f"at that delay {reference:.3e}; worst / lockstep {ratio:.2f}; worst run / "
                  f"lockstep at its own delay {own:.2f}",
                  flush=True)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; "
          f"{time.monotonic() - started:.0f} s in all")
    print("\n| config | runs | halted | failed | RMS e last 1 s, median | worst | loop delay p50 "
          "| lockstep at that delay | worst / lockstep | worst run / lockstep at its delay |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for config, n, halted, failed, median, top, delay, reference, ratio, own in rows:
        print(f"| {config} | {n} | {halted} | {failed} | {median:.2e} m | {top:.2e} m | "
              f"{delay * 1e6:.0f} us | {reference:.2e} m | {ratio:.2f} | {own:.2f} |")
    bad = sum(row[2] + row[3] for row in rows)
    return 0 if bad == 0 and worst <= 3.0 else 1


if __name__ == "__main__":
    sys.exit(main())
