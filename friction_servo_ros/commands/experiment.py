# SPDX-License-Identifier: Apache-2.0
"""``experiment``: one recorded closed-loop run of the ROS nodes, then its analysis.

    experiment [--params-file FILE] [--duration S] [--output DIR] [--composed]

Starts recorder_node, controller_node, trajectory_node and plant_node as separate processes in
sim-time lockstep (default: the paper's RBF case, config/nn.yaml, for 5 s), waits for the plant
to end the run, stops the others with SIGINT (SIGKILL after a grace period), then prints the
metrics and writes the figures. Prints where the bag directory and the figures are. With
--composed the same four nodes run in one process (servo_loop --record), which is faster.

A run that failed says so: parameters a node would refuse are refused before any node starts,
and a node that exits during start-up or the run stops it at once, with that node's last error
line (exit status 2); a run whose controller halted (a fault, or its
commands stopping) is reported with the time and the reason of the halt (exit status 3).
"""
from __future__ import annotations

import argparse
from functools import partial
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import time

import yaml

from .. import arm
from .. import parameters as P
from ..recording.analysis import OVERRIDES_COPY, PARAMS_COPY, joint_figures, load_runs
from ..recording.bag import BagError
from ..resources import config_file
from ..study import format_table
from .analyze import records
from .progress import Progress, RunWatch

GRACE = 10.0                # s a node gets to exit after SIGINT
RUN_TIMEOUT = 3600.0        # s of wall time a run may take at most
MATCH_TIMEOUT = 60.0        # s the recorder may take to discover the controller and trajectory
HALTED = 3                  # experiment's exit status for a run whose controller halted
# The plant's (and servo_loop's) last log line of a finished run, which the final report reads.
RUN_COMPLETE = re.compile(r"run of \S+ s complete: (\d+) cycles")


def same_package_environment(environ=os.environ) -> dict:
    """Return an environment in which ``python -m friction_servo_ros...`` imports this copy.

    That is the package's directory first on PYTHONPATH, and the working directory not on
    sys.path (PYTHONSAFEPATH, Python 3.11+). Otherwise a run started from a source checkout
    would mix the installed experiment with the checkout's nodes.
    """
    root = str(Path(__file__).resolve().parents[2])
    entries = [root] + [
        p for p in environ.get("PYTHONPATH", "").split(os.pathsep) if p and p != root
    ]
    return {**environ, "PYTHONPATH": os.pathsep.join(entries), "PYTHONSAFEPATH": "1"}


class Process:
    def __init__(self, module: str, args: list[str], log: Path, options=()):
        """``options`` come before ``--ros-args``."""
        self.log = log
        self._file = open(log, "w")
        self.process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                f"friction_servo_ros.nodes.{module}",
                *options,
                "--ros-args",
                *args,
            ],
            stdout=self._file,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env=same_package_environment(),
        )

    def stop(self) -> int:
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGINT)
            try:
                self.process.wait(timeout=GRACE)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
        self._file.close()
        return self.process.returncode


class NodeExited(RuntimeError):
    """A node of the run ended before the run did."""


def last_error(log: Path) -> str:
    """Return the last line of a node's log that reports an error (else its last line)."""
    lines = [line.strip() for line in log.read_text(errors="replace").splitlines()
             if line.strip()]
    errors = [line for line in lines if "error" in line.lower() or "refused" in line.lower()]
    return (errors or lines or ["(its log is empty)"])[-1]


def check_running(processes) -> None:
    """Raise NodeExited, with its last error line, for the first of ``processes`` that ended."""
    for process in processes:
        code = process.process.poll()
        if code is not None:
            raise NodeExited(f"{process.log.stem} exited with status {code} before the run "
                             f"ended: {last_error(process.log)} (log: {process.log})")


