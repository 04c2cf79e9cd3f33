# SPDX-License-Identifier: Apache-2.0
"""Benchmark: the three node processes over DDS on loopback.

    .venv/bin/python test/benchmark_lockstep.py [--seconds 5] [--repeats 3] [--wall-seconds 20]
                                                [--adaptive-seconds 60] [--adaptive-only]

1. Lockstep at 1 kHz (case 3), with each rclpy executor the nodes can use (the ``executor``
   parameter): control cycles per wall second, the real-time factor, and where a cycle's time
   goes: the plant's (command in to state out) and the controller's (state in to command out)
   p50 / p99, and the rest, the two messages' delivery; with the default executor also
   with a recorder (which makes the side topics friction and controller_state count again).
   Each run beside a ping-pong taken just before it, --repeats times; the medians.
2. The same run with the three nodes composed in one process (servo_loop), alone and recording
   in the process (--record), against the three-process loop with the default executor.
3. Wall-clock mode at 1 kHz (PID-type law), over --wall-seconds: the plant's tick period p50 /
   p99 and the ticks later than 1.5 periods, and the loop's delay (state stamp to command
   arrival) p50 / p99, for each lever (wall_clock.timer thread or executor, wall_clock.gc
   between_ticks or automatic, wall_clock.priority 50 or 0), in three processes and in
   servo_loop.
4. The paper's case 3 (adaptive) on the wall clock at 1 kHz, recorded, with each lever alone
   and those that hold together, each for --adaptive-seconds, as three processes and the main
   ones composed: bounded or not, its RMS e over the last second beside the lockstep (offline)
   figure, and the controller's stalls (--adaptive-only: just this part).
Baselines, measured in the same run: two bare rclpy processes ping-ponging a JointState, with
each executor (one lockstep cycle is one such round trip plus the plant and the law, so cycles/s
over round trips/s says what the nodes cost beyond the middleware; target >= 0.9), and a bare
Python loop sleeping to absolute 1 ms deadlines, run before the wall-clock runs and after them
(the machine's own timing floor, the quieter of the two; targets: late ticks at most 1.5x its,
p99 period at most 1.2x).
"""
import argparse
import os
from pathlib import Path
import re
import signal
import statistics
import subprocess
import sys
import textwrap
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))

import benchmark_record  # noqa: E402

from ros_harness import CONFIG, ENV, Loop, NodeProcess, executable, figures  # noqa: E402

EXECUTORS = ("single", "events")

PING_PONG = textwrap.dedent("""
    import sys, time, rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    role, n, kind = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    rclpy.init(args=[])
    node = rclpy.create_node("bench_" + role)
    executor = EventsExecutor() if kind == "events" else SingleThreadedExecutor()
    executor.add_node(node)
    if role == "pong":
        pub = node.create_publisher(JointState, "bench_pong", qos)
        node.create_subscription(JointState, "bench_ping", pub.publish, qos)
        try:
            while True:       # spin_once: EventsExecutor.spin() runs no callback here
                executor.spin_once(timeout_sec=1.0)
        except BaseException:
            pass
    else:
        pub = node.create_publisher(JointState, "bench_ping", qos)
        got = [0, 0.0]
        def back(msg):
            got[0] += 1
            if got[0] == 1:
                got[1] = time.perf_counter()
            if got[0] < n:
                pub.publish(msg)
        node.create_subscription(JointState, "bench_pong", back, qos)
        while pub.get_subscription_count() < 1 or node.count_publishers("bench_pong") < 1:
            executor.spin_once(timeout_sec=0.1)
        time.sleep(1.0)
        pub.publish(JointState(name=["axis"], position=[0.0], velocity=[0.0], effort=[0.0]))
        while got[0] < n:
            executor.spin_once(timeout_sec=1.0)
        print((n - 1) / (time.perf_counter() - got[1]))
""")


BARE_LOOP = textwrap.dedent("""
    import sys, time
    seconds, period = float(sys.argv[1]), 1e-3
    deadline = start = time.monotonic()
    last, periods = start, []
    while last - start < seconds:
        deadline += period
        delay = deadline - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        now = time.monotonic()
        periods.append(now - last)
        last = now
    periods.sort()
    late = sum(p > 1.5 * period for p in periods)
    print(periods[len(periods) // 2] * 1e6, periods[int(len(periods) * 0.99)] * 1e6, late,
          len(periods))
""")


