# SPDX-License-Identifier: Apache-2.0
"""A six-joint group through the nodes: each joint is its own single-axis run of the core.

One controller, one plant and one trajectory node for config/six_joints.yaml: heavy base
joints and light wrist joints, each with its own mass, friction, reference and gains. In
lockstep each joint must be bit for bit the offline core's run of that joint alone, whether the
nodes run composed or as processes under a ros2_control-style group effort command; a live
change or a reset of one joint, and one joint's law diverging, must leave the others so.
"""
import math

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from friction_servo_ros import parameters as P
from friction_servo_ros.core.closed_loop import simulate
from friction_servo_ros.recording.bag import read_messages

from ros_harness import CONFIG, Loop, composed_runs
from test_nodes_lockstep import assert_equals_core, controller_series

SIX = CONFIG / "six_joints.yaml"
JOINTS = P.load_params_file(SIX)["controller"]["joints"]
DURATION = 1.0
RATE = P.defaults(P.CONTROLLER)["rate"]
# A robot's effort group holds a joint this controller leaves alone (0 N), and its
# joint_states one more that nothing simulates.
GROUP = ("-p", "command_format:=float64_multi_array",
         "-p", f"command_joints:=[{', '.join(JOINTS[:3])}, gripper, {', '.join(JOINTS[3:])}]")
STATES = ("-p", f"state_joints:=[camera, {', '.join(reversed(JOINTS))}]")

pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("test_joint_group_nodes")]


def joint_alone(joint: str, duration: float = DURATION, params_file=SIX):
    """Return the offline core's run of ``joint`` alone, from the group's parameter file."""
    values = P.load_params_file(params_file)
    control, regressor = P.controller(P.joint_values(values["controller"], joint))
    return simulate(P.plant_config(P.joint_values(values["plant"], joint)), control, regressor,
                    P.trajectory(P.joint_values(values["trajectory"], joint)), duration, RATE)


def at_gain(state, k1: float) -> bool:
    labels = dict(zip(state.name, state.position))
    return labels["r"] != 0 and math.isclose(labels["u_feedback"] / labels["r"], k1)


@pytest.fixture(scope="session")
def composed_group(tmp_path_factory):
    folder = tmp_path_factory.mktemp("group")
    runs = composed_runs({"six": ["--params-file", str(SIX), "-p", f"duration:={DURATION}"]},
                         folder)
    status, output, bag = runs["six"]
    assert status == 0, output
    return bag


@pytest.mark.parametrize("joint", JOINTS)
def test_each_joint_of_a_composed_six_joint_group_is_the_core_s_run_of_it_alone(
    joint, composed_group
):
    messages = [m for _, _, m in read_messages(composed_group, [f"/controller_state/{joint}"])]
    assert_equals_core(controller_series(messages), joint_alone(joint))


def test_a_six_joint_group_sends_one_command_and_one_joint_state_per_cycle(composed_group):
    commands = [m for _, _, m in read_messages(composed_group, ["/command"])]
    states = [m for _, _, m in read_messages(composed_group, ["/joint_states"])]
    alone = {joint: joint_alone(joint) for joint in JOINTS}
    steps = alone["base"].t.size            # the core's samples before t = 1 s
    assert len(commands) == len(states) == steps + 1      # and the plant's last, at 1 s
    assert all(list(m.name) == JOINTS and len(m.effort) == 6 for m in commands)
    assert all(list(m.name) == JOINTS for m in states)
    for j, joint in enumerate(JOINTS):
        np.testing.assert_array_equal([m.effort[j] for m in commands[:steps]],
                                      alone[joint].u[:, 0])