def wait_until_matched(recorder: Process, topics, timeout: float = MATCH_TIMEOUT,
                       others=()) -> None:
    """Wait until the recorder says it is matched with a publisher of each topic.

    Then it discovered those nodes and misses nothing of the run; the plant's topics are ensured
    by the plant, which waits for the recorder's subscriptions before its first cycle. A node of
    ``others`` (or the recorder) that ends meanwhile ends the wait at once (NodeExited).
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        text = recorder.log.read_text()
        if all(f"matched {topic}" in text for topic in topics):
            return
        check_running([recorder, *others])
        time.sleep(0.05)
    raise RuntimeError(f"the recorder did not see {', '.join(topics)} within {timeout:g} s")


def wait_for_the_run(run: Process, duration: float, rate: float, watch: RunWatch | None,
                     others=()) -> None:
    """Until ``run`` (the plant, or servo_loop) exits; with ``watch``, report its progress.

    A node of ``others`` that ends first ends the run (NodeExited).
    """
    started = time.monotonic()
    bar = Progress(duration) if watch else None
    while run.process.poll() is None:
        check_running(others)
        wall = time.monotonic() - started
        if wall > RUN_TIMEOUT:
            raise RuntimeError(f"the run did not end within {RUN_TIMEOUT:g} s of wall time")
        if bar:
            report(bar, watch.cycles, rate, wall)
        time.sleep(0.2)
    if bar:
        report(bar, max(watch.cycles, logged_cycles(run.log)), rate, time.monotonic() - started,
               final=True)


def logged_cycles(log: Path) -> int:
    """Return the cycles the finished run's log reports (0 before it ends).

    The last /diagnostics of a short run can miss the watch: the plant waits for the
    subscribers it has discovered, and discovery of a late participant takes up to its 3 s
    announcement period.
    """
    found = RUN_COMPLETE.findall(log.read_text(errors="replace"))
    return int(found[-1]) if found else 0


def report(bar: Progress, cycles: int, rate: float, wall: float, final: bool = False) -> None:
    sim = cycles / rate
    bar.update(
        sim,
        f"sim {sim:.2f} / {bar.total:g} s, wall {wall:.1f} s, "
        f"{sim / wall if wall > 0 else 0:.2f}x real time, {cycles} cycles",
        final=final,
    )


def run_experiment(params_file: Path, duration: float, output: Path, log=print,
                   controller_args=(), composed: bool = False, progress: bool = False,
                   force_source: bool = False) -> Path:
    """Run and record; returns the bag directory. Raises RuntimeError if a node failed.

    ``controller_args`` are extra --ros-args for the controller (``-p k1:=30.0``); composed,
    they reach every node, and only the controller declares its own parameters. ``progress``
    reports sim time, wall time and cycles on stderr while the nodes run. ``force_source``
    drives the plant with force_source_node (its section of the file) in place of the
    controller and the trajectory: an open-loop force experiment (composed too:
    ``servo_loop --force-source``).
    """
    if force_source and controller_args:
        raise ValueError("a force experiment has no controller to give --ros-args to")
    check_parameters(arm.load_params(params_file), controller_args,
                     ("plant",) if force_source else tuple(BUILDERS))
    bag = output / "bag"
    logs = output / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    # The parameters the nodes start from, for the analysis (live changes are in the bag).
    shutil.copyfile(params_file, output / PARAMS_COPY)
    overrides = controller_overrides(controller_args)
    if overrides:
        (output / OVERRIDES_COPY).write_text(yaml.safe_dump(overrides))
    common = ["--params-file", str(params_file)]
    length = ["-p", f"duration:={float(duration)}"]
    values = P.load_params_file(params_file)
    rate = values["plant"].get("rate", P.defaults(P.PLANT)["rate"])
    watch = RunWatch() if progress else None
    # A wall-clock plant starts once it has discovered the watch too (wait_for_nodes): its
    # discovery a second into the run held the commands for 333 ms and faulted the law.
    waits = [*values["plant"].get("wait_for_nodes", []), *([RunWatch.NAME] if watch else [])]
    plant_args = [*length, *(["-p", f"wait_for_nodes:=[{','.join(waits)}]"] if waits else [])]
    started = time.monotonic()
    try:
        if composed:
            loop = Process("servo_loop", [*common, *controller_args, *length],
                           logs / "servo_loop.log",
                           options=["--record", str(bag), *(["--force-source"] * force_source)])
            try:
                wait_for_the_run(loop, duration, rate, watch)
            finally:
                code = loop.stop()
            if code != 0:
                raise RuntimeError(f"servo_loop failed (exit code {code}): {last_error(loop.log)} "
                                   f"(log in {logs})")
        else:
            def wait(plant, others):
                wait_for_the_run(plant, duration, rate, watch, others)
            if force_source:
                run_recorded([("force_source_node", common)], ("/command",),
                             [*common, *plant_args, "-p", "wait_for_subscribers:=2",
                              "-p", "wait_for_clock_subscribers:=0"], bag, logs, wait)
            else:
                run_processes(common, controller_args, plant_args, bag, logs, wait,
                              values["plant"].get("lockstep", True), recorder_types(values),
                              match_before_plant(values["controller"]))
    finally:
        if watch:
            watch.close()
    log(f"run of {duration:g} s recorded in {time.monotonic() - started:.1f} s wall")
    return bag


# what each node builds from its values at start-up (the plant's arm is built beside them)
BUILDERS = {"plant": partial(P.per_joint, P.plant_config),
            "trajectory": partial(P.per_joint, P.trajectory),
            "controller": arm.controller_laws}


def controller_overrides(ros_args) -> dict:
    """Return the controller's parameter overrides among ``ros_args``, as rcl reads them.

    ``-p name:=value`` (or ``--param``), the value in YAML; ``name`` may name the node first
    (``controller:k1``), as rcl allows. A remap (``-r a:=b``) or another node's is no override.
    """
    overrides = {}
    for flag, rule in zip(ros_args, ros_args[1:]):
        if flag in ("-p", "--param") and ":=" in rule:
            name, value = rule.split(":=", 1)
            node, _, name = name.rpartition(":")
            if node.lstrip("/") in ("", "controller"):
                overrides[name] = yaml.safe_load(value)
    return overrides


def check_parameters(values: dict, controller_args=(), nodes=tuple(BUILDERS)) -> None:
    """Raise ValueError, naming the node, for what a node of the run would refuse at start-up.

    Each node's values are what it would declare (its table; a group's ``<joint>.<name>``) from
    the file, and the controller's ``-p`` overrides; checked and built as the node builds them,
    so a refused file is said in a second, not after the nodes have started.
    """
    overrides = controller_overrides(controller_args)
    for node in nodes:
        own = {**values.get(node, {}), **(overrides if node == "controller" else {})}
        table = P.joint_table(P.TABLES[node], own)
        known = {p.name for p in table}
        full = {**P.defaults(table),
                **P.coerce(P.TABLES[node], {k: v for k, v in own.items() if k in known})}
        try:
            P.validate(table, full)
            BUILDERS[node](full)
        except ValueError as error:
            raise ValueError(f"the {node} would refuse its parameters: {error}") from None


def recorder_types(values: dict) -> list[str]:
    """Return the recorder's ``types`` for the run: a group effort command is no JointState."""
    if values["controller"].get("command_format") == "float64_multi_array":
        topic = values["controller"].get("topics.command", "command").lstrip("/")
        return ["-p", f"types:=[/{topic}=std_msgs/msg/Float64MultiArray]"]
    return []