CORE_CYCLE = textwrap.dedent("""
    import sys, time
    from friction_servo_ros import parameters as P
    from friction_servo_ros.core.controller import AdaptiveController
    from friction_servo_ros.core.plant import ServoPlant
    values = P.load_params_file(sys.argv[1])
    plant = ServoPlant(P.plant_config(values["plant"]))
    law = AdaptiveController(*P.controller(values["controller"]))
    period, n = 1e-3, 20000
    for k in range(-1000, n):           # the first thousand load the kernels and warm the caches
        if k == 0:
            start = time.perf_counter()
        x, v = plant.measure()
        u = law.update(x, v, 0.0, 0.0, 0.0, period)[0, 0]
        plant.step(u, period, k * period)
    print((time.perf_counter() - start) / n * 1e6)
""")


def core_cycle_us(params_file: Path) -> float:
    """Time the package's own work in one cycle, in one process with no ROS.

    That is the plant's step and measurement and the law's update, as the nodes call them: what
    a lockstep cycle costs beyond the messages at the very least.
    """
    out = subprocess.run([sys.executable, "-c", CORE_CYCLE, str(params_file)], capture_output=True,
                         text=True, check=True, timeout=300).stdout
    return float(out.strip().splitlines()[-1])


def bare_loop(seconds: float) -> dict:
    """Time the floor: a Python process doing nothing but sleep to absolute 1 ms deadlines."""
    out = subprocess.run([sys.executable, "-c", BARE_LOOP, str(seconds)], capture_output=True,
                         text=True, check=True, timeout=seconds + 60).stdout.split()
    return {
        "period_p50_us": float(out[0]),
        "period_p99_us": float(out[1]),
        "late_ticks": int(out[2]),
        "cycles": int(out[3]),
    }


