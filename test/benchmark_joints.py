# SPDX-License-Identifier: Apache-2.0
"""Benchmark: a six-joint group against one joint, through the nodes in lockstep.

    .venv/bin/python test/benchmark_joints.py [--seconds 5] [--repeats 3]

1. config/six_joints.yaml in three processes at 1 kHz, beside the same three processes with
   the group's first joint alone (``joints:=[base]``), the two taken in turn --repeats times:
   the wall time of a cycle of each, and their ratio (target: six joints at most 1.5x one; the
   point of the batch). The same in one process (servo_loop), for comparison.
2. Each joint's last-second RMS e over --seconds, from the six-joint group's recording, beside
   that joint's single-axis run through the core (target: within 1 %, the axes being
   independent).
"""
import argparse
from pathlib import Path
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchmark_lockstep import DONE  # noqa: E402
import benchmark_record  # noqa: E402

from ros_harness import CONFIG, Loop, NodeProcess  # noqa: E402

SIX = CONFIG / "six_joints.yaml"
ONE = ("-p", "joints:=[base]")


def cycle_us(done) -> float:
    cycles, wall = int(done.group(1)), float(done.group(2))
    return 1e6 * wall / cycles


def processes(seconds: float, log_dir: Path, one: bool) -> float:
    extra = ONE if one else ()
    loop = Loop(log_dir, SIX, seconds, plant=extra, controller=extra, trajectory=extra)
    assert loop.wait(timeout=600) == 0, loop.plant.output()
    loop.stop()
    return cycle_us(DONE.search(loop.plant.output()))


def composed(seconds: float, log_dir: Path, one: bool, bag: Path | None = None) -> float:
    loop = NodeProcess("servo_loop", "--params-file", str(SIX), "-p", f"duration:={seconds}",
                       *(ONE if one else ()), log_dir=log_dir,
                       args=("--record", str(bag)) if bag else ())
    assert loop.wait(timeout=600) == 0, loop.output()
    return cycle_us(DONE.search(loop.output()))


def compare(label: str, run, repeats: int, target: str) -> None:
    ratios = []
    for repeat in range(1, repeats + 1):
        one, six = run(True), run(False)
        ratios.append(six / one)
        print(f"{label}, run {repeat}: a cycle of one joint {one:.0f} us, of six joints "
              f"{six:.0f} us: {six / one:.2f}x", flush=True)
    print(f"{label}: six joints' cycle over one joint's, median = {statistics.median(ratios):.2f}"
          f" ({target})", flush=True)


def tracking(seconds: float, log_dir: Path) -> None:
    from friction_servo_ros import parameters as P
    from friction_servo_ros.core.closed_loop import simulate
    from friction_servo_ros.core.metrics import run_metrics, tracking_metrics
    from friction_servo_ros.recording.analysis import load_runs
    bag = log_dir / "six.bag"
    composed(seconds, log_dir, one=False, bag=bag)
    values = P.load_params_file(SIX)
    rate = P.defaults(P.CONTROLLER)["rate"]
    print(f"each joint's RMS e over the last second of {seconds:g} s: the group's recording "
          f"against the joint alone through the core (target: within 1 %)")
    worst = 0.0
    for run in load_runs(bag):
        joint = run.joint
        control, regressor = P.controller(P.joint_values(values["controller"], joint))
        alone = simulate(P.plant_config(P.joint_values(values["plant"], joint)), control,
                         regressor, P.trajectory(P.joint_values(values["trajectory"], joint)),
                         seconds, rate)
        # the recording also holds the plant's last state, at t = seconds: the core's samples
        steps = alone.t.size
        group = tracking_metrics(run.t[:steps], run.series["e"][:steps], run.series["u"][:steps],
                                 run.theta[:steps])["rms_e_last1s"]
        single = run_metrics(alone, 0)["rms_e_last1s"]
        worst = max(worst, abs(group / single - 1.0))
        print(f"  {joint}: group {group:.4e} m, alone {single:.4e} m, "
              f"{100 * (group / single - 1.0):+.3f} %")
    print(f"largest difference {100 * worst:.3f} % (target <= 1 %)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="sim seconds of each run")
    parser.add_argument("--repeats", type=int, default=3, help="pairs of runs, in turn")
    args = parser.parse_args()
    print(benchmark_record.header(), flush=True)
    log_dir = Path("/tmp") / f"friction_servo_ros-bench-joints-{time.monotonic_ns()}"
    log_dir.mkdir()
    print(f"config/six_joints.yaml against its base joint alone, lockstep 1 kHz, "
          f"{args.seconds:g} s of sim time a run")
    compare("three processes", lambda one: processes(args.seconds, log_dir, one), args.repeats,
            "target <= 1.5")
    # In one process no delivery between processes hides the plant's per-joint step.
    compare("servo_loop (one process)", lambda one: composed(args.seconds, log_dir, one),
            args.repeats, "no target: the three processes' is the robot's case")
    tracking(args.seconds, log_dir)
    print(f"logs: {log_dir}")
    return 0


if __name__ == "__main__":
    np.seterr(all="raise")
    sys.exit(main())
