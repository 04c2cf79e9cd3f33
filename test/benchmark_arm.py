# SPDX-License-Identifier: Apache-2.0
"""Benchmark: the UR5 through the offline core, and its plant against six independent axes.

    .venv/bin/python test/benchmark_arm.py [--repeats 5]

1. A 5 s run of config/ur5.yaml at 1 kHz (dynamics: adaptive, case 3 at every joint), as
   ``study --study arm.yaml`` runs each case: its compute time, the least of --repeats (target:
   at most 1 s). Each run's share of plant and law.
2. One period of the coupled arm's plant (ArmPlant.step) against one period of six independent
   axes (six ServoPlant.step, as the plant node steps a group's joints), in the same run: their
   ratio, the plant's part of a lockstep cycle.
3. The lockstep cycle through the nodes (three processes, 1 kHz, --seconds of sim time):
   config/ur5.yaml as shipped and with dynamics none, against config/six_joints.yaml (six
   independent axes on case 3), taken in turn --repeats times (target: the coupled arm's cycle
   at most 1.5x the six axes').
"""
import argparse
from pathlib import Path
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchmark_joints import cycle_us  # noqa: E402
from benchmark_lockstep import DONE  # noqa: E402
import benchmark_record  # noqa: E402

from friction_servo_ros import arm  # noqa: E402
from friction_servo_ros.core.arm_loop import simulate_arm  # noqa: E402
from friction_servo_ros.core.plant import PlantConfig, ServoPlant  # noqa: E402
from friction_servo_ros.resources import config_file  # noqa: E402

from ros_harness import CONFIG, Loop  # noqa: E402

PERIOD = 1e-3


def run_once(values) -> tuple[float, float]:
    """Return (total, plant) compute seconds of one 5 s run."""
    plant = arm.plant(values["plant"])
    spent = [0.0]
    step = plant.step

    def timed(*args, **kwargs):
        start = time.perf_counter()
        step(*args, **kwargs)
        spent[0] += time.perf_counter() - start
    plant.step = timed
    laws, references = arm.laws(values["controller"]), arm.references(values["trajectory"])
    start = time.perf_counter()
    simulate_arm(plant, laws, references, 5.0)
    return time.perf_counter() - start, spent[0]


def plant_periods(values, periods: int) -> tuple[float, float]:
    """Return the wall seconds per period of the coupled arm and of six independent axes."""
    coupled = arm.plant(values["plant"])
    axes = [ServoPlant(PlantConfig(mass=1.0, friction=friction, max_substep=coupled.max_substep))
            for friction in (arm_friction(values))]
    u = coupled.body.inverse_dynamics(coupled.q, np.zeros(6), np.zeros(6))
    t = np.arange(periods) * PERIOD
    torque = u[None, :] + 5.0 * np.sin(2 * np.pi * t)[:, None]
    start = time.perf_counter()
    for k in range(periods):
        coupled.step(torque[k], PERIOD, t[k])
    arm_time = time.perf_counter() - start
    start = time.perf_counter()
    for k in range(periods):
        for j, axis in enumerate(axes):
            axis.step(torque[k, j:j + 1] - u[j], PERIOD, t[k])
    return arm_time / periods, (time.perf_counter() - start) / periods


def arm_friction(values):
    configs = arm.P.per_joint(arm.P.plant_config, values["plant"])
    return [config.friction for config in configs]


def node_cycle(params_file: Path, seconds: float, log_dir: Path, *extra: str) -> float:
    """Return the wall us per lockstep cycle of ``params_file`` in three processes."""
    loop = Loop(log_dir, params_file, seconds, plant=extra, controller=extra, trajectory=extra)
    assert loop.wait(timeout=900) == 0, loop.plant.output()
    loop.stop()
    return cycle_us(DONE.search(loop.plant.output()))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=5.0)
    args = parser.parse_args()
    print(benchmark_record.header())
    values = arm.load(config_file("ur5.yaml"))
    run_once(values)      # compile the kernels
    runs = [run_once(values) for _ in range(args.repeats)]
    total, plant = min(runs)
    print(f"UR5, 5 s at 1 kHz offline: {total:.3f} s of compute (least of {args.repeats}; "
          f"median {np.median([r[0] for r in runs]):.3f} s), plant {plant:.3f} s, law and loop "
          f"{total - plant:.3f} s; target at most 1 s")
    ratios = []
    for _ in range(args.repeats):
        coupled, independent = plant_periods(values, 2000)
        ratios.append((coupled / independent, coupled, independent))
    ratio, coupled, independent = sorted(ratios)[len(ratios) // 2]
    print(f"plant period: coupled UR5 {1e6 * coupled:.0f} us, six independent axes "
          f"{1e6 * independent:.0f} us: {ratio:.2f}x (median of {args.repeats})")
    log_dir = Path("/tmp") / f"friction_servo_ros-bench-arm-{time.monotonic_ns()}"
    log_dir.mkdir()
    cycles: dict[str, list[float]] = {"ur5": [], "ur5 dynamics none": [], "six axes": []}
    for repeat in range(1, args.repeats + 1):
        cycles["six axes"].append(node_cycle(CONFIG / "six_joints.yaml", args.seconds, log_dir))
        cycles["ur5"].append(node_cycle(CONFIG / "ur5.yaml", args.seconds, log_dir))
        cycles["ur5 dynamics none"].append(
            node_cycle(CONFIG / "ur5.yaml", args.seconds, log_dir, "-p", "dynamics:=none"))
        print(f"three processes, run {repeat}: "
              + ", ".join(f"{name} {values[-1]:.0f} us" for name, values in cycles.items()),
              flush=True)
    six = statistics.median(cycles["six axes"])
    for name in ("ur5", "ur5 dynamics none"):
        median = statistics.median(cycles[name])
        print(f"lockstep cycle, {name}: {median:.0f} us against six independent axes' "
              f"{six:.0f} us: {median / six:.2f}x (medians; target <= 1.5)")
    print(f"logs: {log_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