def ping_pong(executor: str, round_trips: int = 5000) -> float:
    """Round trips per second."""
    pong = subprocess.Popen(
        [sys.executable, "-c", PING_PONG, "pong", "0", executor],
        env=ENV,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        out = subprocess.run(
            [sys.executable, "-c", PING_PONG, "ping", str(round_trips), executor],
            env=ENV,
            capture_output=True,
            text=True,
            timeout=300,
            check=True,
        ).stdout
    finally:
        os.killpg(pong.pid, signal.SIGINT)
        pong.wait(timeout=10)
    return float(out.strip().splitlines()[-1])


DONE = re.compile(r"(\d+) cycles in ([\d.]+) s wall \((\d+) cycles/s, ([\d.]+)x real time\); "
                  r"missed commands: (\d+)")


def lockstep(executor: str, seconds: float, log_dir: Path, record: bool = False):
    chosen = ("-p", f"executor:={executor}")
    recorder = (
        NodeProcess(
            "recorder_node",
            "-p",
            f"output:={log_dir / f'bag-{time.monotonic_ns()}'}",
            log_dir=log_dir,
        )
        if record
        else None
    )
    plant = chosen + (("-p", "wait_for_subscribers:=2") if record else ())
    loop = Loop(log_dir, CONFIG / "case3.yaml", seconds, plant=plant, controller=chosen,
                trajectory=chosen)
    assert loop.wait(timeout=600) == 0, loop.plant.output()
    loop.stop()
    if recorder:
        recorder.stop()
    return (DONE.search(loop.plant.output()), figures(loop.plant.output(), "plant"),
            figures(loop.controller.output(), "controller"))


def composed(seconds: float, log_dir: Path, record: bool):
    bag = ("--record", str(log_dir / f"bag-{time.monotonic_ns()}")) if record else ()
    loop = NodeProcess("servo_loop", "--params-file", str(CONFIG / "case3.yaml"),
                       "-p", f"duration:={seconds}", log_dir=log_dir, args=bag)
    assert loop.wait(timeout=600) == 0, loop.output()
    return (
        DONE.search(loop.output()),
        figures(loop.output(), "plant"),
        figures(loop.output(), "controller"),
    )


def report(label: str, done, plant, controller) -> int:
    """Print one line of a lockstep run, with where a cycle's time goes.

    That is in the plant (command in to state out), in the controller (state in to command
    out), and, the rest, in delivering the two messages.
    """
    cycles, wall_s, rate, factor, missed = done.groups()
    nodes = float(plant["compute_p50_us"]) + float(controller["compute_p50_us"])
    print(
        f"{label}{': ' if label else ''}{cycles} cycles in {wall_s} s wall = {rate} cycles/s = "
        f"{factor}x real time "
        f"(target 2x); {missed} missed commands; a cycle of {1e6 / int(rate):.0f} us: the plant "
        f"{plant['compute_p50_us']} us (p99 {plant['compute_p99_us']}), the controller "
        f"{controller['compute_p50_us']} us (p99 {controller['compute_p99_us']}), p50s; the two "
        f"deliveries the rest, about {1e6 / int(rate) - nodes:.0f} us"
    )
    return int(rate)


# (wall_clock.timer, wall_clock.gc, wall_clock.priority): the defaults first, then each lever
# off in turn, and last the executor's timer with neither lever (the plant before them).
LEVERS = [
    ("thread", "between_ticks", 50),
    ("thread", "between_ticks", 0),
    ("thread", "automatic", 50),
    ("executor", "between_ticks", 50),
    ("executor", "automatic", 0),
]


def wall_clock(
    seconds: float, log_dir: Path, timer: str, gc: str, priority: int, composed: bool = False
):
    wall = ("-p", "lockstep:=false", "-p", f"wall_clock.priority:={priority}")
    levers = ("-p", f"wall_clock.timer:={timer}", "-p", f"wall_clock.gc:={gc}")
    if composed:
        loop = NodeProcess("servo_loop", "--params-file", str(CONFIG / "pid.yaml"), *wall, *levers,
                           "-p", "k1:=50.0", log_dir=log_dir)
        time.sleep(seconds)
        loop.stop()
        return figures(loop.output(), "plant")
    loop = Loop(log_dir, CONFIG / "pid.yaml", 0.0, plant=(*wall, *levers),
                controller=(*wall, "-p", "k1:=50.0"), trajectory=wall)
    time.sleep(seconds)
    loop.stop()
    return figures(loop.plant.output(), "plant")


def timing(label: str, figures_: dict, floor: dict) -> None:
    ticks = int(figures_.get("cycles", 0)) or 1
    late = int(figures_["late_ticks"]) / ticks
    floor_late = max(floor["late"], 1e-9)
    print(
        f"  {label}: period p50 {float(figures_['period_p50_us']):.0f} us, p99 "
        f"{float(figures_['period_p99_us']):.0f} us "
        f"({float(figures_['period_p99_us']) / floor['period_p99_us']:.2f}x "
        f"the bare loop's; target <= 1.2x); late ticks {late:.2%} ({late / floor_late:.2f}x; "
        f"target <= 1.5x); {delay(figures_)}"
    )


def delay(plant: dict) -> str:
    """Return the loop's delay as the plant saw it: state stamp to the arrival of its command."""
    return (
        f"loop delay p50 {float(plant['command_delay_p50_us']):.0f} us, p99 "
        f"{float(plant['command_delay_p99_us']):.0f} us"
        if "command_delay_p50_us" in plant
        else "no loop delay measured"
    )


def adaptive_wall_clock(seconds: float, log_dir: Path, params_file: str, composed: bool = False,
                        trajectory: dict | None = None, **controller) -> str:
    """Run case 3 on the wall clock, recorded by experiment (as processes, or composed).

    Returns whether it stayed bounded, its last-second RMS e, and the controller's stalls, with
    the controller's values (and the trajectory's) changed as given.
    """
    import numpy as np

    from friction_servo_ros import parameters as P
    from friction_servo_ros.commands.analyze import records
    from friction_servo_ros.recording.analysis import load_run
    values = P.load_params_file(CONFIG / params_file)
    values["/**"] = {"lockstep": False}
    values["controller"].update(controller)
    if "wall_clock.priority" in controller:      # the plant's and the trajectory's likewise
        for node in ("plant", "trajectory"):
            values[node]["wall_clock.priority"] = controller["wall_clock.priority"]
    values["trajectory"].update(trajectory or {})
    name = f"wall-{len(list(log_dir.glob('wall-*.yaml')))}"
    params = P.write_params_file(log_dir / f"{name}.yaml", values, "case 3 on the wall clock")
    done = subprocess.run([str(executable("experiment")), "--params-file", str(params),
                           "--duration", str(seconds), "--output", str(log_dir / name),
                           *(["--composed"] if composed else [])],
                          env=ENV, capture_output=True, text=True, timeout=seconds * 3 + 120)
    if done.returncode != 0:
        return f"experiment failed ({done.returncode}): {done.stderr[-500:]}"
    run = load_run(log_dir / name / "bag")
    record = records([run])[0]
    logs = log_dir / name / "logs"
    halted = figures(
        (logs / ("servo_loop.log" if composed else "controller.log")).read_text(), "controller"
    )
    plant = figures((logs / ("servo_loop.log" if composed else "plant.log")).read_text(), "plant")
    stalls = int(np.sum(np.diff(run.t) > STALL))
    return (f"RMS e last 1 s {record['rms_e_last1s']:.3e}, max|e| {record['max_abs_e']:.3e}, "
            f"max|u| {record['max_abs_u']:.3g}; cycles {halted['cycles']}, faults "
            f"{halted.get('faults', 0)}; controller stalls over "
            f"{STALL * 1e3:g} ms {stalls}; states met by no reference point within 0.1 s "
            f"{halted.get('unaligned_references', 0)}, waiting for a late one "
            f"{halted.get('late_references', 0)}; {delay(plant)}")


STALL = 0.02                # s between two cycles of the controller that count as a stall
PROJECTION = {"mass_min": 0.1, "mass_max": 5.0}
NARROW = {"mass_min": 0.1, "mass_max": 2.0, "adaptation": "normalized"}
# The levers of the adaptive loop on the wall clock, each alone and those that hold together;
# the controller's collector and the reference's batching measured on the last of those;
# composed, the main ones again. (label, composed, controller's values, trajectory's values)
ADAPTIVE_LEVERS = [
    ("the paper's case 3", False, {}, {}),
    (
        "the paper's case 3, normal scheduler (wall_clock.priority 0)",
        False,
        {"wall_clock.priority": 0},
        {},
    ),
    ("sigma-modification, sigma = 1", False, {"sigma": 1.0}, {}),
    ("projection of m^ onto [0.1, 5] kg", False, PROJECTION, {}),
    ("the same, normal scheduler", False, {**PROJECTION, "wall_clock.priority": 0}, {}),
    ("normalised step (it needs m^ >= 0.1 kg)", False,
     {"adaptation": "normalized", "mass_min": 0.1}, {}),
    ("projection and normalised step", False, {**PROJECTION, "adaptation": "normalized"}, {}),
    ("projection onto [0.1, 2] kg and normalised step", False, NARROW, {}),
    (
        "the same, the controller's wall_clock.gc automatic",
        False,
        {**NARROW, "wall_clock.gc": "automatic"},
        {},
    ),
    (
        "the same, a reference message every period (wall_clock.batch 1)",
        False,
        NARROW,
        {"wall_clock.batch": 1},
    ),
    ("composed: the paper's case 3", True, {}, {}),
    ("composed: projection of m^ onto [0.1, 5] kg", True, PROJECTION, {}),
]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--seconds", type=float, default=5.0, help="sim seconds of the lockstep run"
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="lockstep runs beside a ping-pong, for each kind (the median is reported)",
    )
    parser.add_argument(
        "--wall-seconds", type=float, default=20.0, help="length of each wall-clock run"
    )
    parser.add_argument("--adaptive-seconds", type=float, default=60.0,
                        help="length of each recorded wall-clock run of case 3 (0: none)")
    parser.add_argument("--adaptive-only", action="store_true",
                        help="only the wall-clock runs of case 3")
    args = parser.parse_args()
    print(benchmark_record.header(), flush=True)
    log_dir = Path("/tmp") / f"friction_servo_ros-bench-{time.monotonic_ns()}"
    log_dir.mkdir()
    if not args.adaptive_only:
        throughput_and_timing(args, log_dir)
    if args.adaptive_seconds > 0:
        print("case 3 (adaptive) on the wall clock at 1 kHz, recorded (lockstep, offline: RMS e "
              "last 1 s 5.85e-05 over 5 s)")
        for label, composed, controller, trajectory in ADAPTIVE_LEVERS:
            print(f"  {label}, {args.adaptive_seconds:g} s: "
                  + adaptive_wall_clock(args.adaptive_seconds, log_dir, "case3.yaml", composed,
                                        trajectory, **controller), flush=True)
    print(f"logs: {log_dir}")


