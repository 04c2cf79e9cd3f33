# SPDX-License-Identifier: Apache-2.0
"""Plant small bugs in a scratch copy of the package, one at a time, and run the ROS-free tests.

    .venv/bin/python test/mutants.py [--jobs 2] [--only NAME ...]        (or: make mutants)

Each mutant below is one deliberate slip of the kind a person makes (a sign, a dropped term, an
index, a parameter ignored), written as exact text replacements: a replacement that no longer
matches exactly once fails the run, so the list cannot go stale unnoticed. The copy gets its
own numba cache, so every mutant is compiled afresh. Prints, per mutant, the first test that
caught it or SURVIVED; exits 1 if any survived (or the unmutated copy fails).

Why a fixed list and not mutmut: mutmut 3 turns every function into a trampoline that picks a
mutant at run time, which numba cannot compile, so the kernels would have to run with the JIT
off. There the ROS-free suite took 47 s here (23 s compiled, compilation included), and nearly
every test runs the shared kernels, so each of the several hundred mutants mutmut would make of
core/ costs most of that: hours for a run. mutmut was not run here for that reason.
"""
from __future__ import annotations

import argparse
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
import os
from pathlib import Path
import re
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
# The ROS-free suite, as make test-fast runs it: every test not marked ``ros``.
ROS_FREE = ["-m", "not ros and not slow", str(ROOT / "test")]


@dataclass(frozen=True)
class Mutant:
    name: str
    file: str                             # under friction_servo_ros/
    replacements: tuple[tuple[str, str], ...]
    what: str


