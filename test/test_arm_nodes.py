# SPDX-License-Identifier: Apache-2.0
"""The UR5 through the nodes: a robot's plant and controller from its URDF, in lockstep.

The plant reads the URDF (robot_description_file), integrates the coupled arm with LuGre at
every joint, publishes the description on /robot_description (latched, as
robot_state_publisher does) and joint_states with the URDF's names; the controller runs the
lifted law. Each joint's recording must be the offline core's run (core/arm_loop.py) bit for
bit, the recorded command less the URDF's inverse dynamics of the recorded motion must be the
recorded friction, a payload changes live, and a bad URDF stops a node with its reason.
"""
import json
import re

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from friction_servo_ros import arm, arm_study
from friction_servo_ros import parameters as P
from friction_servo_ros.core.arm_loop import simulate_arm
from friction_servo_ros.recording.bag import read_messages

from ros_harness import CONFIG, Loop, NodeProcess, composed_runs
from test_arm_plant import as_xacro_writes_it
from test_nodes_lockstep import controller_series

UR5 = CONFIG / "ur5.yaml"
PATH = r"(/[\w/]+)\.(\w+)\[(\d+)\]"      # a Foxglove message path: /topic.field[index]
DURATION = 1.0
T = 1e-3

# Alone, last (make test): on a fresh clone each of the arm's processes compiles its kernels in
# its first cycles, and beside it a lockstep run on the other worker missed its command timeout
# and coasted (identify --joints, which must equal the core's run exactly, came out 5e-8 off).
pytestmark = [pytest.mark.ros, pytest.mark.serial]


@pytest.fixture(scope="module")
def values():
    return arm.load(UR5)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    runs = composed_runs({"ur5": ["--params-file", str(UR5), "-p", f"duration:={DURATION}"]},
                         tmp_path_factory.mktemp("ur5"))
    status, output, bag = runs["ur5"]
    assert status == 0, output
    return bag


@pytest.fixture(scope="module")
def core(values):
    return simulate_arm(arm.plant(values["plant"]), arm.laws(values["controller"]),
                        arm.references(values["trajectory"]), DURATION)


def test_every_joint_of_the_ur5_through_the_nodes_is_the_cores_bit_for_bit(recorded, core):
    steps = core.t.size
    for j, joint in enumerate(core.joints):
        ros = controller_series([m for _, _, m in read_messages(recorded,
                                                                [f"/controller_state/{joint}"])])
        assert np.array_equal(ros["t_ns"][:steps] / 1e9, core.t)
        for name in ("x", "u", "e", "u_dynamics", "u_friction"):
            np.testing.assert_array_equal(ros[name][:steps], getattr(core, name)[:, j]
                                          if name != "x" else core.x[:, j], err_msg=joint)


def test_the_plant_publishes_its_urdf_and_the_urdfs_joint_names(recorded, values):
    descriptions = [m for _, _, m in read_messages(recorded, ["/robot_description"])]
    assert [m.data for m in descriptions] == [values["plant"]["robot_description"]]
    states = [m for _, _, m in read_messages(recorded, ["/joint_states"])]
    assert all(list(m.name) == values["plant"]["joints"] for m in states)


def test_the_command_less_the_urdfs_inverse_dynamics_is_the_recorded_friction(recorded, values):
    """Per joint within 2 % of its peak torque, from the recording alone.

    The command held over [t_k, t_k+1) moves the arm by the mean acceleration (q'(t_k+1) -
    q'(t_k)) / T, at the period's midpoint, against the mean of the friction at its ends.
    """
    states = sorted(((m.header.stamp.sec, m.header.stamp.nanosec), m) for _, _, m in
                    read_messages(recorded, ["/joint_states"]))
    friction = sorted(((m.header.stamp.sec, m.header.stamp.nanosec), m) for _, _, m in
                      read_messages(recorded, ["/friction"]))
    commands = sorted(((m.header.stamp.sec, m.header.stamp.nanosec), m) for _, _, m in
                      read_messages(recorded, ["/command"]))
    q = np.array([m.position for _, m in states])
    v = np.array([m.velocity for _, m in states])
    f = np.array([m.effort for _, m in friction])
    u = np.array([m.effort for _, m in commands])[:len(q) - 1]
    body = arm.body(values["plant"])
    a = (v[1:] - v[:-1]) / T
    tau = np.array([body.inverse_dynamics((q[k] + q[k + 1]) / 2, (v[k] + v[k + 1]) / 2, a[k])
                    for k in range(len(a))])
    error = np.max(np.abs(u - tau - (f[1:] + f[:-1]) / 2), axis=0)
    peak = np.max(np.abs(u), axis=0)
    assert np.all(error < 0.02 * peak), error / peak