def paired(label: str, executor: str, repeats: int, seconds: float, log_dir: Path,
           record=False) -> tuple[float, float, float]:
    """Run lockstep beside a ping-pong taken just before it, ``repeats`` times.

    The machine's speed drifts within minutes (a ping-pong here ran 1447 round trips/s, and
    3083 minutes later), so each ratio is of neighbours. Returns the medians of cycles/s, of the
    ratio and of round trips/s.
    """
    rates, ratios, baselines = [], [], []
    for run in range(1, repeats + 1):
        baseline = ping_pong(executor)
        print(
            f"{label}, run {run}: ping-pong {baseline:.0f} round trips/s ({1e6 / baseline:.0f} us "
            f"each); lockstep",
            end=" ",
        )
        rates.append(report("", *lockstep(executor, seconds, log_dir, record=record)))
        ratios.append(rates[-1] / baseline)
        baselines.append(baseline)
    return statistics.median(rates), statistics.median(ratios), statistics.median(baselines)


def throughput_and_timing(args, log_dir: Path) -> None:
    rates = {}
    work = core_cycle_us(CONFIG / "case3.yaml")
    print(f"lockstep 1 kHz, case 3, {args.seconds:g} s of sim time a run; the ping-pongs bare "
          f"rclpy between two processes; the plant's step and the law's update alone take "
          f"{work:.0f} us a cycle in one process")
    for executor in EXECUTORS:
        rates[executor], ratio, baseline = paired(f"{executor}, three processes", executor,
                                                  args.repeats, args.seconds, log_dir)
        # A cycle is a round trip plus at least the core's work: the ratio cannot pass this.
        print(
            f"{executor}: lockstep cycles / ping-pong round trips, median = {ratio:.2f} "
            f"(target >= 0.9; the core's work alone allows {1 / (1 + work * 1e-6 * baseline):.2f})"
        )
    _, ratio, _ = paired("events, recorded (side topics published)", "events", args.repeats,
                      args.seconds, log_dir, record=True)
    print(f"events, recorded: lockstep cycles / ping-pong round trips, median = {ratio:.2f}")
    print(f"three processes, lockstep cycles/s, events over single: "
          f"{rates['events'] / rates['single']:.2f}")
    for record in (False, True):
        label = "servo_loop" + (" --record" if record else "")
        rate = report(f"{label} (one process, events), lockstep 1 kHz, case 3, {args.seconds:g} s",
                      *composed(args.seconds, log_dir, record))
        print(
            f"{label}: cycles/s over the three processes' (events): {rate / rates['events']:.2f}"
        )
    # The machine's floor drifts within a run (a bare loop late on 3.6 % of its ticks, and on
    # 1.4 % minutes later): each figure is held to the quieter of a bare loop before and after.
    before = bare_loop(args.wall_seconds)
    runs = [
        (
            f"three processes, timer {timer}, gc {gc}, priority {priority}",
            wall_clock(args.wall_seconds, log_dir, timer, gc, priority),
        )
        for timer, gc, priority in LEVERS
    ]
    runs.append(
        (
            "servo_loop, timer thread, gc between_ticks, priority 50",
            wall_clock(args.wall_seconds, log_dir, "thread", "between_ticks", 50, composed=True),
        )
    )
    after = bare_loop(args.wall_seconds)
    floor = {
        "period_p99_us": min(before["period_p99_us"], after["period_p99_us"]),
        "late": min(
            before["late_ticks"] / before["cycles"], after["late_ticks"] / after["cycles"]
        ),
    }
    print(
        f"wall clock 1 kHz, {args.wall_seconds:g} s each; bare Python loop on absolute deadlines, "
        f"before: period p50 {before['period_p50_us']:.0f} us, "
        f"p99 {before['period_p99_us']:.0f} us, "
        f"late ticks {before['late_ticks'] / before['cycles']:.2%}; after: p99 "
        f"{after['period_p99_us']:.0f} us, "
        f"late ticks {after['late_ticks'] / after['cycles']:.2%}; "
        f"the ratios are to the quieter of the two"
    )
    for label, figures_ in runs:
        timing(label, figures_, floor)


if __name__ == "__main__":
    main()