MUTANTS = [
    Mutant(
        "observer-correction-sign",
        "core/model_compensation.py",
        (("a = v + ko * r", "a = v - ko * r"),),
        "the observer's correction pushes the wrong way",
    ),
    Mutant(
        "feedforward-velocity-swapped",
        "core/model_compensation.py",
        (("v if compensation.measured else vd", "vd if compensation.measured else v"),),
        "the static feedforward at the other velocity than chosen",
    ),
    Mutant(
        "drift-ignored",
        "core/plant.py",
        (("out[FC] = c[FC] + fc_drift * t", "out[FC] = c[FC]"),),
        "the plant's fC drift ignored",
    ),
    Mutant(
        "sigma1-keeps-sigma2",
        "core/identification.py",
        (
            (
                'return 2.0 * self.mass * self.ring.decay_rate - self.lugre_source.values["fv"]',
                "return 2.0 * self.mass * self.ring.decay_rate",
            ),
        ),
        "sigma1 identified as the ring's whole damping, sigma2 included",
    ),
    Mutant(
        "plateau-settling-kept",
        "core/identification.py",
        (("first, last = w + j + 1 + int(settle * length)", "first, last = w + j + 1"),),
        "the plateaus' settling transient averaged in",
    ),
    Mutant(
        "disturbance-sign",
        "core/plant.py",
        (("force = u - disturbance[i]", "force = u + disturbance[i]"),),
        "d enters as m x'' = u + d instead of u - d",
    ),
    Mutant(
        "disturbance-at-substep-start",
        "core/plant.py",
        (("np.arange(1, n + 1) * (period / n)", "np.arange(0, n) * (period / n)"),),
        "d sampled where each sub-step starts, not at the end it is held from",
    ),
    Mutant(
        "noise-channels-swapped",
        "core/closed_loop.py",
        (
            ("xm = x + noise[k, b, 0]", "xm = x + noise[k, b, 1]"),
            ("vm = v + noise[k, b, 1]", "vm = v + noise[k, b, 0]"),
        ),
        "position noise on the velocity and the other way round",
    ),
    Mutant(
        "run-friction-unwritten",
        "core/closed_loop.py",
        (
            (
                "x_out[b, k], v_out[b, k], friction_out[b, k] = xm, vm, friction",
                "x_out[b, k], v_out[b, k] = xm, vm",
            ),
        ),
        "Run.friction never written",
    ),
    Mutant(
        "sweep-start-ignored",
        "core/trajectory.py",
        (("position = self.start + before[k]", "position = before[k]"),),
        "the sweep's start ignored",
    ),
    Mutant(
        "sinusoid-offset-ignored",
        "core/trajectory.py",
        (("return (self.offset + self.amplitude * s,", "return (self.amplitude * s,"),),
        "the sinusoid's offset ignored",
    ),
    Mutant(
        "quintic-start-ignored",
        "core/trajectory.py",
        (("position = self.start + span * s ** 3", "position = span * s ** 3"),),
        "the quintic's start ignored",
    ),
    Mutant(
        "carried-without-the-half",
        "core/trajectory.py",
        (("xd + dt * (vd + 0.5 * dt * ad)", "xd + dt * (vd + dt * ad)"),),
        "a reference point carried with the acceleration term doubled",
    ),
    Mutant(
        "integral-dropped-between-calls",
        "core/controller.py",
        (
            (
                "float(period), self.axes, self.model,",
                "float(period), self.axes._replace(memory=self.axes.memory.copy()), self.model,",
            ),
        ),
        "AdaptiveController.update (the nodes' path) forgets the integral of r between calls",
    ),
    Mutant(
        "integral-not-accumulated",
        "core/controller.py",
        (("memory[INTEGRAL] += period * r", "memory[INTEGRAL] = period * r"),),
        "ki sees only the last sample of r",
    ),
    Mutant(
        "viscous-sign",
        "core/plant.py",
        (
            (
                "- force + sigma0 * z1 + sigma1 * (z1 - z) * inv_h + fv * v1",
                "- force + sigma0 * z1 + sigma1 * (z1 - z) * inv_h - fv * v1",
            ),
        ),
        "LuGre's viscous term with the wrong sign",
    ),
    Mutant(
        "sigma1-dropped",
        "core/plant.py",
        (
            (
                "residual = m * (v1 - v) * inv_h - force + sigma0 * z1"
                " + sigma1 * (z1 - z) * inv_h",
                "residual = m * (v1 - v) * inv_h - force + sigma0 * z1",
            ),
        ),
        "LuGre's bristle damping lost",
    ),
    Mutant(
        "mass-5-percent",
        "core/plant.py",
        (
            (
                "self.kernel_parameters = (model_code(config.friction_model), config.mass,",
                "self.kernel_parameters = (model_code(config.friction_model), 1.05 * config.mass,",
            ),
        ),
        "the plant moves 5 % more mass than configured",
    ),
    Mutant(
        "substeps-ignore-max-substep",
        "core/plant.py",
        (("return max(1, math.ceil(period / self.max_substep - 1e-9))", "return 10"),),
        "max_substep not respected",
    ),
    Mutant(
        "plant-clock-drifts",
        "core/plant.py",
        (("        if t is not None:\n            self.t = t\n", ""),),
        "the plant steps from the sum of its periods, not from the t_k it is given",
    ),
    Mutant(
        "stribeck-exponent",
        "core/friction.py",
        (("math.exp(-(speed / c[VS]) ** beta)", "math.exp(-(speed / c[VS]) ** (beta + 1.0))"),),
        "the static models' Stribeck exponent off by one",
    ),
    Mutant(
        "theta-one-sample-late",
        "core/controller.py",
        (
            (
                "    if not frozen:\n        sigma = g[SIGMA]",
                "    late = theta.copy()\n    if not frozen:\n        sigma = g[SIGMA]",
            ),
            ("u_friction += phi[j] * theta[j]", "u_friction += phi[j] * late[j]"),
            ("theta[0] * xr_ddot, u_friction", "late[0] * xr_ddot, u_friction"),
        ),
        "u from the previous sample's estimate",
    ),
    Mutant(
        "wrong-r",
        "core/controller.py",
        (("r = e_dot + lam * e", "r = e_dot - lam * e"),),
        "r = e' - lambda e",
    ),
    Mutant(
        "rbf-width",
        "core/regressors.py",
        (("/ basis.width_sq)", "/ (2.0 * basis.width_sq))"),),
        "RBF nodes twice as wide as sigma^2 says",
    ),
    Mutant(
        "sigma-modification-flipped",
        "core/controller.py",
        (("- sigma * theta[j])", "+ sigma * theta[j])"),),
        "sigma-modification pushes theta^ away from 0",
    ),
    Mutant(
        "robust-term",
        "core/controller.py",
        (("k2 * math.tanh(r / eps_r)", "k2 * math.tanh(r * eps_r)"),),
        "the tanh boundary layer inverted",
    ),
    Mutant(
        "output-limit-one-sided",
        "core/controller.py",
        (("if u_max > 0.0 and abs(u) > u_max:", "if u_max > 0.0 and u > u_max:"),),
        "u_max limits only positive forces",
    ),
    Mutant(
        "batch-plants-share-noise",
        "core/closed_loop.py",
        (
            (
                "np.stack([plant.noise.source()((steps, 1))[:, 0] for plant in plants], axis=1)",
                "first.noise.source()((steps, batch))",
            ),
        ),
        "a batch of plants draws one noise for all",
    ),
    Mutant(
        "robustness-batch-off-by-one",
        "robustness.py",
        (("column[batch.start:batch.stop]", "column[batch.start + 1:batch.stop + 1]"),),
        "a batch's rows carry the next plant's values",
    ),
    Mutant(
        "tick-thread-not-raised",
        "nodes/ticker.py",
        (
            (
                "os.sched_setscheduler(thread_id, os.SCHED_FIFO, os.sched_param(priority))",
                "os.sched_setscheduler(thread_id, os.SCHED_OTHER, os.sched_param(0))",
            ),
        ),
        "the tick thread left under the normal scheduler whatever wall_clock.priority asks",
    ),
    Mutant(
        "collector-back-at-any-release",
        "nodes/ticker.py",
        (
            (
                "        _collector.pop()\n        if not _collector:",
                "        _collector.pop()\n        if True:",
            ),
        ),
        "one node letting go of the collector turns it back on for the nodes still keeping it out",
    ),
]


