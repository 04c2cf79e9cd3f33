# SPDX-License-Identifier: Apache-2.0
"""A real loop through the nodes: a delay in lockstep, a limit, a fault, a failed run that says so.

The core's side of it is test_real_loop.py; both take the same configurations, and lockstep
stays the core's bit for bit at every delay and through a fault.
"""
import json
import time
from types import SimpleNamespace

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from friction_servo_ros import parameters as P

from ros_harness import CONFIG, command, figures
from test_nodes_lockstep import assert_equals_core, offline, run_loop
from test_real_loop import PAPER, last_second_rms

pytestmark = [pytest.mark.ros, pytest.mark.observe("/diagnostics")]

# The paper's case 3 law at a gain of 500 behind 10 ms: unstable, it chatters from limit to
# limit until the saturation fault stops it (test_real_loop.py).
UNSTABLE = {"plant": {"command_delay": 10e-3},
            "controller": {**PAPER, "k1": 500.0, "u_max": 100.0, "following_error_limit": 0.0}}


def params_file(tmp_path, case: str, changes: dict, name: str):
    values = P.load_params_file(CONFIG / f"{case}.yaml")
    for node, node_changes in changes.items():
        values[node] = {**values.get(node, {}), **node_changes}
    return P.write_params_file(tmp_path / f"{name}.yaml", values, f"{case} with {changes}")


@pytest.mark.parametrize("delay", [1e-3, 2.5e-3], ids=["one period", "2.5 periods"])
def test_case_3_behind_a_delay_in_lockstep_is_the_core_s_run_and_converges(delay, observer,
                                                                         tmp_path):
    """The shipped case 3 (engaged, 100 N) with its command acting ``delay`` after its sample."""
    params = params_file(tmp_path, "case3", {"plant": {"command_delay": delay}}, "delayed")
    duration = 3.0
    ros, _ = run_loop(observer, tmp_path, params, duration)
    core = offline(params, duration)
    assert_equals_core(ros, core)
    undelayed = offline(CONFIG / "case3.yaml", duration)
    assert not core.diverged[0] and not np.array_equal(core.x, undelayed.x)
    assert last_second_rms(core) < 3 * last_second_rms(undelayed)
    assert np.abs(ros["u"]).max() <= 100.0


def test_a_loop_that_is_unstable_never_commands_beyond_u_max_and_faults(observer, tmp_path):
    """Every /command the plant got is within 100 N; after the fault, 0, and /diagnostics says so.

    The run, the fault included, is the core's bit for bit.
    """
    observer.record(JointState, "command")
    params = params_file(tmp_path, "case3", UNSTABLE, "unstable")
    duration = 1.0
    ros, _ = run_loop(observer, tmp_path, params, duration)
    core = offline(params, duration)
    assert_equals_core(ros, core)
    assert core.diverged[0]
    efforts = np.array([m.effort[0] for m in observer.received("command")])
    assert efforts.size >= 900 and np.abs(efforts).max() == 100.0
    first = int(np.flatnonzero(ros["fault"])[0])
    assert np.all(ros["u"][first:] == 0.0)
    status = observer.wait_for(lambda: observer.diagnostics("/controller").get("halted_at"), 10,
                               "the fault on /diagnostics")
    assert float(status) == pytest.approx(ros["t_ns"][first] / 1e9, abs=1e-9)


def test_experiment_with_a_refused_parameter_file_stops_at_once_with_the_reason(tmp_path):
    """The normalised step without a floor on m^ is refused: said within 5 s, exit status 2.

    It took 60 s and said only that the recorder saw no controller.
    """
    bad = P.write_params_file(tmp_path / "bad.yaml",
                              {"controller": {"regressor": "case3", "adaptation": "normalized"}})
    started = time.monotonic()
    done = command("experiment", "--params-file", bad, "--duration", "1.0", "--output",
                   tmp_path / "run", timeout=120)
    took = time.monotonic() - started
    assert done.returncode == 2, done.stdout + done.stderr
    assert "the controller would refuse its parameters" in done.stderr, done.stderr
    assert "mass_min > 0" in done.stderr and took < 5.0, (took, done.stderr)
    assert not (tmp_path / "run" / "bag").exists()