def test_a_payload_and_the_dynamics_change_live_and_bad_values_change_nothing(observer,
                                                                              tmp_path):
    topic = "/controller_state/shoulder_pan_joint"
    observer.record(JointState, topic)
    loop = Loop(tmp_path, UR5, 60.0, ready=lambda: observer.wait_matched(topic))
    try:
        observer.wait_for(lambda: observer.count(topic) > 100, 60, "cycles")
        assert observer.set_parameters("plant", **{"payload.mass": 2.0})[0].successful
        assert not observer.set_parameters("plant", **{"payload.mass": -1.0})[0].successful
        assert observer.set_parameters("controller", dynamics="model")[0].successful
        refused = observer.set_parameters("controller", dynamics="rigid")[0]
        assert not refused.successful and "rigid" in refused.reason
        observer.wait_for(lambda: "payload.mass" in loop.plant.output()
                          and "applied: dynamics" in loop.controller.output(), 30,
                          "the changes applied")
        dynamics = [dict(zip(m.name, m.position))["u_dynamics"]
                    for m in observer.received(topic)[-10:]]
        assert all(np.isfinite(dynamics)) and any(dynamics)
    finally:
        codes = loop.stop()
    assert codes[1:] == [0, 0], (loop.controller.output(), loop.trajectory.output())


