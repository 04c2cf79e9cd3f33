# SPDX-License-Identifier: Apache-2.0
"""The nodes in sim-time lockstep, bit for bit the offline core.

Every paper case and every feature runs through the nodes composed in one process
(``servo_loop``, recording in the process), three runs side by side, each in a domain of its
own; the three nodes as separate processes over real DDS on loopback run both executors and a
ros2_control-style group command here, and the other node tests run them too.
"""

import numpy as np
import pytest

from friction_servo_ros import parameters as P
from friction_servo_ros.core.closed_loop import simulate
from friction_servo_ros.recording.bag import read_messages
from friction_servo_ros.study import load_study

from oracle import reference
from ros_harness import CONFIG, EXACT, Loop, composed_runs
from test_oracle_agreement import FEATURE_DURATION, FEATURES, feature_file_values, full_values

_, CASES = load_study()
# The PID-type runs differ only in k1, which reaches the law the same way for every value: the
# lowest and the highest of the study's gains stand for all six (the offline study runs them all).
RUNS = [(case, k1) for case in CASES for k1 in case.runs()
        if k1 is None or k1 in (min(case.runs()), max(case.runs()))]
# Bit for bit over the first second, every path of the law has run (the adaptation transient
# is there); the study's 5 s only repeat them. A feature whose effect comes later runs longer:
# the quintic moves at 3.7-4.9 s, the sweep's second level starts at 2.5 s.
DURATION = 1.0
FEATURE_DURATIONS = {"quintic": FEATURE_DURATION, "sweep": FEATURE_DURATION}


# one worker for the module: its tests share the runs of a module fixture
pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("test_nodes_lockstep")]


def controller_series(messages) -> dict:
    """controller_state messages as arrays by label, in stamp order (one entry per cycle)."""
    by_stamp = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec: m for m in messages}
    ordered = [by_stamp[s] for s in sorted(by_stamp)]
    names = list(ordered[0].name)
    values = np.array([list(m.position) for m in ordered])
    return {"t_ns": np.array(sorted(by_stamp)), **{n: values[:, i] for i, n in enumerate(names)}}


def run_loop(observer, tmp_path, params_file, duration, controller=(), plant=(), trajectory=()):
    loop = Loop(tmp_path, params_file, duration, controller=controller, plant=(*EXACT, *plant),
                trajectory=trajectory, ready=lambda: observer.wait_matched("controller_state"))
    try:
        assert loop.wait(timeout=300) == 0, loop.plant.output()
        # The last cycle's messages may still be on their way.
        count = int(round(duration * rate_of(params_file)))
        # The observer's Python thread may lag the loop by many messages: allow it to catch up.
        observer.wait_for(lambda: observer.count("controller_state") >= count,
                          10 + count / 100, f"{count} controller states")
    finally:
        codes = loop.stop()
    assert codes[1:] == [0, 0], (loop.controller.output(), loop.trajectory.output())
    return controller_series(observer.received("controller_state")), loop


def rate_of(params_file) -> float:
    values = P.load_params_file(params_file) if params_file else {"controller": {}}
    return values["controller"].get("rate", P.defaults(P.CONTROLLER)["rate"])


def offline(params_file, duration, k1=None):
    values = P.load_params_file(params_file)
    control, regressor = P.controller({**values["controller"], **({"k1": k1} if k1 else {})})
    return simulate(P.plant_config(values["plant"]), control, regressor,
                    P.trajectory(values["trajectory"]), duration, rate_of(params_file))


def assert_equals_core(ros: dict, core) -> None:
    """Assert that the run's controller states are the offline core's, bit for bit."""
    steps = core.t.size
    assert np.array_equal(ros["t_ns"][:steps] / 1e9, core.t)
    np.testing.assert_array_equal(ros["x"][:steps], core.x[:, 0])
    np.testing.assert_array_equal(ros["u"][:steps], core.u[:, 0])
    np.testing.assert_array_equal(ros["e"][:steps], core.e[:, 0])
    theta = np.stack([ros[f"theta.{label}"] for label in core.labels], axis=1)[:steps]
    np.testing.assert_array_equal(theta, core.theta[:, 0])


def bag_series(bag) -> dict:
    """Return the controller states recorded in ``bag``, as ``controller_series`` does."""
    return controller_series([m for _, _, m in read_messages(bag, ["/controller_state"])])


def recorded_series(result) -> dict:
    """Return the controller states of a composed run (a ``composed_runs`` result)."""
    status, output, bag = result
    assert status == 0, output
    return bag_series(bag)


RUN_IDS = [f"{c.case}-{k or ''}" for c, k in RUNS]


# session, not module: under xdist a worker can run another module's test between two of
# these, which ends a module fixture and makes its runs again (it did, twice a run)
@pytest.fixture(scope="session")
def composed(tmp_path_factory):
    """Run every paper case and every feature through the composed nodes, side by side.

    Returns (params, runs): {run id: (parameter file, duration, k1)} and {run id: (exit status,
    output, bag)}; the paper cases by ``RUN_IDS``, the features by name.
    """
    folder = tmp_path_factory.mktemp("lockstep")
    runs, params = {}, {}
    for (case, k1), name in zip(RUNS, RUN_IDS):
        params[name] = (case.params_file, DURATION, k1)
        runs[name] = ["-p", f"k1:={k1}"] if k1 else []
    for feature in NODE_FEATURES:
        params[feature] = (feature_params(feature, folder), FEATURE_DURATIONS.get(feature,
                                                                               DURATION), None)
        runs[feature] = []
    args = {name: ["--params-file", str(params[name][0]), "-p", f"duration:={params[name][1]}",
                   *extra] for name, extra in runs.items()}
    return params, composed_runs(args, folder)


