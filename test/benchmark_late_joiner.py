# SPDX-License-Identifier: Apache-2.0
"""Benchmark: a process that joins a wall-clock run, over shared memory and over UDP only.

    .venv/bin/python test/benchmark_late_joiner.py [--runs 15] [--seconds 10] [--config case3]

When Fast DDS first discovers a participant, it opens that participant's shared-memory port
and checks its health; on an idle port the check can sleep 333 ms with the discovery lock
held, and every message to the process waits behind it (eProsima/Fast-DDS#6535). A viewer or
``ros2 topic echo`` started during a run is such a participant. Each run here is
``experiment`` of config/<config>.yaml on the wall clock; JOIN_AFTER s after its run has
started (its bag has grown past the header), a process starts one node that subscribes to
/joint_states for LISTEN s, as ``ros2 topic echo`` would, and counts the states it gets
(none: it did not join mid-run). Per run: the plant's longest gap between two commands
(command_gap_max_ms), and the outcome; the logs and the bag of a run that halted or failed
are kept (--keep). Two transports, each for --runs runs:

* shared memory and UDP: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, as the tests run;
  rmw_fastrtps then sets both transports itself;
* UDP only: the ROS default range (SUBNET) with ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` for
  every process. Discovery then goes out on the network too; the domain is the harness's own.

Also how many shared-memory ports a run had open (new /dev/shm/fastdds_port* files when the
viewer came), and a bare Python loop's late 1 ms ticks, the machine's timing floor in the same run.
"""
import argparse
import math
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchmark_wall_clock import (  # noqa: E402
    HALTED,
    add_keep,
    experiment,
    keep_run,
    longest_gap,
    outcome,
    plant_figures,
    print_failures,
    print_machine,
    wall_clock_params,
)

from ros_harness import ENV  # noqa: E402
from shared_memory import SHM  # noqa: E402

JOIN_AFTER = 2.0    # s after the run has started: its first chunk is in the bag
STARTED = 4096      # bytes of bag: past its header, the first chunk of the states is written
START_LIMIT = 60.0  # s experiment waits for its nodes; a run not started by then is not joined
LISTEN = 5.0        # s the joiner listens: under load its discovery alone took over 2 s
STALL = 0.15        # s: a gap this long is no host's hiccup here (those are 20-40 ms)
TRANSPORTS = {
    "shared memory and UDP": {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"},
    "UDP only": {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"},
}
JOINER = f"""
import time
import rclpy
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node("late_viewer")
states = []
node.create_subscription(JointState, "/joint_states", states.append, 10)
end = time.monotonic() + {LISTEN}
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
print(len(states))
node.destroy_node()
rclpy.shutdown()
"""


def shared_memory_ports() -> set[str]:
    return {name for name in os.listdir(SHM) if name.startswith("fastdds_port")}


def bag_size(output: Path) -> int:
    """Return the bytes the run in ``output`` has recorded so far."""
    return sum(f.stat().st_size for f in (output / "bag").glob("*.mcap"))


def joined_run(params: Path, seconds: float, output: Path, env: dict, keep: Path) -> dict:
    """One recorded run that a late viewer joins: the plant's longest command gap, the outcome.

    Also how many shared-memory ports the run's processes had open when the viewer came. A
    run that did not end well leaves its logs and bag in ``keep``.
    """
    before, seen = shared_memory_ports(), {}

    def join():
        # The start takes 2-4 s on the quiet host and up to ten under load: a joiner at a
        # fixed time came before the run in most loaded runs.
        end = time.monotonic() + START_LIMIT
        while bag_size(output) < STARTED:
            if time.monotonic() > end:
                seen.update(ports=0, states=0)
                return
            time.sleep(0.1)
        time.sleep(JOIN_AFTER)
        seen["ports"] = len(shared_memory_ports() - before)
        joiner = subprocess.run([sys.executable, "-c", JOINER], env={**ENV, **env},
                                capture_output=True, text=True, timeout=60)
        seen["states"] = int(joiner.stdout.split()[-1]) if joiner.returncode == 0 else -1
    code, reason = experiment(params, seconds, output, env, meanwhile=join)
    gap = longest_gap(plant_figures(output)) if code in (0, HALTED) else float("nan")
    if code:
        reason += keep_run(output, keep)
    return {"outcome": outcome(code), "gap": gap, "reason": reason, **seen}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=15, help="runs of each transport")
    parser.add_argument("--seconds", type=float, default=10.0, help="length of each run, s")
    parser.add_argument("--config", default="case3", help="config/<config>.yaml")
    add_keep(parser, "bench-join")
    args = parser.parse_args()
    print_machine()
    started = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        params = wall_clock_params(args.config, Path(tmp) / f"{args.config}.yaml")
        for transport, settings in TRANSPORTS.items():
            names = [f"{transport.replace(' ', '_')}-{i}" for i in range(args.runs)]
            runs = [joined_run(params, args.seconds, Path(tmp) / name, settings, args.keep / name)
                    for name in names]
            joined = [r for r in runs if r["states"] > 0]
            stalled = [r for r in joined if r["gap"] >= STALL]
            gaps = [r["gap"] for r in joined if not math.isnan(r["gap"])]
            print(f"  {transport}: longest command gap of each run, ms (states the joiner got): "
                  + " ".join(f"{r['gap'] * 1e3:.0f} ({r['states']})" for r in runs))
            print_failures(transport, runs)
            print(f"{transport}: {len(runs)} runs, {len(joined)} joined mid-run, "
                  f"{len(stalled)} of those with a command gap >= {STALL * 1e3:.0f} ms, "
                  f"{sum(r['outcome'] == 'halted' for r in joined)} halted; longest gap median "
                  f"{statistics.median(gaps) * 1e3 if gaps else float('nan'):.0f} ms, max "
                  f"{max(gaps, default=float('nan')) * 1e3:.0f} ms; shared-memory ports "
                  f"open mid-run: {max(r['ports'] for r in runs)} at most", flush=True)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; "
          f"{time.monotonic() - started:.0f} s in all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