def test_a_group_effort_command_a_live_change_and_a_reset_of_one_joint_leave_the_others(
    observer, tmp_path
):
    """Through three processes, with a group command, as on a ros2_control robot.

    The controller commands a Float64MultiArray over the robot's effort group (with a gripper
    it leaves at 0) and reads a joint_states of the robot's order (with a camera joint). Live,
    ``ros2 param set /controller elbow.k1 200`` changes the elbow alone, the plain ``k1`` is
    refused (the joints' default, read-only), and ``/controller/wrist1/reset`` resets the
    wrist alone: every other joint stays bit for bit its run alone.
    """
    for joint in JOINTS:
        observer.record(JointState, f"controller_state/{joint}")
    observer.record(Float64MultiArray, "command")

    def ready():
        for joint in JOINTS:
            observer.wait_matched(f"controller_state/{joint}")
    loop = Loop(tmp_path, SIX, 0.0, controller=GROUP, plant=(*GROUP, *STATES), ready=ready)
    heard = {joint: lambda j=joint: observer.received(f"controller_state/{j}") for joint in JOINTS}
    try:
        observer.wait_for(lambda: len(heard["wrist3"]()) >= int(0.5 * RATE), 60, "0.5 s")
        plain, own = observer.describe_parameters("controller", "k1", "elbow.k1")
        assert plain.read_only and not own.read_only
        assert own.floating_point_range[0].from_value == 0.0
        assert not observer.set_parameters("controller", k1=80.0)[0].successful
        assert observer.set_parameters("controller", **{"elbow.k1": 200.0})[0].successful
        assert observer.get_parameters("controller", "elbow.k1")[0].double_value == 200.0
        observer.wait_for(lambda: at_gain(heard["elbow"]()[-1], 200.0), 60, "elbow at 200")
        answer = observer.call(Trigger, "/controller/wrist1/reset", Trigger.Request())
        assert answer.success and "of wrist1" in answer.message
        reset_from = len(heard["wrist1"]())
        observer.wait_for(lambda: len(heard["wrist1"]()) > reset_from + 200, 60, "wrist1 on")
        observer.wait_for(lambda: min(len(heard[j]()) for j in JOINTS) >= DURATION * RATE,
                          60, f"{DURATION} s of every joint")
    finally:
        codes = loop.stop()
    assert codes[1:] == [0, 0], (loop.controller.output(), loop.trajectory.output())
    series = {joint: controller_series(heard[joint]()) for joint in JOINTS}
    for joint in ("base", "shoulder", "wrist2", "wrist3"):
        assert_equals_core(series[joint], joint_alone(joint, series[joint]["t_ns"][-1] / 1e9))
    elbow = series["elbow"]
    switched = int(np.argmax(np.isclose(elbow["u_feedback"], 200.0 * elbow["r"])
                             & (elbow["r"] != 0)))
    assert switched > 0
    assert_equals_core({k: a[:switched] for k, a in elbow.items()},
                       joint_alone("elbow", (switched - 1) / RATE))
    wrist1 = series["wrist1"]
    engaged = np.flatnonzero(wrist1["e"] == 0.0)         # the first cycle, and the reset's
    assert engaged[0] == 0 and engaged.size >= 2
    again = engaged[1]
    assert abs(wrist1["theta.m"][again]) < 0.1 * abs(wrist1["theta.m"][again - 1])
    commands = observer.received("command")
    assert all(len(m.data) == 7 and m.data[3] == 0.0 for m in commands)


