# SPDX-License-Identifier: Apache-2.0
"""``robustness``: every law of a study on the same sampled plants, spread over Dask.

    robustness                          config/robustness.yaml on a LocalCluster, a worker a core
    robustness STUDY.yaml --samples N   another study, or another number of samples
    robustness --workers 0              in this process, no Dask
    robustness --scheduler tcp://HOST:8786
                                        on a running cluster (dask scheduler / dask worker)
    robustness --output DIR             where the results go; the same DIR again resumes a study
                                        that was stopped: only the missing batches run

Each finished batch is one Parquet file under DIR/results/; DIR/report.md has the summary per
law and the figures. The exit status is 2 with the reason for a bad study, an unreachable
scheduler or a batch that fails, 130 when interrupted; the finished batches stay either way.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys
import time

from ..robustness import (
    Results,
    batch_samples,
    figures,
    format_summary,
    load_study,
    report,
    run_batch,
    summary,
)
from .progress import Progress

CONNECT_TIMEOUT = 5.0   # s to reach a given scheduler before giving up
# A batch is retried this often after an exception in it; a batch whose worker died is
# rescheduled by Dask itself (distributed.scheduler.allowed-failures, 3 by default).
RETRIES = 2


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="robustness", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("study", nargs="?", default=None,
                        help="robustness study file (default: config/robustness.yaml)")
    parser.add_argument("--samples", type=int, default=None, help="number of sampled plants")
    parser.add_argument("--workers", type=int, default=None,
                        help="LocalCluster worker processes (default: one per core; 0: no Dask)")
    parser.add_argument(
        "--scheduler",
        default=None,
        help="address of a running Dask scheduler to use instead of a LocalCluster",
    )
    parser.add_argument("--output", default=None,
                        help="results directory (default: runs/robustness-<time>)")
    args = parser.parse_args(argv)
    if args.workers is not None and args.workers < 0:
        parser.error("--workers must be >= 0")
    if args.scheduler and args.workers is not None:
        parser.error("give --workers or --scheduler, not both")
    output = Path(args.output or Path("runs") / f"robustness-{time.strftime('%Y%m%d-%H%M%S')}")
    try:
        study = load_study(args.study, args.samples)
        results = Results(study, output)
        pending = results.missing()
        batches = len(study.batches())
        print(f"robustness: {study.samples} plants x {len(study.laws)} laws = {study.runs()} runs "
              f"in {batches} batches; {batches - len(pending)} already done in {output}",
              file=sys.stderr)
        workers = (os.cpu_count() or 1) if args.workers is None else args.workers
        elapsed, runs = execute(study, results, pending, workers, args.scheduler)
        table = results.table()
        rows = summary(study, table)
        where = f"Dask scheduler {args.scheduler}" if args.scheduler else (
            f"a LocalCluster of {workers} workers" if workers else "one process")
        timing = (f"This invocation ran {runs} runs in {elapsed:.1f} s on {where}"
                  + (f" ({runs / elapsed:.0f} runs/s)." if runs and elapsed > 0 else "."))
        written = figures(study, table, output)
        (output / "report.md").write_text(report(study, rows, written, timing))
    except KeyboardInterrupt:
        print(f"robustness: interrupted; the finished batches are in {output / 'results'}, "
              f"run again with --output {output} to finish", file=sys.stderr)
        return 130
    except (ValueError, OSError, RuntimeError) as error:
        print(f"robustness: {error}", file=sys.stderr)
        return 2
    print(format_summary(rows))
    print(f"report: {output / 'report.md'}", file=sys.stderr)
    return 0


def execute(study, results: Results, pending, workers: int, scheduler: str | None):
    """Run the pending batches, writing each as it finishes, with a progress bar.

    They run in this process (workers 0) or on Dask. Returns (seconds, runs).
    """
    total = sum(b.stop - b.start for b in pending)

    # The time left counts samples, not runs: an RBF run at 5 kHz is several of case 3's.
    def work(batch):
        return (batch.stop - batch.start) * study.laws[batch.law_index].rate
    total_work = sum(work(b) for b in pending)
    bar = Progress(total)
    start = time.monotonic()
    done = done_work = 0

    def finished(batch, table):
        nonlocal done, done_work
        results.write(batch, table)
        done += batch.stop - batch.start
        done_work += work(batch)
        elapsed = time.monotonic() - start
        left = elapsed * (total_work - done_work) / done_work
        bar.update(done, f"{done}/{total} runs, {done / elapsed:.0f} runs/s, {left:.0f} s left",
                   final=done == total)

    if not pending:
        return 0.0, 0
    samples = study.samples_table()      # drawn once, not once a batch
    if scheduler is None and workers == 0:
        for batch in pending:
            finished(batch, run_batch(study, batch, drawn=batch_samples(samples, batch)))
    else:
        with dask_client(workers, scheduler) as client:
            from distributed import as_completed
            futures = {client.submit(run_batch, study, batch, 1, batch_samples(samples, batch),
                                     retries=RETRIES, pure=False): batch
                       for batch in pending}
            for future in as_completed(futures):
                batch = futures[future]
                try:
                    table = future.result()
                except Exception as error:  # what the task raised, or KilledWorker
                    for other in futures:
                        other.cancel()
                    raise RuntimeError(
                        f"batch {batch.file_name(study)} failed: {error!r}"
                    ) from error
                finished(batch, table)
    return time.monotonic() - start, total


class dask_client:
    """A Client on the given scheduler, or on a LocalCluster it starts and stops.

    The cluster has ``workers`` processes of one thread each.
    """

    def __init__(self, workers: int, scheduler: str | None):
        self.workers, self.scheduler = workers, scheduler
        self.cluster = self.client = None

    def __enter__(self):
        import logging

        from distributed import Client, LocalCluster
        if self.scheduler:
            try:
                self.client = Client(self.scheduler, timeout=CONNECT_TIMEOUT)
            except (OSError, TimeoutError, ValueError, TypeError) as error:
                raise RuntimeError(f"cannot reach the Dask scheduler at {self.scheduler} within "
                                   f"{CONNECT_TIMEOUT:g} s: {error}") from error
            return self.client
        # Its workers' logs stay quiet: at shutdown they log heartbeat tracebacks of the closed
        # scheduler, and what a batch raises reaches us through its future anyway.
        self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                    dashboard_address=None, silence_logs=logging.CRITICAL)
        self.client = Client(self.cluster)
        return self.client

    def __exit__(self, *exc):
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        return False


if __name__ == "__main__":
    sys.exit(main())
