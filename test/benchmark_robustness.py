# SPDX-License-Identifier: Apache-2.0
"""Throughput of the robustness study: in one process, and on 1 and 2 Dask workers.

The batched core runs in one process and on a Dask LocalCluster of 1 and 2 workers, measured in
one run (this machine is noisy: compare the ratios, not the absolute figures across runs).

    .venv/bin/python test/benchmark_robustness.py [--full]      (or: make bench-robustness)

For case 3 (1 kHz) and the RBF case (5 kHz) of config/robustness.yaml it prints runs/s, where
the time goes (the first call's compile or cache load, pickling the study and the rows, the
compute) and the 2-worker scaling. ``--full`` also times the target study: 10,000 plants x the
five section-4 laws (cases 1-4 and the RBF network) of 5 s at their default rates, on a
2-worker LocalCluster.
"""
import argparse
from dataclasses import replace
import os
from pathlib import Path
import pickle
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))

import benchmark_record  # noqa: E402

from friction_servo_ros import robustness as R  # noqa: E402
from friction_servo_ros.commands.robustness import dask_client, execute  # noqa: E402

SECTION_4 = ("case1", "case2", "case3", "case4", "nn")
# Whole batches only (64 and 39 plants at these rates), eight of each, so that two workers
# share the work evenly; some seconds of compute each in one process.
PLANTS = {"case3": 8 * 64, "nn": 8 * 39}


def only(study, law: str, samples: int):
    return replace(study, laws=tuple(x for x in study.laws if x.name == law), samples=samples)


def first_call_seconds(law: str) -> float:
    """Time a fresh process's first batch of one plant: what each new worker pays.

    numba's disk cache is warm after the first run of the package, so this is loading, not
    compiling.
    """
    script = (
        "import time; from dataclasses import replace; "
        "from friction_servo_ros import robustness as R;"
        "s = R.load_study(samples=1); "
        f"s = replace(s, laws=tuple(x for x in s.laws if x.name == {law!r}));"
        "t = time.perf_counter(); R.run_batch(s, s.batches()[0], 1); "
        "print(time.perf_counter() - t)"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], check=True, capture_output=True, text=True, cwd=ROOT
    )
    return float(out.stdout.strip())


def one_process(study) -> tuple[float, float]:
    """(runs/s, seconds) of every batch run here, one numba thread, after a warm-up batch."""
    R.run_batch(study, study.batches()[0], 1)
    start = time.perf_counter()
    samples = study.samples_table()                 # once, as the command draws them
    for batch in study.batches():
        R.run_batch(study, batch, 1, R.batch_samples(samples, batch))
    seconds = time.perf_counter() - start
    return study.samples / seconds, seconds


def on_cluster(study, workers: int) -> tuple[float, float, float]:
    """Return (runs/s, seconds, cluster start-up seconds) on a fresh LocalCluster.

    Each worker first runs a one-plant batch so that its cache load is not in the figure.
    """
    started = time.perf_counter()
    with dask_client(workers, None) as client:
        startup = time.perf_counter() - started
        warm = only(study, study.laws[0].name, 1)
        client.gather([client.submit(R.run_batch, warm, warm.batches()[0], 1, pure=False,
                                     workers=[w]) for w in client.scheduler_info()["workers"]])
        with tempfile.TemporaryDirectory() as folder:
            results = R.Results(study, folder)
            seconds, runs = execute_on(client, study, results)
    return runs / seconds, seconds, startup


def execute_on(client, study, results):
    """execute() without its own cluster: the same submission, on the warm client."""
    from distributed import as_completed
    start = time.perf_counter()
    samples = study.samples_table()
    futures = {client.submit(R.run_batch, study, b, 1, R.batch_samples(samples, b), pure=False): b
               for b in study.batches()}
    for future in as_completed(futures):
        results.write(futures[future], future.result())
    return time.perf_counter() - start, study.samples


def transfer(study) -> str:
    batch = study.batches()[0]
    task = (study, batch, 1, R.batch_samples(study.samples_table(), batch))   # as submitted
    table = R.run_batch(*task)
    start = time.perf_counter()
    for _ in range(20):
        pickle.loads(pickle.dumps(task))
        pickle.loads(pickle.dumps(table))
    per_batch = (time.perf_counter() - start) / 20
    return (f"task {len(pickle.dumps(task)) / 1024:.1f} KiB and rows "
            f"{len(pickle.dumps(table)) / 1024:.1f} KiB a batch of {batch.stop - batch.start}, "
            f"pickled and unpickled in {per_batch * 1e3:.2f} ms")


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--full", action="store_true", help="also time 10,000 plants x the five section-4 laws"
    )
    args = parser.parse_args()
    print(benchmark_record.header(), flush=True)
    print(f"machine: {os.cpu_count()} cores")
    study = R.load_study()
    for law, samples in PLANTS.items():
        s = only(study, law, samples)
        print(f"\n{law} ({s.laws[0].rate:g} Hz, {s.duration:g} s), {samples} plants in "
              f"{len(s.batches())} batches")
        first = first_call_seconds(law)
        rate0, seconds0 = one_process(s)
        print(f"  one process, 1 thread:  {rate0:7.1f} runs/s  ({seconds0:.2f} s compute, "
              f"{seconds0 / samples * 1e3:.2f} ms a run)")
        print(f"  first batch of a fresh process (cache load): {first:.2f} s")
        print(f"  transfer: {transfer(s)}")
        rates = {}
        for workers in (1, 2):
            rates[workers], seconds, startup = on_cluster(s, workers)
            print(
                f"  LocalCluster {workers} worker{'s' if workers > 1 else ' '}: "
                f"{rates[workers]:7.1f} runs/s  "
                f"({seconds:.2f} s; cluster start-up {startup:.2f} s, not counted)"
            )
        print(f"  2 workers / 1 worker: {rates[2] / rates[1]:.2f}x (efficiency "
              f"{rates[2] / rates[1] / 2:.0%}); 1 worker / one process: {rates[1] / rate0:.2f}")
    if args.full:
        full = replace(
            study, laws=tuple(x for x in study.laws if x.name in SECTION_4), samples=10_000
        )
        with tempfile.TemporaryDirectory() as folder:
            results = R.Results(full, folder)
            start = time.perf_counter()
            seconds, runs = execute(full, results, results.missing(), 2, None)
            total = time.perf_counter() - start
            rows = R.summary(full, results.table())
        print(f"\nfull study: {runs} runs ({full.samples} plants x {len(full.laws)} laws, "
              f"{full.duration:g} s each) on a 2-worker LocalCluster: {total:.0f} s "
              f"({total / 60:.1f} min, start-up included; {runs / seconds:.0f} runs/s)")
        print(R.format_summary(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