def prepare(folder: Path, mutant: Mutant | None) -> None:
    """Copy the package and its config/ into ``folder``, with ``mutant`` applied."""
    shutil.copytree(ROOT / "friction_servo_ros", folder / "friction_servo_ros",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "config", folder / "config")
    if mutant is None:
        return
    path = folder / "friction_servo_ros" / mutant.file
    text = path.read_text()
    for old, new in mutant.replacements:
        if text.count(old) != 1:
            raise RuntimeError(f"mutant {mutant.name}: {old!r} occurs {text.count(old)} times in "
                               f"{mutant.file}, not once: update the mutant")
        text = text.replace(old, new)
    path.write_text(text)


def run(mutant: Mutant | None, scratch: Path) -> tuple[str, float]:
    """('caught by <test>' | 'SURVIVED' | 'ERROR ...', seconds)."""
    folder = scratch / (mutant.name if mutant else "unmutated")
    try:
        prepare(folder, mutant)
    except RuntimeError as error:
        return f"ERROR: {error}", 0.0
    # The copy first on the path (pytest runs from it); the repository's test helpers after it.
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(folder), str(ROOT / "test")]),
           "NUMBA_CACHE_DIR": str(folder / "numba-cache")}
    env.pop("NUMBA_DISABLE_JIT", None)
    started = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                           *ROS_FREE],
                          cwd=folder, env=env, capture_output=True, text=True, timeout=1800)
    seconds = time.monotonic() - started
    if done.returncode == 0:
        return "SURVIVED", seconds
    failed = re.search(r"^FAILED (\S+)", done.stdout, re.MULTILINE)
    if done.returncode == 1 and failed:
        return f"caught by {failed.group(1).split('::', 1)[-1]}", seconds
    return (
        f"ERROR (pytest exit {done.returncode}): {done.stdout[-400:]}{done.stderr[-400:]}",
        seconds,
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--jobs", type=int, default=os.cpu_count() or 1, help="mutants run at once"
    )
    parser.add_argument("--only", nargs="+", metavar="NAME", help="run only these mutants")
    args = parser.parse_args(argv)
    chosen = [m for m in MUTANTS if not args.only or m.name in args.only]
    unknown = set(args.only or ()) - {m.name for m in MUTANTS}
    if unknown:
        parser.error(f"unknown mutants {sorted(unknown)}")
    with tempfile.TemporaryDirectory(prefix="mutants-") as scratch:
        baseline, seconds = run(None, Path(scratch))
        print(
            f"unmutated copy: {'passes' if baseline == 'SURVIVED' else baseline} "
            f"({seconds:.0f} s)",
            flush=True,
        )
        if baseline != "SURVIVED":
            return 1
        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            results = list(pool.map(lambda m: (m, *run(m, Path(scratch))), chosen))
    width = max(len(m.name) for m in chosen)
    for mutant, verdict, seconds in results:
        print(f"{mutant.name:<{width}}  {verdict:<75} {seconds:5.0f} s  ({mutant.what})")
    survived = [m.name for m, verdict, _ in results if not verdict.startswith("caught")]
    print(f"{len(results) - len(survived)} caught, {len(survived)} not caught"
          + (f": {', '.join(survived)}" if survived else ""))
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
