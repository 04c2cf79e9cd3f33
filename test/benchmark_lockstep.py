"""Benchmark: the three node processes over DDS on loopback.

    .venv/bin/python test/benchmark_lockstep.py [--seconds 5] [--wall-seconds 30]

1. Lockstep at 1 kHz (case 3), with each rclpy executor the nodes can use (the ``executor``
   parameter): control cycles per wall second, the real-time factor, and the controller's
   per-cycle compute time (state in to command out) p50 / p99.
2. The same run with the three nodes composed in one process (servo_loop), alone and recording
   in the process (--record), against the three-process loop with the default executor.
3. Wall-clock mode at 1 kHz (PID-type law): the plant's tick period p50 / p99 and the ticks
   later than 1.5 periods (missed cycles), over --wall-seconds.
Baseline, measured in the same run: two bare rclpy processes ping-ponging a JointState, with
each executor. One lockstep cycle is one such round trip plus the plant and the law, so cycles/s
over round trips/s says what the nodes cost beyond the middleware. Target: 2x real time, i.e.
2000 cycles/s at 1 kHz.
"""
import argparse
import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_harness import CONFIG, ENV, Loop, NodeProcess, figures  # noqa: E402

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


def ping_pong(executor: str, round_trips: int = 5000) -> float:
    pong = subprocess.Popen([sys.executable, "-c", PING_PONG, "pong", "0", executor], env=ENV,
                            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        out = subprocess.run([sys.executable, "-c", PING_PONG, "ping", str(round_trips), executor], env=ENV,
                             capture_output=True, text=True, timeout=300, check=True).stdout
    finally:
        import os
        import signal
        os.killpg(pong.pid, signal.SIGINT)
        pong.wait(timeout=10)
    return float(out.strip().splitlines()[-1])


DONE = re.compile(r"(\d+) cycles in ([\d.]+) s wall \((\d+) cycles/s, ([\d.]+)x real time\); "
                  r"missed commands: (\d+)")


def lockstep(executor: str, seconds: float, log_dir: Path):
    chosen = ("-p", f"executor:={executor}")
    loop = Loop(log_dir, CONFIG / "case3.yaml", seconds, plant=chosen, controller=chosen,
                trajectory=chosen)
    assert loop.wait(timeout=600) == 0, loop.plant.output()
    loop.stop()
    return DONE.search(loop.plant.output()), figures(loop.controller.output(), "controller")


def composed(seconds: float, log_dir: Path, record: bool):
    bag = ("--record", str(log_dir / f"bag-{time.monotonic_ns()}")) if record else ()
    loop = NodeProcess("servo_loop", "--params-file", str(CONFIG / "case3.yaml"),
                       "-p", f"duration:={seconds}", log_dir=log_dir, args=bag)
    assert loop.wait(timeout=600) == 0, loop.output()
    return DONE.search(loop.output()), figures(loop.output(), "controller")


def report(label: str, done, controller) -> int:
    cycles, wall_s, rate, factor, missed = done.groups()
    print(f"{label}: {cycles} cycles in {wall_s} s wall = {rate} cycles/s = {factor}x real time "
          f"(target 2x); {missed} missed commands; controller compute per cycle: "
          f"p50 {controller['compute_p50_us']} us, p99 {controller['compute_p99_us']} us")
    return int(rate)


def wall_clock(seconds: float, log_dir: Path):
    wall = ("-p", "lockstep:=false")
    loop = Loop(log_dir, CONFIG / "pid.yaml", 0.0, plant=wall, controller=(*wall, "-p", "k1:=50.0"),
                trajectory=wall)
    time.sleep(seconds)
    loop.stop()
    return figures(loop.plant.output(), "plant")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="sim seconds of the lockstep run")
    parser.add_argument("--wall-seconds", type=float, default=30.0, help="length of the wall-clock run")
    args = parser.parse_args()
    log_dir = Path("/tmp") / f"friction_servo_ros-bench-{time.monotonic_ns()}"
    log_dir.mkdir()
    rates = {}
    for executor in EXECUTORS:
        baseline = ping_pong(executor)
        print(f"{executor}: bare rclpy ping-pong between two processes {baseline:.0f} round trips/s")
        rates[executor] = report(f"{executor}: three processes, lockstep 1 kHz, case 3, "
                                 f"{args.seconds:g} s", *lockstep(executor, args.seconds, log_dir))
        print(f"{executor}: lockstep cycles / ping-pong round trips = "
              f"{rates[executor] / baseline:.2f}")
    print(f"three processes, lockstep cycles/s, events over single: "
          f"{rates['events'] / rates['single']:.2f}")
    for record in (False, True):
        label = "servo_loop" + (" --record" if record else "")
        rate = report(f"{label} (one process, events), lockstep 1 kHz, case 3, {args.seconds:g} s",
                      *composed(args.seconds, log_dir, record))
        print(f"{label}: cycles/s over the three processes' (events): {rate / rates['events']:.2f}")
    plant = wall_clock(args.wall_seconds, log_dir)
    ticks = int(plant.get("cycles", 0)) or None
    print(f"wall clock 1 kHz, {args.wall_seconds:g} s: period p50 {plant['period_p50_us']} us, "
          f"p99 {plant['period_p99_us']} us; ticks later than 1.5 periods: {plant['late_ticks']}"
          + (f" of {ticks}" if ticks else ""))
    print(f"logs: {log_dir}")


if __name__ == "__main__":
    main()
