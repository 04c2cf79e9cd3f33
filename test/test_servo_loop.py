# SPDX-License-Identifier: Apache-2.0
"""``servo_loop``: the plant, trajectory and controller composed in one process, recording."""

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from friction_servo_ros.recording.bag import read_messages

from ros_harness import CONFIG, NodeProcess, Observer, commands_sent, figures, servo_loop
from test_nodes_lockstep import assert_equals_core, bag_series, offline
from test_recording import recorded_counts

pytestmark = pytest.mark.ros


@pytest.mark.parametrize("params", ["case3.yaml", "nn.yaml"])
def test_a_composed_run_records_every_message_and_equals_the_offline_core(params, tmp_path):
    duration, bag = 1.0, tmp_path / "bag"
    loop = servo_loop(
        tmp_path, "--params-file", str(CONFIG / params), "-p", f"duration:={duration}", bag=bag
    )
    assert loop.wait(timeout=300) == 0, loop.output()
    recorded = recorded_counts(bag)
    plant, controller = figures(loop.output(), "plant"), figures(loop.output(), "controller")
    assert recorded["/controller_state"] == int(controller["cycles"])
    assert recorded["/command"] == commands_sent(controller)
    assert recorded["/joint_states"] == recorded["/friction"] == int(plant["cycles"]) + 1
    ros = bag_series(bag)
    core = offline(CONFIG / params, duration)
    assert int(plant["cycles"]) == core.t.size
    assert_equals_core(ros, core)
    # the true friction the plant published at t_k is the core's Run.friction, bit for bit
    friction = [m.effort[0] for _, _, m in read_messages(bag, ["/friction"])]
    np.testing.assert_array_equal(friction[:core.t.size], core.friction[:, 0])
    assert np.any(core.friction != 0)


@pytest.mark.serial
def test_a_recorder_in_another_process_gets_the_whole_composed_run(tmp_path):
    """Slower than recording in the process, but complete."""
    bag = tmp_path / "bag"
    recorder = NodeProcess("recorder_node", "-p", f"output:={bag}", log_dir=tmp_path)
    loop = servo_loop(tmp_path, "--params-file", str(CONFIG / "case3.yaml"), "-p", "duration:=2.0",
                      "-p", "wait_for_subscribers:=2", "-p", "wait_for_clock_subscribers:=2")
    try:
        assert loop.wait(timeout=300) == 0, loop.output()
    finally:
        assert [loop.stop(), recorder.stop()] == [0, 0], recorder.output()
    recorded = recorded_counts(bag)
    # Every command, the last ones too, although the process that published them has exited.
    assert int(figures(loop.output(), "controller")["cycles"]) >= 2000
    assert recorded["/command"] == commands_sent(figures(loop.output(), "controller"))


def test_composed_nodes_take_live_changes_and_sigint_closes_the_bag(tmp_path):
    """Check live changes on composed nodes and that SIGINT closes the bag.

    Each node keeps its own parameter services in the shared process; a run stopped by SIGINT
    leaves a closed bag whose counts agree with what the controller published.
    """
    bag = tmp_path / "bag"
    with Observer() as observer:
        observer.record(JointState, "controller_state")
        # Without a duration the run goes on until stopped.
        loop = servo_loop(tmp_path, "--params-file", str(CONFIG / "case1.yaml"), bag=bag)
        try:
            observer.wait_for(lambda: observer.count("controller_state") > 1000, 60, "1000 cycles")
            rejected = observer.set_parameters("controller", k1=-5.0)[0]
            assert not rejected.successful and "k1 out of range" in rejected.reason
            assert observer.set_parameters("controller", k1=80.0)[0].successful
            model = observer.describe_parameters("plant", "friction.model")[0]
            assert "lugre" in model.additional_constraints
            seen = observer.count("controller_state")
            observer.wait_for(
                lambda: observer.count("controller_state") > seen + 1000, 60, "1000 more"
            )
        finally:
            code = loop.stop()
    assert code == 0, loop.output()
    run = bag_series(bag)
    gain = np.divide(run["u_feedback"], run["r"], out=np.full_like(run["r"], np.nan),
                     where=run["r"] != 0)
    changed = np.flatnonzero(~np.isclose(gain, 10.0) & (run["r"] != 0))
    assert changed.size and np.allclose(gain[changed[0]:][run["r"][changed[0]:] != 0], 80.0)
    recorded = recorded_counts(bag)
    assert recorded["/controller_state"] == int(figures(loop.output(), "controller")["cycles"])
    assert recorded["/command"] == commands_sent(figures(loop.output(), "controller"))


@pytest.mark.parametrize("ros_args,message", [
    (("-p", "executor:=bogus"), "executor"),
    (("-p", "k1:=-1.0"), "k1 out of range"),
])
def test_bad_parameters_end_the_composed_process_with_the_reason(ros_args, message, tmp_path):
    loop = servo_loop(tmp_path, *ros_args)
    assert loop.wait(timeout=60) == 2
    assert message in loop.output()


def test_nodes_of_one_process_must_share_the_executor(tmp_path):
    params = tmp_path / "mixed.yaml"
    params.write_text("controller:\n  ros__parameters:\n    executor: single\n")
    loop = servo_loop(tmp_path, "--params-file", str(params))
    assert loop.wait(timeout=60) == 2
    assert "the nodes of one process share one" in loop.output()


def test_recording_into_an_existing_bag_is_refused_and_it_is_left_alone(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "keep.txt").write_text("mine")
    loop = servo_loop(tmp_path, "-p", "duration:=0.1", bag=bag)
    assert loop.wait(timeout=60) == 2
    assert "exists and is not empty" in loop.output()
    assert (bag / "keep.txt").read_text() == "mine"
