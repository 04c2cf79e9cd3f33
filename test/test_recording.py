# SPDX-License-Identifier: Apache-2.0
"""Recording a lockstep run to MCAP and reading it with two independent readers; analysis."""
import json
import re
import signal
import time

import numpy as np
import pytest
from sensor_msgs.msg import JointState
import yaml

from friction_servo_ros import parameters as P
from friction_servo_ros.commands.experiment import match_before_plant, wait_until_matched
from friction_servo_ros.recording.analysis import load_run
from friction_servo_ros.recording.bag import CHUNK_SIZE, BagCutShort, BagError, read_messages

from ros_harness import CONFIG, NodeProcess, Observer, command, commands_sent, figures

pytestmark = pytest.mark.ros

RUN_TOPICS = [
    "/joint_states",
    "/friction",
    "/reference",
    "/command",
    "/controller_state",
    "/clock",
]


def bag_metadata(bag) -> dict:
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def recorded_counts(bag) -> dict:
    """Messages per topic, as the recorder wrote them into metadata.yaml."""
    return {t["topic_metadata"]["name"]: t["message_count"]
            for t in bag_metadata(bag)["topics_with_message_count"]}


def record(tmp_path, duration, params="case3.yaml", kill_recorder=None, recorder_file_limit=0,
           observers=0):
    """Record one run.

    ``kill_recorder(recorder)``, if given, runs once the plant has started. ``observers``: test
    subscribers of the state topic besides the controller and the recorder (the plant waits for
    all of them, or it might start before the recorder subscribed).
    """
    bag = tmp_path / "bag"
    common = ["--params-file", str(CONFIG / params)]
    recorder = NodeProcess("recorder_node", "-p", f"output:={bag}", log_dir=tmp_path,
                           file_size_limit=recorder_file_limit)
    controller = NodeProcess("controller_node", *common, log_dir=tmp_path)
    trajectory = NodeProcess("trajectory_node", *common, log_dir=tmp_path)
    wait_until_matched(recorder, match_before_plant({}))
    plant = NodeProcess(
        "plant_node",
        *common,
        "-p",
        f"duration:={duration}",
        "-p",
        f"wait_for_subscribers:={2 + observers}",
        "-p",
        "wait_for_clock_subscribers:=2",
        log_dir=tmp_path,
    )
    try:
        if kill_recorder:
            kill_recorder(recorder)
        assert plant.wait(timeout=600) == 0, plant.output()
    finally:
        codes = [p.stop() for p in (plant, controller, trajectory, recorder)]
    return bag, codes, controller, recorder


def test_a_recorded_run_holds_every_message_and_two_readers_agree(tmp_path):
    bag, codes, controller, _ = record(tmp_path, 2.0)
    assert codes[:3] == [0, 0, 0] and codes[3] == 0
    meta = bag_metadata(bag)
    counts = recorded_counts(bag)
    # Recorded counts equal published counts: the controller published one command and one
    # controller state per cycle it ran (the plant's 2000 and the final state's).
    sent = figures(controller.output(), "controller")
    assert counts["/controller_state"] == int(sent["cycles"]) >= 2000
    assert counts["/command"] == commands_sent(sent)
    assert counts["/joint_states"] == counts["/friction"] >= 2001
    assert meta["storage_identifier"] == "mcap" and meta["message_count"] == sum(counts.values())
    decoded = {}
    for topic, _, msg in read_messages(bag):
        decoded.setdefault(topic, []).append(msg)
    assert {t: len(m) for t, m in decoded.items()} == counts
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        by_rosbags = {}
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            by_rosbags.setdefault(connection.topic, []).append(msg)
    assert {t: len(m) for t, m in by_rosbags.items()} == counts
    a, b = decoded["/controller_state"][-1], by_rosbags["/controller_state"][-1]
    assert list(a.name) == list(b.name) and np.array_equal(a.position, b.position)
    run = load_run(bag)
    assert run.t.size >= 2000 and not run.metrics()["diverged"]
    assert run.metrics()["rms_e_last1s"] < 1e-3


