# SPDX-License-Identifier: Apache-2.0
"""The robustness study: sampled plants, Dask batches equal to the serial run, and more.

A killed study is resumed, and every bad input is refused with its reason.
"""
import os
from pathlib import Path
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pyarrow.dataset as ds
import pytest
import yaml

from friction_servo_ros import parameters
from friction_servo_ros import robustness as R
from friction_servo_ros.commands.robustness import main
from friction_servo_ros.core.closed_loop import simulate
from friction_servo_ros.core.metrics import tracking_metrics

CONFIG = Path(__file__).resolve().parents[1] / "config"
# Short runs, few plants: the point is the bookkeeping, and the colcon suite runs without numba.
SMALL = {
    "samples": 10, "design": "sobol", "seed": 3, "duration": 0.2, "batch_size": 3,
    "uncertain": {"mass": {"distribution": "uniform", "low": 0.7, "high": 1.5},
                  "friction.sigma0": {"distribution": "log-uniform", "low": 3e4, "high": 3e5},
                  "disturbance.amplitude": {"distribution": "normal", "mean": 0.0, "std": 0.3,
                                            "low": -0.5, "high": 0.5}},
    "laws": [{"law": "case3", "params": str(CONFIG / "case3.yaml")},
             {"law": "static_feedforward", "params": str(CONFIG / "static_feedforward.yaml"),
              "model": "nominal", "set": {"k1": 80.0}}],
}


def study_file(tmp_path, **changes) -> Path:
    path = tmp_path / f"study-{len(list(tmp_path.glob('study-*')))}.yaml"
    path.write_text(yaml.safe_dump({**SMALL, **changes}))
    return path


def rows(output: Path) -> list[dict]:
    return R.Results(R.load_study(output / "in.yaml"), output).table().to_pylist()


def run(tmp_path, name: str, *args, **changes) -> Path:
    output = tmp_path / name
    output.mkdir()
    (output / "in.yaml").write_text(study_file(tmp_path, **changes).read_text())
    assert main([str(output / "in.yaml"), "--output", str(output), *args]) == 0
    return output


def test_the_plants_are_seeded_within_their_bounds_and_the_same_for_every_law(tmp_path):
    study = R.load_study(study_file(tmp_path, samples=256))
    drawn = study.samples_table()
    again = R.load_study(study_file(tmp_path, samples=256)).samples_table()
    for name, values in drawn.items():
        np.testing.assert_array_equal(values, again[name])
    assert 0.7 <= drawn["mass"].min() and drawn["mass"].max() <= 1.5
    assert abs(np.mean(drawn["mass"]) - 1.1) < 0.01                  # Sobol: even coverage
    # log-uniform: its median is the geometric mean of the bounds
    assert np.median(drawn["friction.sigma0"]) == pytest.approx(np.sqrt(3e4 * 3e5), rel=0.03)
    d = drawn["disturbance.amplitude"]
    assert -0.5 <= d.min() and d.max() <= 0.5 and np.std(d) == pytest.approx(0.25, rel=0.1)
    # a Latin hypercube has one point in each of n strata of every parameter
    lhs = R.load_study(study_file(tmp_path, design="lhs", samples=50)).design_points()
    for column in lhs.T:
        assert sorted(np.floor(column * 50).astype(int)) == list(range(50))
    # every law gets every plant, in batches no larger than asked
    batches = study.batches()
    for law in range(len(study.laws)):
        covered = [i for b in batches if b.law_index == law for i in range(b.start, b.stop)]
        assert covered == list(range(256))
    assert max(b.stop - b.start for b in batches) == 3


