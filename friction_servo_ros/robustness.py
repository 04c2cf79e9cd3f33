# SPDX-License-Identifier: Apache-2.0
"""Robustness over plant uncertainty: every law of a study on the same sampled plants.

A study file (config/robustness.yaml) names the laws (each a --params-file, as the nodes take),
the uncertain plant parameters with their distributions, the number of samples and their design
(a seeded Sobol or Latin-hypercube design of scipy.stats.qmc), the reference, duration and rate.
The plants are drawn once; every law runs on every plant. The work is cut into batches, each a
range of plants for one law and one compiled call of the core (``simulate`` on a sequence of
plants), so a batch gives the rows that running each plant alone would give, bit for bit.

This module has no ROS and no Dask in it: ``run_batch`` is what a worker calls, ``Results`` is
the Parquet dataset of finished batches under DIR/results/ that makes a killed study resumable,
and ``summary`` is the per-law table. commands/robustness.py spreads the batches over Dask.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import hashlib
import json
import math
import os
from pathlib import Path
import warnings

import numpy as np
import yaml

from . import parameters
from .core.closed_loop import simulate
from .core.jit import set_threads
from .core.metrics import run_metrics
from .resources import config_file
from .study import lay_out

DISTRIBUTIONS = ("uniform", "log-uniform", "normal")
DESIGNS = ("sobol", "lhs")
# What may be uncertain: the axis itself, its drift, the disturbance and the sensor noise; not
# how the node runs (rate, topics, timeouts) nor the seeds, which are the same for every plant
# so that the laws meet the same disturbance and noise signals.
UNCERTAIN_GROUPS = ("mass", "friction.", "drift.", "disturbance.", "noise.")
BATCH_SIZE = 64                 # plants per batch at most
BATCH_MEMORY = 128 * 2 ** 20    # bytes of a batch's sampled signals at most: the RBF case at
                                # 5 kHz keeps ~26 plants a batch, case 3 at 1 kHz the full 64
METRICS = ("rms_e", "max_abs_e", "rms_e_last1s", "max_abs_e_last1s", "max_abs_u", "rms_u")
RESULTS = "results"
STUDY_RECORD = "study.json"     # the resolved study a results folder belongs to


@dataclass(frozen=True)
class Uncertain:
    """One uncertain plant parameter, uniform, log-uniform or normal.

    Uniform or log-uniform on [low, high], or normal with ``mean`` and ``std``, truncated to
    [low, high] where they are given.
    """

    name: str
    distribution: str
    low: float = -math.inf
    high: float = math.inf
    mean: float = 0.0
    std: float = 0.0

    def __post_init__(self):
        table = {p.name: p for p in parameters.PLANT}
        p = table.get(self.name)
        if p is None or p.type != parameters.DOUBLE or not self.name.startswith(UNCERTAIN_GROUPS):
            allowed = [q.name for q in parameters.PLANT
                       if q.type == parameters.DOUBLE and q.name.startswith(UNCERTAIN_GROUPS)]
            raise ValueError(
                f"{self.name!r} cannot be uncertain; choose from {', '.join(allowed)}"
            )
        if self.distribution not in DISTRIBUTIONS:
            raise ValueError(
                f"{self.name}: unknown distribution {self.distribution!r}; choose one "
                f"of {', '.join(DISTRIBUTIONS)}"
            )
        bounded = math.isfinite(self.low) and math.isfinite(self.high)
        if self.distribution != "normal" and not bounded:
            raise ValueError(f"{self.name}: a {self.distribution} distribution needs low and high")
        if not self.low < self.high:
            raise ValueError(f"{self.name}: need low < high, got [{self.low}, {self.high}]")
        if self.distribution == "log-uniform" and not self.low > 0:
            raise ValueError(
                f"{self.name}: a log-uniform distribution needs low > 0, got {self.low}"
            )
        if self.distribution == "normal":
            if not (self.std > 0 and math.isfinite(self.mean) and math.isfinite(self.std)):
                raise ValueError(
                    f"{self.name}: a normal distribution needs a finite mean and std > 0"
                )
            if not self.low < self.mean < self.high:
                raise ValueError(f"{self.name}: the mean {self.mean} must lie inside its bounds")
        # every value drawn lies in [low, high]: those must be values the plant takes
        for bound in (self.low, self.high):
            if math.isfinite(bound):
                try:
                    p.check(bound)
                except ValueError as error:
                    raise ValueError(f"a bound of the uncertain {error}") from None
            elif p.range_text():
                raise ValueError(f"{self.name}: give low and high within {p.range_text()}; "
                                 f"an unbounded normal leaves the parameter's range")

    def values(self, unit: np.ndarray) -> np.ndarray:
        """Return the samples of unit-interval design points ``unit`` (inverse CDF)."""
        if self.distribution == "uniform":
            return self.low + (self.high - self.low) * unit
        if self.distribution == "log-uniform":
            return np.exp(math.log(self.low) + (math.log(self.high) - math.log(self.low)) * unit)
        from scipy.stats import truncnorm
        a, b = (self.low - self.mean) / self.std, (self.high - self.mean) / self.std
        return truncnorm.ppf(unit, a, b, loc=self.mean, scale=self.std)


@dataclass(frozen=True)
class Law:
    """One law of the study: its name and the node parameter values of its --params-file.

    They are read when the study is loaded, so a worker on another machine needs no files.
    """

    name: str
    controller: dict
    rate: float
    source: str                 # where the values came from, for the report


@dataclass(frozen=True)
class Batch:
    law_index: int              # into the study's laws
    start: int                  # plants [start, stop)
    stop: int

    def file_name(self, study: RobustnessStudy) -> str:
        return f"{study.laws[self.law_index].name}-{self.start:07d}-{self.stop:07d}.parquet"


@dataclass(frozen=True)
class RobustnessStudy:
    laws: tuple[Law, ...]
    uncertain: tuple[Uncertain, ...]
    samples: int
    design: str = "sobol"
    seed: int = 0
    duration: float = 5.0
    plant: dict = field(default_factory=dict)        # the fixed plant values
    trajectory: dict = field(default_factory=dict)
    batch_size: int = BATCH_SIZE

    def __post_init__(self):
        if self.design not in DESIGNS:
            raise ValueError(f"unknown design {self.design!r}; choose one of {', '.join(DESIGNS)}")
        if not self.samples >= 1 or not self.batch_size >= 1 or not self.duration > 0:
            raise ValueError("samples and batch_size must be >= 1 and duration > 0")
        if not self.laws or not self.uncertain:
            raise ValueError(
                "a robustness study needs at least one law and one uncertain parameter"
            )
        names = [u.name for u in self.uncertain]
        for kind, items in (
            ("law", [law.name for law in self.laws]),
            ("uncertain parameter", names),
        ):
            if len(set(items)) != len(items):
                raise ValueError(f"each {kind} appears once, got {items}")

    def design_points(self) -> np.ndarray:
        """Return (samples, parameters) points in the unit cube, the same for every call."""
        from scipy.stats import qmc
        d = len(self.uncertain)
        if self.design == "lhs":
            return qmc.LatinHypercube(d, seed=self.seed).random(self.samples)
        # Sobol points balance best in powers of two: draw the next one and keep the first n,
        # which is the same sequence as drawing n (scipy warns about the latter only).
        points = qmc.Sobol(d, scramble=True, seed=self.seed).random_base2(
            max(0, math.ceil(math.log2(self.samples))))
        return points[:self.samples]

    def samples_table(self) -> dict[str, np.ndarray]:
        """{parameter: (samples,) values} of the sampled plants."""
        unit = self.design_points()
        return {u.name: u.values(unit[:, j]) for j, u in enumerate(self.uncertain)}

    def plant_values(self, drawn: dict[str, float]) -> dict:
        return {**self.plant, **drawn}

    def batches(self) -> list[Batch]:
        """Every (law, range of plants), law after law; their sizes depend on the study only."""
        out = []
        for i, law in enumerate(self.laws):
            # per sample and plant: the disturbance's sub-steps, the noise, state and law outputs
            substeps = parameters.plant_config(self.plant).substeps(1.0 / law.rate)
            entry = 8 * round(self.duration * law.rate) * (substeps + 15)
            size = max(1, min(self.batch_size, BATCH_MEMORY // entry))
            out += [Batch(i, start, min(start + size, self.samples))
                    for start in range(0, self.samples, size)]
        return out

    def runs(self) -> int:
        return self.samples * len(self.laws)

    def fingerprint(self) -> str:
        """Return a digest of everything that decides the rows: one study, one digest."""
        return hashlib.sha256(json.dumps(self.record(), sort_keys=True).encode()).hexdigest()[:16]

    def record(self) -> dict:
        return {"laws": [{"law": law.name, "controller": law.controller, "rate": law.rate}
                         for law in self.laws],
                "uncertain": [vars(u) | {"low": _json_number(u.low), "high": _json_number(u.high)}
                              for u in self.uncertain],
                "samples": self.samples, "design": self.design, "seed": self.seed,
                "duration": self.duration, "plant": self.plant, "trajectory": self.trajectory,
                "batch_size": self.batch_size}


def _json_number(x: float):
    return x if math.isfinite(x) else None


def _laws(entries, plant: dict, rate: float | None, every: dict) -> tuple[Law, ...]:
    """Return the laws of a study file's ``laws`` list: each {law, params[, model][, set]}.

    ``model: nominal`` gives a model-based law the nominal plant's axis (a perfect
    identification), ``model: PATH`` an identified.yaml; ``every`` (the file's ``controller``)
    and then ``set`` change controller values.
    """
    laws = []
    controller_defaults = parameters.defaults(parameters.CONTROLLER)
    for entry in entries:
        unknown = set(entry) - {"law", "params", "model", "set"}
        if unknown:
            raise ValueError(f"a law has law, params, model and set, not {sorted(unknown)}")
        path = config_file(entry["params"])
        values = parameters.load_params_file(path)
        common = {p.name for p in parameters.COMMON}     # /** values reach every node
        if set(values.get("plant", {})) - common:
            raise ValueError(f"{path} sets plant parameters; the robustness study's plant is "
                             "its own (the 'plant' key and the uncertain parameters)")
        controller = dict(values.get("controller", {}))
        model = entry.get("model")
        if model == "nominal":
            axis = {**parameters.defaults(parameters.PLANT), **plant}
            controller.update({k: v for k, v in axis.items()
                               if k == "mass" or k.startswith("friction.")})
        elif model is not None:
            identified = parameters.load_params_file(config_file(str(model)))["controller"]
            controller.update(identified)
        controller.update(parameters.coerce(parameters.CONTROLLER, every))
        controller.update(parameters.coerce(parameters.CONTROLLER, entry.get("set") or {}))
        parameters.validate(parameters.CONTROLLER, controller)
        parameters.controller(controller)          # a law that cannot be built fails here
        law_rate = float(rate or controller.get("rate", controller_defaults["rate"]))
        laws.append(Law(str(entry["law"]), controller, law_rate, str(path)))
    return tuple(laws)


def _uncertain(mapping) -> tuple[Uncertain, ...]:
    out = []
    for name, spec in (mapping or {}).items():
        spec = dict(spec or {})
        unknown = set(spec) - {"distribution", "low", "high", "mean", "std"}
        if unknown:
            raise ValueError(f"{name}: a distribution has distribution, low, high, mean and std, "
                             f"not {sorted(unknown)}")
        numbers = {k: float(v) for k, v in spec.items() if k != "distribution"}
        out.append(Uncertain(str(name), str(spec.get("distribution")), **numbers))
    return tuple(out)


def load_study(path=None, samples: int | None = None) -> RobustnessStudy:
    """Load a robustness study file (config/robustness.yaml by default).

    ``samples`` overrides its number of samples. Every mistake is a ValueError naming the file
    and the reason.
    """
    path = config_file(path or "robustness.yaml")
    try:
        document = yaml.safe_load(path.read_text())
        if not isinstance(document, dict):
            raise ValueError("not a mapping")
        unknown = set(document) - {"laws", "uncertain", "samples", "design", "seed", "duration",
                                   "rate", "plant", "trajectory", "batch_size", "controller"}
        if unknown:
            raise ValueError(f"unknown keys {sorted(unknown)}")
        plant = parameters.coerce(parameters.PLANT, document.get("plant") or {})
        parameters.validate(parameters.PLANT, plant)
        trajectory = parameters.coerce(parameters.TRAJECTORY, document.get("trajectory") or {})
        parameters.validate(parameters.TRAJECTORY, trajectory)
        parameters.trajectory(trajectory)
        study = RobustnessStudy(
            laws=_laws(document.get("laws") or [], plant, document.get("rate"),
                       document.get("controller") or {}),
            uncertain=_uncertain(document.get("uncertain")),
            samples=int(samples if samples is not None else document.get("samples", 1000)),
            design=str(document.get("design", "sobol")), seed=int(document.get("seed", 0)),
            duration=float(document.get("duration", 5.0)), plant=plant, trajectory=trajectory,
            batch_size=int(document.get("batch_size", BATCH_SIZE)))
        for name, column in study.samples_table().items():   # the extremes build a plant
            parameters.plant_config(study.plant_values({name: float(column.min())}))
        return study
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError) as error:
        raise ValueError(f"bad robustness study {path}: {error!r}") from error
    except ValueError as error:
        raise ValueError(f"bad robustness study {path}: {error}") from error


def batch_samples(samples: dict[str, np.ndarray], batch: Batch) -> dict[str, np.ndarray]:
    """Return the batch's plants out of the study's ``samples_table()``."""
    return {name: column[batch.start:batch.stop] for name, column in samples.items()}


def run_batch(study: RobustnessStudy, batch: Batch, threads: int | None = None,
              drawn: dict[str, np.ndarray] | None = None):
    """Return the rows of one batch as a pyarrow Table: per plant, its values and metrics.

    What a worker runs; the whole batch is one call of the compiled loop, on ``threads``
    threads (default: numba's, every core). ``drawn`` is the batch's ``batch_samples``, which a
    caller running many batches draws once for the study; without it the design is drawn here.
    """
    import pyarrow as pa
    if threads is not None:
        set_threads(threads)
    law = study.laws[batch.law_index]
    if drawn is None:
        drawn = batch_samples(study.samples_table(), batch)
    plants = [
        parameters.plant_config(study.plant_values({k: float(v[i]) for k, v in drawn.items()}))
        for i in range(batch.stop - batch.start)
    ]
    controller, regressor = parameters.controller(law.controller)
    reference = parameters.trajectory(study.trajectory)
    run = simulate(plants, controller, regressor, reference, study.duration, law.rate,
                   keep_theta=False)
    records = [run_metrics(run, b) for b in range(len(plants))]
    columns = {"law": pa.array([law.name] * len(plants), pa.string()),
               "sample": pa.array(np.arange(batch.start, batch.stop), pa.int64()),
               **{name: pa.array(values, pa.float64()) for name, values in drawn.items()},
               **{m: pa.array([r[m] for r in records], pa.float64()) for m in METRICS},
               "m_hat_final": pa.array([r["theta_final"][0] for r in records], pa.float64()),
               "diverged": pa.array([r["diverged"] for r in records], pa.bool_())}
    return pa.table(columns)


class Results:
    """The finished batches of a study under DIR/results/, one Parquet file each.

    A file is written under a hidden name and renamed when complete, so a killed study leaves
    only whole files (pyarrow.dataset skips names starting with a dot). DIR/study.json records
    which study the folder belongs to; another study there is refused rather than mixed in.
    """

    def __init__(self, study: RobustnessStudy, directory):
        self.study = study
        self.directory = Path(directory)
        self.folder = self.directory / RESULTS
        self.folder.mkdir(parents=True, exist_ok=True)
        record = self.directory / STUDY_RECORD
        mine = {"fingerprint": study.fingerprint(), "study": study.record()}
        if record.exists():
            try:
                theirs = json.loads(record.read_text()).get("fingerprint")
            except (OSError, ValueError) as error:
                raise ValueError(
                    f"{record} is unreadable ({error}); give another --output"
                ) from error
            if theirs != mine["fingerprint"]:
                raise ValueError(f"{self.directory} holds the results of another study "
                                 f"(fingerprint {theirs}, this one {mine['fingerprint']}); "
                                 "give another --output")
        else:
            record.write_text(json.dumps(mine, indent=1))

    def path(self, batch: Batch) -> Path:
        return self.folder / batch.file_name(self.study)

    def done(self, batch: Batch) -> bool:
        """Whether the batch's file is there and whole (its footer says the right row count)."""
        import pyarrow.parquet as pq
        path = self.path(batch)
        if not path.exists():
            return False
        try:
            return pq.read_metadata(path).num_rows == batch.stop - batch.start
        except (OSError, ValueError) as error:   # pyarrow's ArrowInvalid is a ValueError
            warnings.warn(f"{path} is damaged ({error}); its batch runs again", stacklevel=2)
            return False

    def missing(self) -> list[Batch]:
        return [batch for batch in self.study.batches() if not self.done(batch)]

    def write(self, batch: Batch, table) -> Path:
        import pyarrow.parquet as pq
        path = self.path(batch)
        partial = path.with_name("." + path.name + ".partial")
        pq.write_table(table, partial)
        os.replace(partial, path)
        return path

    def table(self):
        """Every finished row, one pyarrow Table sorted by law (study order) and sample."""
        import pyarrow.dataset as ds
        table = ds.dataset(self.folder, format="parquet").to_table()
        order = {law.name: i for i, law in enumerate(self.study.laws)}
        keys = np.array([order[name] for name in table.column("law").to_pylist()]) * (
            self.study.samples + 1) + table.column("sample").to_numpy()
        return table.take(np.argsort(keys, kind="stable"))


SUMMARY_COLUMNS = [
    ("law", "law", "{}"),
    ("runs", "runs", "{:d}"),
    ("median_rms_e", "median RMS e last 1 s", "{:.3e}"),
    ("p95_rms_e", "p95 RMS e last 1 s", "{:.3e}"),
    ("max_rms_e", "max RMS e last 1 s", "{:.3e}"),
    ("p95_max_abs_u", "p95 max|u|", "{:.1f}"),
    ("max_abs_u", "max max|u|", "{:.1f}"),
    ("diverged", "diverged", "{:.2%}"),
]


def summary(study: RobustnessStudy, table) -> list[dict]:
    """Summarise each law over the runs that stayed bounded, and count those that diverged.

    Per law: the RMS e over the last second (median, p95, max) and max|u| (p95, max) over the
    bounded runs, and the fraction that diverged.
    """
    laws = np.array(table.column("law").to_pylist())
    diverged = table.column("diverged").to_numpy(zero_copy_only=False)
    out = []
    for law in study.laws:
        mine = laws == law.name
        bounded = mine & ~diverged
        e = table.column("rms_e_last1s").to_numpy()[bounded]
        u = table.column("max_abs_u").to_numpy()[bounded]
        def stat(values, function):
            return float(function(values)) if values.size else math.nan
        out.append(
            {
                "law": law.name,
                "runs": int(mine.sum()),
                "median_rms_e": stat(e, np.median),
                "p95_rms_e": stat(e, lambda a: np.quantile(a, 0.95)),
                "max_rms_e": stat(e, np.max),
                "p95_max_abs_u": stat(u, lambda a: np.quantile(a, 0.95)),
                "max_abs_u": stat(u, np.max),
                "diverged": float(diverged[mine].mean()) if mine.any() else math.nan,
            }
        )
    return out


def format_summary(rows: list[dict], markdown: bool = False) -> str:
    cells = [[title for _, title, _ in SUMMARY_COLUMNS]] + [
        [fmt.format(row[key]) for key, _, fmt in SUMMARY_COLUMNS] for row in rows]
    return lay_out(cells, markdown)


def figures(study: RobustnessStudy, table, directory) -> list[Path]:
    """Draw per law RMS e (last second) against each parameter, and the CDFs overlaid.

    The CDF of RMS e has every law overlaid. Diverged runs are drawn in red at the top of each
    panel.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    directory = Path(directory)
    laws = np.array(table.column("law").to_pylist())
    e_all = table.column("rms_e_last1s").to_numpy()
    diverged_all = table.column("diverged").to_numpy(zero_copy_only=False)
    written = []
    fig_cdf, ax_cdf = plt.subplots(figsize=(9, 4.5))
    for law in study.laws:
        mine = laws == law.name
        e, diverged = e_all[mine], diverged_all[mine]
        n = len(study.uncertain)
        columns = min(n, 4)
        rows = math.ceil(n / columns)
        fig, axes = plt.subplots(rows, columns, figsize=(3.2 * columns, 2.6 * rows), squeeze=False,
                                 sharey=True)
        top = np.max(e[~diverged]) * 2 if np.any(~diverged) else 1.0
        for ax, u in zip(axes.flat, study.uncertain):
            values = table.column(u.name).to_numpy()[mine]
            ax.scatter(values[~diverged], e[~diverged], s=3, alpha=0.5)
            if diverged.any():
                ax.scatter(values[diverged], np.full(diverged.sum(), top), s=6, c="red",
                           label="diverged")
            ax.set_yscale("log")
            if u.distribution == "log-uniform":
                ax.set_xscale("log")
                ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())   # no overlaps
            ax.set_xlabel(u.name)
        for ax in axes.flat[n:]:
            ax.set_visible(False)
        for ax in axes[:, 0]:
            ax.set_ylabel("RMS e, last 1 s [m]")
        fig.suptitle(f"{law.name}: RMS e over {int(mine.sum())} sampled plants")
        fig.tight_layout()
        written.append(directory / f"rms_e-{law.name}.png")
        fig.savefig(written[-1], dpi=100)
        plt.close(fig)
        bounded = np.sort(e[~diverged])
        if bounded.size:
            ax_cdf.step(bounded, np.arange(1, bounded.size + 1) / max(e.size, 1), where="post",
                        label=f"{law.name} ({diverged.mean():.0%} diverged)")
    ax_cdf.set_xscale("log")
    ax_cdf.set_xlabel("RMS e over the last second [m]")
    ax_cdf.set_ylabel("fraction of plants")
    ax_cdf.set_title("CDF of the tracking error over the sampled plants")
    ax_cdf.grid(True, which="both", alpha=0.3)
    ax_cdf.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))   # beside the curves
    fig_cdf.tight_layout()
    written.append(directory / "rms_e_cdf.png")
    fig_cdf.savefig(written[-1], dpi=110)
    plt.close(fig_cdf)
    return written


def report(study: RobustnessStudy, rows: list[dict], figure_paths, timing: str) -> str:
    """report.md: what was sampled, the summary per law, the figures."""
    def bounds(u):
        if u.distribution == "normal":
            return f"normal(mean {u.mean:g}, std {u.std:g}) on [{u.low:g}, {u.high:g}]"
        return f"{u.distribution} on [{u.low:g}, {u.high:g}]"

    lines = [
        f"# Robustness over plant uncertainty ({study.samples} plants x {len(study.laws)} laws)",
        "",
        f"Each law ran {study.duration:g} s of the study's reference on the same "
        f"{study.samples} plants, drawn by a seeded {study.design} design (seed {study.seed}).",
        "",
        "| parameter | distribution |",
        "|---|---|",
        *[f"| {u.name} | {bounds(u)} |" for u in study.uncertain],
        "",
        "Laws: "
        + ", ".join(f"{law.name} ({Path(law.source).name}, {law.rate:g} Hz)" for law in study.laws)
        + ".",
        "",
        "## Summary",
        "",
        "RMS e and max|u| are over the runs that stayed bounded; a run diverged when |e| "
        "reached the core's divergence limit or a value was not finite.",
        "",
        format_summary(rows, markdown=True),
        "",
        timing,
        "",
        "## Figures",
        "",
    ]
    lines += [f"![{Path(p).stem}]({Path(p).name})" for p in figure_paths]
    lines += [
        "",
        f"The rows: `{RESULTS}/` (Parquet, one file per batch; "
        "`pyarrow.dataset.dataset(path)` or `pandas.read_parquet(path)` opens them as one table).",
        "",
    ]
    return "\n".join(lines)