def match_before_plant(controller: dict) -> list[str]:
    """Return the topics the recorder must hear before the plant starts: the whole run's.

    They are the controller's state (a group's, joint by joint), the command and the reference.
    """
    v = {**P.defaults(P.CONTROLLER), **controller}
    topic = "/" + v["topics.controller_state"].lstrip("/")
    states = [f"{topic}/{joint}" for joint in v["joints"]] or [topic]
    return [*states, "/command", "/reference"]


def run_processes(common, controller_args, plant_args, bag: Path, logs: Path, wait,
                  lockstep: bool, recorder_args, match) -> None:
    # On the wall clock the trajectory listens to the state too (it starts the reference at
    # the plant's first one): the plant waits for it as for the controller and the recorder.
    # The reference, for its part, waits for the controller and the recorder.
    listeners = 2 if lockstep else 3
    run_recorded([("controller_node", [*common, *controller_args]),
                  ("trajectory_node", [*common, "-p", "wait_for_subscribers:=2"])],
                 match,
                 [*common, *plant_args, "-p", f"wait_for_subscribers:={listeners}",
                                      "-p", "wait_for_clock_subscribers:=2"], bag, logs, wait,
                 recorder_args)


def run_recorded(nodes, match, plant_args, bag: Path, logs: Path, wait, recorder_args=()) -> None:
    """Start the recorder and ``nodes`` ((module, --ros-args) pairs), then the plant.

    The plant starts once the recorder has matched the ``match`` topics; ``wait(plant)`` waits
    until the run is over.
    """
    names = [module.removesuffix("_node") for module, _ in nodes]
    started = [
        Process(module, args, logs / f"{name}.log") for (module, args), name in zip(nodes, names)
    ]
    # Started after them, so that it subscribes with the types they publish; stopped last: it
    # takes what is still queued for it.
    recorder = Process(
        "recorder_node", ["-p", f"output:={bag}", *recorder_args], logs / "recorder.log"
    )
    started.append(recorder)
    plant = None
    try:
        wait_until_matched(recorder, match, others=started)
        plant = Process("plant_node", plant_args, logs / "plant.log")
        wait(plant, started)
    finally:
        # a node that failed to start must not leave the others running
        codes = [plant.stop() if plant else None] + [node.stop() for node in started]
    if plant is not None and codes[0] != 0:
        raise RuntimeError(f"the plant failed (exit code {codes[0]}): {last_error(plant.log)} "
                           f"(logs in {logs})")
    if codes != [0] * len(codes):
        status = ", ".join(f"{n} {c}" for n, c in zip(["plant", *names, "recorder"], codes))
        raise RuntimeError(f"a node failed (exit codes: {status}); logs in {logs}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="experiment", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--params-file", default="nn.yaml",
                        help="parameter file for all nodes (a name in config/ or a path)")
    parser.add_argument("--duration", type=float, default=5.0, help="sim seconds to run")
    parser.add_argument(
        "--output",
        default=None,
        help="directory for the bag, logs and figures (default: runs/<case>-<time>)",
    )
    parser.add_argument("--composed", action="store_true",
                        help="run the nodes in one process (servo_loop --record)")
    args = parser.parse_args(argv)
    params_file = config_file(args.params_file)
    if not params_file.is_file():
        parser.error(f"no parameter file {args.params_file}")
    output = Path(
        args.output or Path("runs") / f"{params_file.stem}-{time.strftime('%Y%m%d-%H%M%S')}"
    )
    if (output / "bag").exists():
        parser.error(f"{output / 'bag'} exists already")
    try:
        bag = run_experiment(params_file, args.duration, output, composed=args.composed,
                             progress=True)
        runs = load_runs(bag)
    except (RuntimeError, ValueError, BagError) as error:
        print(f"experiment: {error}", file=sys.stderr)
        return 2
    table = records(runs)
    print(format_table(table))
    for path in joint_figures(runs, output / "figures"):
        print(f"figure: {path}")
    print(f"bag: {bag}")
    halted = [(run.name, record) for run, record in zip(runs, table)
              if record["halted_at"] is not None]
    for name, record in halted:
        print(f"experiment: {name} halted at t = {record['halted_at']:.6f} s: "
              f"{record['halt_reason']}", file=sys.stderr)
    return HALTED if halted else 0


if __name__ == "__main__":
    sys.exit(main())