def test_a_row_is_its_plant_run_alone(tmp_path):
    study = R.load_study(study_file(tmp_path))
    batch = study.batches()[1]                     # plants 3..5 of case 3
    table = R.run_batch(study, batch).to_pylist()
    drawn = study.samples_table()
    controller, regressor = parameters.controller(study.laws[0].controller)
    for row in table:
        i = row["sample"]
        plant = parameters.plant_config({name: float(drawn[name][i]) for name in drawn})
        alone = simulate(plant, controller, regressor, parameters.trajectory({}), 0.2, 1000.0)
        expected = tracking_metrics(alone.t, alone.e[:, 0], alone.u[:, 0], alone.theta[:, 0],
                                    alone.diverged[0])
        assert {m: row[m] for m in R.METRICS} == {m: expected[m] for m in R.METRICS}
        assert row["mass"] == drawn["mass"][i] and row["law"] == "case3"
    assert [row["sample"] for row in table] == [3, 4, 5]
    # the command draws the design once and hands each batch its plants: the same rows
    assert R.run_batch(study, batch, drawn=R.batch_samples(drawn, batch)).to_pylist() == table


def test_two_dask_workers_give_the_serial_rows_and_the_report(tmp_path, capsys):
    serial = run(tmp_path, "serial", "--workers", "0")
    cluster = run(tmp_path, "cluster", "--workers", "2")
    err = capsys.readouterr().err
    assert "20/20 runs" in err and "runs/s" in err
    assert rows(serial) == rows(cluster)
    table = ds.dataset(cluster / "results", format="parquet").to_table()   # one dataset
    assert table.num_rows == 20 and len(list((cluster / "results").glob("*.parquet"))) == 8
    assert not table.column("diverged").to_numpy(zero_copy_only=False).any()
    report = (cluster / "report.md").read_text()
    assert "| case3 | 10 |" in report and "a LocalCluster of 2 workers" in report
    for figure in ("rms_e_cdf.png", "rms_e-case3.png", "rms_e-static_feedforward.png"):
        assert (cluster / figure).stat().st_size > 10_000


def test_a_killed_study_resumes_with_only_the_missing_batches(tmp_path, capsys):
    # One plant a batch: enough batches for the kill to land in the middle.
    changes = {"samples": 40, "batch_size": 1}
    reference = run(tmp_path, "reference", "--workers", "0", **changes)
    output = tmp_path / "killed"
    output.mkdir()
    (output / "in.yaml").write_text(study_file(tmp_path, **changes).read_text())
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "friction_servo_ros.commands.robustness",
            str(output / "in.yaml"),
            "--output",
            str(output),
            "--workers",
            "1",
        ],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        # not the repository: python -m would import its source tree, whose numba cache may
        # be cold (or stale mid-edit), and compiling there has outlasted the deadline below
        cwd=tmp_path,
    )
    try:
        deadline = time.monotonic() + 120
        while not list((output / "results").glob("*.parquet")) and time.monotonic() < deadline:
            time.sleep(0.005)
    finally:
        os.killpg(process.pid, signal.SIGKILL)       # the command and its cluster's workers
        process.wait()
    kept = {p.name: p.stat().st_mtime_ns for p in (output / "results").glob("*.parquet")}
    assert 0 < len(kept) < 80
    capsys.readouterr()
    assert main([str(output / "in.yaml"), "--output", str(output), "--workers", "0"]) == 0
    err = capsys.readouterr().err
    assert f"{len(kept)} already done" in err and f"{80 - len(kept)}/{80 - len(kept)} runs" in err
    # nothing finished was lost or run again, and the whole equals an uninterrupted run
    assert all((output / "results" / name).stat().st_mtime_ns == t for name, t in kept.items())
    assert rows(output) == rows(reference)