@pytest.mark.serial
def test_ten_seconds_at_1khz_lose_nothing(tmp_path):
    """Record 10,000 cycles, twice the publishers' history (LOCKSTEP_QOS), in full."""
    bag, codes, controller, _ = record(tmp_path, 10.0, params="case4.yaml")
    assert codes == [0, 0, 0, 0]
    counts = recorded_counts(bag)
    sent = figures(controller.output(), "controller")
    assert counts["/controller_state"] == int(sent["cycles"]) >= 10000
    assert counts["/command"] == commands_sent(sent)
    assert counts["/joint_states"] == counts["/friction"] >= 10001


@pytest.mark.serial
def test_a_recorder_killed_inside_the_run_leaves_everything_it_flushed_readable(tmp_path):
    """Check that a recorder killed inside the run leaves everything it flushed readable.

    SIGKILL two flush periods after the run reached 2 s of its 7: the file must hold the run
    from its start without a gap, up to at least what was recorded before those flushes, less
    the chunk still being filled (the writer keeps it in memory until it is full).
    """
    # 7 s: the kill comes 1.5 s of wall time after the 2 s mark, so at 4-5 s of sim time
    duration, flush = 7.0, P.defaults(P.RECORDER)["flush_period"]
    seen = {}
    with Observer() as observer:
        observer.record(JointState, "joint_states")

        def kill(recorder):
            observer.wait_for(lambda: observer.count("joint_states") >= 2000, 60, "2 s of the run")
            seen["before_flushes"] = stamp_s(observer.received("joint_states")[-1])
            time.sleep(2 * flush + 0.5)
            seen["at_kill"] = stamp_s(observer.received("joint_states")[-1])
            assert recorder.kill() == -signal.SIGKILL
        bag, codes, _, _ = record(tmp_path, duration, kill_recorder=kill, observers=1)
    assert codes[:3] == [0, 0, 0]                       # the loop runs on without its recorder
    assert seen["at_kill"] < duration - 1.0, seen       # well inside the run
    assert not (bag / "metadata.yaml").exists()
    with pytest.warns(BagCutShort, match="cut short"):
        messages = list(read_messages(bag))
    # each state once, save t_0, which the plant offers again while no first command has come
    stamps = [stamp_s(m) for topic, _, m in messages if topic == "/joint_states"]
    states = np.unique(stamps)
    assert len(stamps) - len(states) == stamps.count(0.0) - 1
    # Without a gap from the start up to at least what came before those flushes, less the
    # chunk being filled. After that a gap is the recorder's own lag: starved on a loaded
    # machine just before the kill, it once missed 0.27 s of states (the lockstep publisher
    # keeps 1000 for a slow reader) and had recorded two more; a run it is not killed in
    # loses nothing (test_ten_seconds_at_1khz_lose_nothing).
    period = 1.0 / P.defaults(P.PLANT)["rate"]
    gapless = np.abs(states - np.arange(len(states)) * period) < 1e-9
    whole = len(states) if gapless.all() else int(np.argmin(gapless))
    assert whole > 0 and np.all(np.diff(states) > 0)
    bytes_per_sim_s = (bag / "bag_0.mcap").stat().st_size / states[-1]
    assert states[whole - 1] >= seen["before_flushes"] - CHUNK_SIZE / bytes_per_sim_s, \
        (states[whole - 1], states[-1], seen)
    done = command("analyze", bag)
    assert done.returncode == 0 and "was not closed by its recorder" in done.stderr
    assert "is cut short" in done.stderr
    assert {topic for topic, _, _ in messages} >= {
        "/joint_states",
        "/command",
        "/controller_state",
    }