def test_a_node_that_exits_during_start_up_ends_the_wait_at_once_with_its_error(tmp_path):
    """What the parameter check cannot see: the node's own exit, and its last error line."""
    from friction_servo_ros.commands.experiment import NodeExited, Process, wait_until_matched
    controller = Process("controller_node", ["-p", "regressor:=nosuch"],
                         tmp_path / "controller.log")
    recorder = Process("recorder_node", ["-p", f"output:={tmp_path / 'bag'}"],
                       tmp_path / "recorder.log")
    try:
        started = time.monotonic()
        with pytest.raises(NodeExited, match="controller exited with status 2 .*nosuch"):
            wait_until_matched(recorder, ["/controller_state"], others=[controller])
        assert time.monotonic() - started < 10.0
    finally:
        assert recorder.stop() == 0
        controller.stop()


def test_a_halted_run_is_reported_by_experiment_and_by_analyze(tmp_path):
    params = params_file(tmp_path, "case3", UNSTABLE, "unstable")
    done = command("experiment", "--params-file", params, "--duration", "1.0", "--output",
                   tmp_path / "run", timeout=300)
    assert done.returncode == 3, done.stdout + done.stderr
    core = offline(params, 1.0)
    halted_at = core.t[np.flatnonzero(core.fault[:, 0])[0]]
    assert f"halted at t = {halted_at:.6f} s" in done.stderr and "saturation" in done.stderr
    # how long after the state before it the faulting one came: a period, in lockstep
    log = (tmp_path / "run" / "logs" / "controller.log").read_text()
    assert figures(log, "controller")["halted_after_ms"] == "1", log[-2000:]
    analysed = command("analyze", tmp_path / "run" / "bag", "--json")
    assert analysed.returncode == 0, analysed.stderr
    record = json.loads(analysed.stdout)[0]
    assert record["diverged"] and record["halted_at"] == pytest.approx(halted_at, abs=1e-9)
    assert "saturation" in record["halt_reason"]
    table = command("analyze", tmp_path / "run" / "bag")
    assert f"halted at {halted_at:.3f} s" in table.stdout


def test_experiment_on_the_wall_clock_starts_once_the_plant_has_discovered_its_watch(tmp_path):
    """The progress watch of ``experiment``, a participant the plant's start did not wait for.

    Discovered a second into the run, it held the plant's commands for 333 ms (Fast-DDS#6535)
    and faulted the law, in about 1 run in 10 under load. The plant waits for it now.
    """
    # the file's own wait (here for the controller) is kept beside the watch
    params = params_file(tmp_path, "pid", {"/**": {"lockstep": False},
                                           "plant": {"wait_for_nodes": ["controller"]}}, "wall")
    done = command("experiment", "--params-file", params, "--duration", "1.0", "--output",
                   tmp_path / "run", timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    log = (tmp_path / "run" / "logs" / "plant.log").read_text()
    assert "wall clock, starting once the graph has controller, experiment_progress" in log, log


def test_the_wall_clock_controller_keeps_the_join_on_true_time_through_a_gap():
    """The periods the law is given and the join's clock through uneven states and a gap.

    The law integrates over ten periods at most, and before each sample the join's clock moves
    by the gap less what the sample before was given: the clock then reads each state's time
    since the first, as the reference does (a 39 ms gap put it 29 ms behind in one run).
    """
    from friction_servo_ros.nodes.controller_node import ControllerNode

    moved = []
    node = SimpleNamespace(lockstep=False, last_cycle=-1, period=1e-3, last_period=None,
                           controller=SimpleNamespace(elapse=moved.append))
    stamps = np.cumsum([0, 1_000_000, 500_000, 39_000_000, 1_000_000]) + 7 * 10**18
    given = []
    for stamp in stamps:
        given.append(ControllerNode.elapsed(node, int(stamp)))
        node.last_cycle = int(stamp)
    assert given == pytest.approx([1e-3, 1e-3, 0.5e-3, 10e-3, 1e-3])
    # the join's clock before each sample: what the samples before were given, and moved
    clock = np.cumsum(given)[:-1] + np.cumsum(moved)
    assert clock == pytest.approx((stamps[1:] - stamps[0]) / 1e9, abs=1e-12)