def test_a_worker_that_dies_mid_batch_costs_a_retry_not_the_study(tmp_path):
    from distributed import Client, LocalCluster
    reference = run(tmp_path, "reference", "--workers", "0", samples=30, batch_size=1)
    output = tmp_path / "cluster"
    output.mkdir()
    (output / "in.yaml").write_text(study_file(tmp_path, samples=30, batch_size=1).read_text())
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        status = []
        study = threading.Thread(
            target=lambda: status.append(
                main(
                    [
                        str(output / "in.yaml"),
                        "--output",
                        str(output),
                        "--scheduler",
                        cluster.scheduler_address,
                    ]
                )
            )
        )
        study.start()
        killed = None
        deadline = time.monotonic() + 120
        while killed is None and study.is_alive() and time.monotonic() < deadline:
            busy = [w for w, tasks in client.processing().items() if tasks]
            if busy and list((output / "results").glob("*.parquet")):
                pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed = pid
            time.sleep(0.005)
        study.join(timeout=300)
    assert killed is not None and status == [0]
    assert rows(output) == rows(reference)


@pytest.mark.parametrize(
    "changes, reason",
    [
        (
            {"uncertain": {"friction.nope": {"distribution": "uniform", "low": 0, "high": 1}}},
            "'friction.nope' cannot be uncertain",
        ),
        (
            {"uncertain": {"rate": {"distribution": "uniform", "low": 1, "high": 2}}},
            "'rate' cannot be uncertain",
        ),
        (
            {"uncertain": {"mass": {"distribution": "cauchy", "low": 1, "high": 2}}},
            "unknown distribution 'cauchy'",
        ),
        (
            {"uncertain": {"mass": {"distribution": "uniform", "low": -1.0, "high": 2}}},
            "mass = -1.0 is outside (0, inf]",
        ),
        (
            {"uncertain": {"mass": {"distribution": "normal", "mean": 1.0, "std": 0.1}}},
            "an unbounded normal",
        ),
        (
            {"uncertain": {"mass": {"distribution": "uniform", "low": 2.0, "high": 1.0}}},
            "need low < high",
        ),
        (
            {"uncertain": {"mass": {"distribution": "log-uniform", "high": 1.0}}},
            "needs low and high",
        ),
        (
            {"uncertain": {"mass": {"distribution": "uniform", "low": 1, "high": 2, "mode": 1}}},
            "not ['mode']",
        ),
        ({"laws": [{"law": "x", "params": "no-such.yaml"}]}, "no-such.yaml"),
        (
            {"laws": [{"law": "x", "params": str(CONFIG / "case3.yaml"), "set": {"k1": -1.0}}]},
            "k1 = -1.0",
        ),
        ({"design": "grid"}, "unknown design 'grid'"),
        ({"samples": 0}, "samples and batch_size must be >= 1"),
        ({"sample": 10}, "unknown keys ['sample']"),
    ],
)
def test_a_bad_study_is_refused_with_its_reason_and_writes_nothing(
    tmp_path, capsys, changes, reason
):
    output = tmp_path / "out"
    assert main([str(study_file(tmp_path, **changes)), "--output", str(output)]) == 2
    err = capsys.readouterr().err
    assert "robustness: bad robustness study" in err and reason in err, err
    assert not output.exists()


def test_an_unreachable_scheduler_is_a_clear_error_within_seconds(tmp_path, capsys):
    with socket.socket() as s:         # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    start = time.monotonic()
    assert main([str(study_file(tmp_path)), "--output", str(tmp_path / "out"),
                 "--scheduler", f"tcp://127.0.0.1:{port}"]) == 2
    assert time.monotonic() - start < 15
    assert f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port}" in capsys.readouterr().err


def test_another_study_in_the_same_folder_is_refused_and_a_damaged_batch_runs_again(
    tmp_path, capsys
):
    output = run(tmp_path, "out", "--workers", "0")
    before = rows(output)
    assert (
        main([str(study_file(tmp_path, seed=4)), "--output", str(output), "--workers", "0"]) == 2
    )
    assert "holds the results of another study" in capsys.readouterr().err
    damaged = sorted((output / "results").glob("*.parquet"))[0]
    damaged.write_bytes(damaged.read_bytes()[:100])
    with pytest.warns(UserWarning, match="is damaged"):
        assert main([str(output / "in.yaml"), "--output", str(output), "--workers", "0"]) == 0
    assert "7 already done" in capsys.readouterr().err
    assert rows(output) == before