@pytest.mark.parametrize("node", ["plant_node", "controller_node"])
def test_a_bad_urdf_stops_a_node_with_its_reason(node, tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text((CONFIG / "ur5.urdf").read_text().replace('<mass value="8.393"/>',
                                                             '<mass value="-8.393"/>'))
    process = NodeProcess(node, "-p", f"robot_description_file:={bad}", log_dir=tmp_path)
    try:
        assert process.wait(timeout=60) != 0
    finally:
        process.stop()
    assert "link 'upper_arm_link' has mass -8.393" in process.output(), process.output()


def test_a_urdf_generated_for_ros2_control_runs_the_loop_and_its_own_friction_is_named(
        tmp_path):
    """Transmissions, a ros2_control block and <dynamics friction damping>, as xacro writes them.

    They were refused (their <joint> elements taken for joints); the loop now runs on the arm,
    and the plant says the URDF's own friction and damping are not what it simulates.
    """
    urdf = tmp_path / "ur5_ros2_control.urdf"
    urdf.write_text(as_xacro_writes_it((CONFIG / "ur5.urdf").read_text()))
    params = tmp_path / "ur5.yaml"
    params.write_text(UR5.read_text().replace("package://friction_servo_ros/config/ur5.urdf",
                                              str(urdf)))
    loop = Loop(tmp_path, params, 0.2)
    try:
        assert loop.wait(120) == 0, loop.plant.output()
    finally:
        codes = loop.stop()
    assert codes == [0, 0, 0], (loop.controller.output(), loop.trajectory.output())
    assert ("the URDF's <dynamics friction damping> of ['shoulder_pan_joint'"
            in loop.plant.output()), loop.plant.output()


def test_the_foxglove_layout_names_only_what_the_run_records(recorded, values):
    """config/ur5.foxglove.json: every topic it names is in the recording, each index its label.

    Its plots index controller_state/<joint>'s position and friction's effort; the indices must
    land on e and u_friction, and on the joint, as the recorded messages name them.
    """
    layout = json.loads((CONFIG / "ur5.foxglove.json").read_text())
    recorded_topics = {topic for topic, _, _ in read_messages(recorded)}
    panels = layout["configById"]
    assert panels["3D!arm"]["layers"]["urdf"]["topic"] in recorded_topics
    wanted = {"e": 0, "u_friction": 0, "friction": 0}
    for panel in panels.values():
        for path in panel.get("paths", []):
            topic, field, index = re.fullmatch(PATH, path["value"]).groups()
            assert topic in recorded_topics, topic
            first = next(m for t, _, m in read_messages(recorded, [topic]))
            if topic == "/friction":
                assert field == "effort" and path["label"] == "friction"
                joint = values["plant"]["joints"][int(index)]
                assert first.name[int(index)] == joint and joint.replace("_joint", "") in \
                    panel["title"]
                wanted["friction"] += 1
            else:
                label = first.name[int(index)]
                assert field == "position" and label in ("e", "u_friction"), label
                wanted[label] += 1
    assert wanted == {"e": 6, "u_friction": 6, "friction": 6}, wanted


def test_the_arm_study_through_the_nodes_gives_the_core_s_records(tmp_path):
    """Check ``study --study arm.yaml`` through the nodes against the core's records.

    Each case and condition is recorded, each joint's figures from the bag equal the core's
    run (the nodes' last cycle at t = 3 s is one sample more than the core's 3 s), the payload
    attached in the run.
    """
    from ros_harness import command
    out = tmp_path / "arm"
    done = command("study", "--study", "arm.yaml", "--cases", "case3-adaptive", "--duration",
                   "3.0", "--composed", "--output", out, "--json", timeout=900)
    assert done.returncode == 0, done.stderr
    ros = json.loads(done.stdout)
    definition = arm_study.load_arm_study("arm.yaml")
    (case,) = [c for c in definition.cases if c.case == "case3-adaptive"]
    assert [r["condition"] for r in ros] == ["nominal", "payload"]
    for record in ros:
        core, _ = arm_study.run_case(definition, case, record["condition"], 3.0 + T)
        assert record["joints"] == core["joints"]
        assert record["rms_e_last1s"] == core["rms_e_last1s"], record["condition"]
        assert record["max_abs_u"] == core["max_abs_u"], record["condition"]
        assert not record["diverged"]
        assert (out / f"case3-adaptive-{record['condition']}" / "bag").is_dir()
    report = (out / "arm.md").read_text()
    assert "Through the nodes in lockstep, each run in one process" in report
    assert "The offline core, same cases" in report and (out / "figures" / "arm.png").is_file()


# The wrists' adaptation of ur5.yaml (gamma 500) has a delay margin under 1 ms, below this
# host's loop delay (doc/arm.md, "On the wall clock"); this is a setting that holds at 2 ms.
# Named with the node: beside ur5.yaml's /** section a plain -p loses to its controller section.
WRISTS = ("wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
WALL_CLOCK_WRISTS = [f"controller:{joint}.{name}:={value}" for joint in WRISTS
                     for name, value in (("k1", 30.0), ("gamma", "[10.0,10.0,10.0,10.0]"))]


def test_on_the_wall_clock_the_arm_waits_braked_and_stays_within_its_effort_limits(
        observer, tmp_path, values):
    """Check the UR5 on the wall clock: braked until commanded, never beyond its effort limits.

    Released from the start, gravity took the shoulder down before the controller's first
    command reached it (5 cm in one run) and its law faulted. Whether the arm then tracks
    without a fault is the host's: the wrists (0.1 kg m^2 behind 28 N m) fault in about half
    the runs here, and in one fresh-clone CI run, with commands up to 40 ms late, every joint
    did (doc/arm.md). What must hold whatever the host does: a fault is logged with its reason
    and halts the run's report, and no command, a faulting law's included, exceeds the URDF's
    effort.
    """
    topics = {joint: f"/controller_state/{joint}" for joint in P.joint_names(values["plant"])}
    for topic in topics.values():
        observer.record(JointState, topic)
    wall = ("-p", "lockstep:=false")
    controller = [*wall, *(arg for change in WALL_CLOCK_WRISTS for arg in ("-p", change))]
    loop = Loop(tmp_path, UR5, 3.0, plant=wall, controller=controller, trajectory=wall,
                ready=lambda: [observer.wait_matched(topic) for topic in topics.values()])
    try:
        assert loop.wait(120) == 0, loop.plant.output()
    finally:
        codes = loop.stop()
    assert codes[1:] == [0, 0], (loop.controller.output(), loop.trajectory.output())
    output = loop.controller.output()
    faulted = set(re.findall(r"the law of (\w+) faulted \(\w[\w ]*\) at t = ", output))
    assert ("halted_at=" in output) == bool(faulted), output
    for joint in arm.body(values["plant"]).joints:
        run = controller_series(observer.received(topics[joint.name]))
        start = P.joint_values(values["plant"], joint.name)["initial_position"]
        assert run["x"][0] == start, joint.name           # the first state: braked, at rest
        assert np.all(np.isfinite(run["u"])) and np.abs(run["u"]).max() <= joint.effort
        # The law ran through the run: its states span it, and dense enough to mean something.
        # How many the controller answered is the host's (states past max_state_age are not
        # answered): 1998 of the 3000 in one run of the serial stage.
        assert (run["t_ns"][-1] - run["t_ns"][0]) / 1e9 > 2.5 and run["t_ns"].size > 1000, (
            joint.name, run["t_ns"].size)
        if joint.name not in faulted:       # a drive's following-error limit held it
            assert np.abs(run["e"]).max() <= 0.05, joint.name