@pytest.mark.parametrize("run_id", RUN_IDS)
def test_lockstep_run_of_each_paper_case_equals_the_offline_core(run_id, composed):
    params, runs = composed
    params_file, duration, k1 = params[run_id]
    assert_equals_core(recorded_series(runs[run_id]), offline(params_file, duration, k1))


def test_two_runs_of_one_configuration_are_identical_with_either_executor(observer, tmp_path):
    first, loop = run_loop(observer, tmp_path, CONFIG / "case2.yaml", 0.5)
    assert "no EventsExecutor" not in loop.plant.output()     # the default really is events
    observer.forget("controller_state")
    single = ("-p", "executor:=single")
    second, _ = run_loop(observer, tmp_path, CONFIG / "case2.yaml", 0.5, controller=single,
                         plant=single, trajectory=single)
    for key in ("t_ns", "x", "x_dot", "u", "theta.m", "theta.coulomb", "theta.viscous"):
        np.testing.assert_array_equal(first[key][:500], second[key][:500])


# Every feature the oracle checks on the core, and what it cannot take: measurement noise and
# the constant-velocity sweep.
# A start the axis (at x = 0) is near: case 3's sampled mass adaptation does not survive a large
# initial error.
SWEEP = {"profile": "sweep", "sweep.velocities": [0.05, -0.1], "sweep.segment": 2.0,
         "sweep.ramp": 0.5, "sweep.start": 0.002}
NODE_FEATURES = {
    **FEATURES,
    "noise": {"plant": {"noise.position_std": 1e-5, "noise.velocity_std": 1e-3, "noise.seed": 7}},
    "sweep": {"trajectory": SWEEP},
    # a static map other than LuGre's, at the measured velocity (the oracle has neither)
    "static_measured": {
        "controller": {
            "law": "static_feedforward",
            "feedforward_velocity": "measured",
            "friction.model": "tustin",
        }
    },
}


def feature_values(feature: str) -> dict:
    """Return the parameter values of a feature's run, per node: case 3 with ki 0 under it."""
    base = feature_file_values("ki")
    base["controller"]["ki"] = 0.0
    return {n: {**base.get(n, {}), **NODE_FEATURES[feature].get(n, {})}
            for n in ("plant", "controller", "trajectory")}


def feature_params(feature: str, folder):
    return P.write_params_file(folder / f"{feature}.yaml", feature_values(feature))


@pytest.mark.parametrize("feature", NODE_FEATURES)
def test_each_feature_through_the_nodes_equals_the_offline_core(feature, composed):
    params_files, runs = composed
    params, duration, _ = params_files[feature]
    values = feature_values(feature)
    ros = recorded_series(runs[feature])
    core = offline(params, duration)
    assert_equals_core(ros, core)
    steps = core.t.size
    if feature == "sweep":       # the oracle has no sweep: its levels and start by hand
        t = core.t
        assert ros["xd"][0] == SWEEP["sweep.start"]
        for level, at in zip(SWEEP["sweep.velocities"], (1.5, 3.5)):
            assert ros["xd_dot"][np.searchsorted(t, at)] == pytest.approx(level, rel=1e-12)
        return
    # the reference the nodes followed is the profile's, by the oracle's own formula
    xd = reference(full_values(values)["trajectory"])
    by_hand = np.array([xd(t) for t in core.t])
    for i, label in enumerate(("xd", "xd_dot", "xd_ddot")):
        # the two ways of writing the polynomials cancel differently near the move's ends
        np.testing.assert_allclose(ros[label][:steps], by_hand[:, i], rtol=1e-12,
                                   atol=1e-12 * np.abs(by_hand[:, i]).max())


def test_a_ros2_control_style_axis_group_effort_commands_and_many_joint_states(observer, tmp_path):
    """Check a group effort command and a many-joint joint_states against the core.

    The controller commands a Float64MultiArray over a group's joints, as for ros2_control's
    JointGroupEffortController, and picks its joint out of a joint_states of several joints in
    another order; the plant takes that command: the run is the core's, bit for bit.
    """
    from std_msgs.msg import Float64MultiArray
    observer.record(Float64MultiArray, "command")
    group = (
        "-p",
        "command_format:=float64_multi_array",
        "-p",
        "command_joints:=[shoulder, axis, wrist]",
    )
    ros, loop = run_loop(observer, tmp_path, CONFIG / "case3.yaml", 1.0, controller=group,
                         plant=(*group, "-p", "state_joints:=[wrist, elbow, axis]"))
    assert_equals_core(ros, offline(CONFIG / "case3.yaml", 1.0))
    # what the observer saw of the commands (it may have matched after the first ones)
    commands = observer.received("command")
    assert len(commands) > 100
    assert all(len(m.data) == 3 and m.data[0] == 0.0 and m.data[2] == 0.0 for m in commands)
    assert {m.data[1] for m in commands} <= set(ros["u"])


@pytest.mark.parametrize(
    "node,args,message",
    [
        (
            "controller_node",
            ("-p", "command_joints:=[shoulder, wrist]"),
            "must name joint_name 'axis'",
        ),
        ("plant_node", ("-p", "state_joints:=[axis, axis]"), "each joint once"),
    ],
)
def test_a_joint_list_without_this_joint_is_refused_with_the_reason(node, args, message):
    from ros_harness import command
    done = command(node, "--ros-args", *args, timeout=120)
    assert done.returncode == 2 and message in done.stderr, done.stderr