def test_one_joint_diverging_is_commanded_zero_and_resumes_after_its_reset(observer, tmp_path):
    """Check that a joint whose law trips the following-error guard stops alone.

    wrist3's limit is far below its tracking error: its law faults at its second cycle and the
    controller commands it 0, says so on /diagnostics and in its controller_state's ``fault``;
    the other joints go on as their runs alone. With the limit lifted and
    ``/controller/wrist3/reset`` it commands again.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    observer.record(JointState, "controller_state/base")
    observer.record(JointState, "controller_state/wrist3")
    observer.record(JointState, "command")
    observer.record(DiagnosticArray, "/diagnostics")
    tight = ("-p", "wrist3.following_error_limit:=1e-12")

    def ready():
        for joint in ("base", "wrist3"):
            observer.wait_matched(f"controller_state/{joint}")
    loop = Loop(tmp_path, SIX, 0.0, controller=tight, ready=ready)
    try:
        observer.wait_for(lambda: observer.count("command") >= 500, 60, "500 commands")
        faults = [dict(zip(m.name, m.position))["fault"]
                  for m in observer.received("controller_state/wrist3")]
        assert faults[0] == 0.0 and all(f == 1.0 for f in faults[1:])     # following_error
        wrist3 = [m.effort[JOINTS.index("wrist3")] for m in observer.received("command")]
        # (its first command is 0 too: engaged in position and velocity, r starts at 0)
        assert all(u == 0.0 for u in wrist3[1:])

        def error():
            for msg in reversed(observer.received("/diagnostics")):
                for status in msg.status:
                    if status.name == "/controller" and status.level == status.ERROR:
                        return status.message
        message = observer.wait_for(error, 30, "an ERROR from the controller")
        assert "the law of wrist3 faulted (following error)" in message, message
        assert "commanded 0" in message
        assert observer.set_parameters(
            "controller", **{"wrist3.following_error_limit": 0.0})[0].successful
        answer = observer.call(Trigger, "/controller/wrist3/reset", Trigger.Request())
        assert answer.success and "commanding again" in answer.message
        resumed = observer.count("command")
        observer.wait_for(lambda: any(m.effort[JOINTS.index("wrist3")] != 0.0
                                      for m in observer.received("command")[resumed:]), 60,
                          "wrist3 commanding again")
        observer.wait_for(lambda: observer.count("controller_state/base") >= DURATION * RATE,
                          60, f"{DURATION} s of base")
    finally:
        codes = loop.stop()
    assert codes[1:] == [0, 0], (loop.controller.output(), loop.trajectory.output())
    base = controller_series(observer.received("controller_state/base"))
    assert_equals_core(base, joint_alone("base", base["t_ns"][-1] / 1e9))
    assert "the law of wrist3 faulted" in loop.controller.output()


@pytest.mark.parametrize(
    "node,args,message",
    [
        ("controller_node", ("-p", "joints:=[j1, j1]"), "must be distinct names"),
        ("plant_node", ("-p", "joints:=[j1, friction]"), "other than"),
        ("controller_node", ("-p", "joints:=[j1, j2]", "-p", "j2.k1:=-1.0"),
         "Parameter j2.k1 out of range"),
        ("trajectory_node", ("-p", "joints:=[j1, j2]", "-p", "j1.profile:=circle"),
         "j1.profile = 'circle' is not one of"),
        ("controller_node", ("-p", "joints:=[j1, j2]", "-p", "command_joints:=[j1, j3]"),
         "must name every joint of ['j1', 'j2']"),
    ],
)
def test_a_bad_joint_group_is_refused_with_the_reason(node, args, message):
    from ros_harness import command
    done = command(node, "--ros-args", *args, timeout=120)
    assert done.returncode == 2 and message in done.stderr, done.stderr


def test_analyze_gives_a_joint_group_s_bag_a_row_and_figures_per_joint(composed_group,
                                                                         tmp_path):
    import json

    from ros_harness import command
    done = command("analyze", composed_group, "--json", "--figures", tmp_path / "figures")
    assert done.returncode == 0, done.stderr
    records = json.loads(done.stdout)
    assert [r["case"] for r in records] == [f"six.bag/{joint}" for joint in JOINTS]
    for record, joint in zip(records, JOINTS):
        alone = joint_alone(joint)
        # each joint's own row: its peak command (at the start) is its run's alone
        assert record["max_abs_u"] == np.abs(alone.u[:, 0]).max()
        assert (tmp_path / "figures" / joint / "tracking.png").is_file()


# a recorder in another process: alone, as the other such tests (doc/testing.md)
@pytest.mark.serial
def test_an_experiment_of_a_joint_group_through_processes_records_every_joint(tmp_path):
    """``experiment --params-file six_joints.yaml``: a row per joint, each its run alone."""
    from ros_harness import command
    done = command("experiment", "--params-file", SIX, "--duration", "0.5", "--output",
                   tmp_path / "run", timeout=300)
    assert done.returncode == 0, done.stderr
    gains = P.load_params_file(SIX)["controller"]
    for joint in JOINTS:
        row = next(line for line in done.stdout.splitlines() if line.startswith(f"run/{joint} "))
        assert f" {P.joint_values(gains, joint)['k1']:g} " in row, row
        messages = [m for _, _, m in read_messages(tmp_path / "run" / "bag",
                                                   [f"/controller_state/{joint}"])]
        assert_equals_core(controller_series(messages), joint_alone(joint, 0.5))
        assert (tmp_path / "run" / "figures" / joint / "error.png").is_file()