def stamp_s(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_a_full_disk_ends_the_recorder_with_the_reason_and_keeps_what_was_written(tmp_path):
    limit = 256 * 1024        # bytes the recorder may write to a file: then its disk is full
    bag, codes, _, recorder = record(tmp_path, 3.0, recorder_file_limit=limit)
    assert codes == [0, 0, 0, 2]                # the loop carries on without its recorder
    assert "cannot write to" in recorder.output() and "File too large" in recorder.output()
    assert not (bag / "metadata.yaml").exists()
    with pytest.warns(BagCutShort, match="cut short"):
        messages = list(read_messages(bag))     # everything up to the last complete chunk
    assert len(messages) > 1000
    assert (bag / "bag_0.mcap").stat().st_size <= limit
    done = command("analyze", bag)
    assert done.returncode == 0 and "was not closed by its recorder" in done.stderr


def test_analysis_of_bad_files_gives_clear_errors(tmp_path):
    not_mcap = tmp_path / "x.mcap"
    not_mcap.write_bytes(b"this is no mcap file at all")
    with pytest.raises(BagError, match="not an MCAP file"):
        list(read_messages(not_mcap))
    with pytest.raises(BagError, match="no bag at"):
        list(read_messages(tmp_path / "missing"))
    done = command("analyze", not_mcap)
    assert done.returncode == 2 and "not an MCAP file" in done.stderr
    missing = command("analyze", tmp_path / "missing")
    assert missing.returncode == 2 and f"no bag at {tmp_path / 'missing'}" in missing.stderr


def test_an_unwritable_output_is_a_clear_error(tmp_path):
    blocked = tmp_path / "file"
    blocked.write_text("x")
    done = command("recorder_node", "--ros-args", "-p", f"output:={blocked}/bag")
    assert done.returncode == 2 and "cannot write a bag" in done.stderr


@pytest.mark.parametrize("composed",
                         [pytest.param((), marks=pytest.mark.install), ("--composed",)],
                         ids=["processes", "composed"])
def test_experiment_runs_records_and_analyses(composed, tmp_path):
    out = tmp_path / "run"
    done = command(
        "experiment",
        "--params-file",
        "case2.yaml",
        "--duration",
        "0.5",
        "--output",
        out,
        *composed,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"bag: {out / 'bag'}" in done.stdout
    # progress from the plant's /diagnostics while the nodes ran: off a terminal, plain lines
    last = done.stderr.strip().splitlines()[-1]
    assert re.fullmatch(
        r"\[#{30}\] sim 0\.50 / 0\.5 s, wall [\d.]+ s, [\d.]+x real time, 500 cycles", last
    ), done.stderr
    pngs = {p.name for p in (out / "figures").glob("*.png")}
    assert pngs == {"tracking.png", "error.png", "control.png", "estimates.png", "friction.png",
                    "friction_velocity.png"}
    analysed = command("analyze", out / "bag", "--json")
    record = json.loads(analysed.stdout)[0]
    assert (record["k1"], record["gamma"], record["regressors"]) == (10.0, 0.1, "case2")
    assert not record["diverged"] and record["rms_e"] < 0.05


@pytest.mark.serial
def test_replay_republishes_with_recorded_timing_and_drives_a_live_controller(tmp_path):
    out = tmp_path / "recorded"
    done = command(
        "experiment", "--params-file", "case2.yaml", "--duration", "1.0", "--output", out
    )
    assert done.returncode == 0, done.stderr
    nodes = []
    with Observer() as observer:
        observer.record(JointState, "controller_state")
        try:
            # a live plant and controller, and the recorded reference for the trajectory node
            common = ["--params-file", str(CONFIG / "case2.yaml")]
            nodes += [NodeProcess("controller_node", *common, log_dir=tmp_path),
                      NodeProcess("replay_node", "-p", f"bag:={out / 'bag'}", "-p",
                                  "topics:=[/reference]", "-p", "speed:=5.0",
                                  "-p", "wait_for_subscribers:=1", log_dir=tmp_path)]
            observer.wait_matched("controller_state")
            nodes.append(NodeProcess("plant_node", *common, "-p", "duration:=0.8",
                                     "-p", "wait_for_clock_subscribers:=0", log_dir=tmp_path))
            assert nodes[2].wait(timeout=120) == 0, nodes[2].output()
            assert nodes[1].wait(timeout=60) == 0, nodes[1].output()
            assert [p.stop() for p in nodes] == [0, 0, 0]
            states = observer.received("controller_state")
        finally:
            for node in nodes:
                node.stop()
    e = np.array([m.position[list(m.name).index("e")] for m in states])
    # the recorded reference is the trajectory node's, bit for bit: the run is the offline one
    from test_nodes_lockstep import offline
    core = offline(CONFIG / "case2.yaml", 0.8)
    assert len(e) >= 800
    np.testing.assert_array_equal(e[:800], core.e[:, 0])


def test_replay_of_a_missing_bag_is_a_clear_error(tmp_path):
    done = command("replay_node", "--ros-args", "-p", f"bag:={tmp_path / 'nothing'}")
    assert done.returncode == 2 and "no bag at" in done.stderr


def test_the_study_through_the_nodes_reports_and_composed_gives_the_same_records(tmp_path):
    study = ("--cases", "case1", "case3", "--duration", "0.5", "--json")
    processes = command("study", *study, "--output", tmp_path / "four", timeout=900)
    assert processes.returncode == 0, processes.stderr
    records = json.loads(processes.stdout)
    assert [r["case"] for r in records] == ["case1", "case3"]
    assert (records[0]["k1"], records[1]["k1"]) == (10.0, 80.0)
    report = (tmp_path / "four" / "report.md").read_text()
    assert "## Through the nodes" in report and "## The offline core, same cases" in report
    assert (tmp_path / "four" / "figures" / "cases" / "tracking.png").is_file()
    assert (tmp_path / "four" / "case1" / "bag" / "metadata.yaml").is_file()
    composed = command("study", *study, "--composed", "--output", tmp_path / "one", timeout=900)
    assert composed.returncode == 0, composed.stderr
    assert json.loads(composed.stdout) == records
    assert "in one process (servo_loop)" in (tmp_path / "one" / "report.md").read_text()


@pytest.mark.serial
def test_a_study_on_the_wall_clock_records_every_topic_with_the_qos_offered(tmp_path):
    """Check that a wall-clock study records every topic with the QoS its publishers offer.

    A study's case whose file turns lockstep off runs as a wall-clock experiment. There the
    controller and the plant offer volatile topics; the recorder, which takes them transient
    local where a lockstep run offers that, asks for what its publishers offer (as ros2 bag
    record does) instead of failing to match.
    """
    params = P.write_params_file(tmp_path / "wall.yaml", {"/**": {"lockstep": False},
                                                          "controller": {"regressor": "pid",
                                                                         "gamma": [0.0],
                                                                         "k1": 50.0,
                                                                         "u_max": 100.0}})
    study = tmp_path / "wall_study.yaml"
    study.write_text(f"duration: 2.0\ncases:\n  - {{case: pid, params: {params}}}\n")
    done = command("study", "--study", study, "--output", tmp_path / "run", timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert (tmp_path / "run" / "report.md").is_file()
    assert re.search(r"^pid\s+PID-type\s+pid\s+50\s", done.stdout, re.M), done.stdout
    bag = tmp_path / "run" / "pid" / "bag"
    counts = {}
    for topic, _, msg in read_messages(bag, topics=["/reference", "/command", "/joint_states"]):
        counts[topic] = counts.get(topic, 0) + (len(msg.points) if topic == "/reference" else 1)
    # 1.5 s of the reference, in messages of 20 points every 10 periods (wall_clock.batch)
    assert min(counts.get(t, 0) for t in ("/reference", "/command", "/joint_states")) > 500, counts
    for log in ("recorder", "trajectory"):
        assert (
            "incompatible"
            not in (tmp_path / "run" / "pid" / "logs" / f"{log}.log").read_text().lower()
        )


@pytest.mark.parametrize("composed", [(), ("--composed",)], ids=["processes", "composed"])
def test_a_group_effort_command_is_recorded_with_its_own_type(composed, tmp_path):
    """Check that a group effort /command is recorded as std_msgs/Float64MultiArray.

    The recorder takes the type its publisher offers, in its own process and in servo_loop's.
    """
    group = {"command_format": "float64_multi_array", "command_joints": ["axis", "other"]}
    params = P.write_params_file(
        tmp_path / "group.yaml",
        {"controller": {**group, "regressor": "pid", "gamma": [0.0],
                        "following_error_limit": 0.1}, "plant": group},    # as pid.yaml
    )
    done = command("experiment", "--params-file", params, "--duration", "0.5", "--output",
                   tmp_path / "run", *composed, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    commands = [m for t, _, m in read_messages(tmp_path / "run" / "bag", topics=["/command"])]
    assert len(commands) >= 500 and all(len(m.data) == 2 and m.data[1] == 0.0 for m in commands)
