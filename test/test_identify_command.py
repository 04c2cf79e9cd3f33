# SPDX-License-Identifier: Apache-2.0
"""``identify`` as a user runs it: both experiments through the nodes, recorded, then fitted.

And the same fit from the bags alone.
"""
import numpy as np
import pytest

from friction_servo_ros import identify as I
from friction_servo_ros import parameters as P
from friction_servo_ros.commands.experiment import run_experiment
from friction_servo_ros.recording.signals import load_signals

from ros_harness import command

# one worker for the module: its tests share the identification of a session fixture
pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("test_identify_command")]


# session, not module: under xdist a worker can run another module's test between two of
# these, which ends a module fixture and makes its runs again (it did, twice a run)
@pytest.fixture(scope="session")
def identified(tmp_path_factory):
    """``identify --composed``: each experiment's nodes, the recorder among them, in one process.

    The experiments are the same as with separate processes (``run_experiment`` starts either;
    test_recording.py runs both ways), and the recorder in the loop's process loses nothing
    beside a second worker. The force experiment in separate processes is
    test_a_force_experiment_through_separate_processes_is_the_core_s.
    """
    output = tmp_path_factory.mktemp("identify")
    done = command("identify", "--composed", "--output", output, timeout=900)
    assert done.returncode == 0, done.stdout + done.stderr
    return output, done


def test_identify_through_the_nodes_meets_the_targets_and_writes_its_files(identified):
    output, done = identified
    values = P.load_params_file(output / I.IDENTIFIED)["plant"]
    true = I.truth({})
    assert values["friction.model"] == "lugre"
    for name, bound in (("fc", 0.02), ("fs", 0.02), ("vs", 0.02), ("fv", 0.02), ("sigma0", 0.1),
                        ("sigma1", 0.1)):
        key = f"friction.{name}"
        assert values[key] == pytest.approx(true[key], rel=bound), name
    report = (output / I.REPORT).read_text()
    assert "| `friction.sigma0` |" in report and "| static |" in report and "| dynamic |" in report
    assert "Identified model: **lugre** (true: lugre)" in done.stdout
    for name in ("static_map.png", "presliding.png"):
        assert (output / "figures" / name).stat().st_size > 10_000
    for experiment in ("static", "dynamic"):
        assert (output / experiment / "bag" / "metadata.yaml").is_file()


def test_the_recorded_experiments_are_the_core_s_bit_for_bit(identified):
    output, _ = identified
    for name, run in (("static", I.run_static_offline), ("dynamic", I.run_dynamic_offline)):
        recorded = load_signals(output / name / "bag")
        values = P.load_params_file(output / f"{name}.yaml")
        core = run(values, recorded.t[-1] + recorded.period)
        for signal in "txvu":
            np.testing.assert_array_equal(
                getattr(recorded, signal),
                getattr(core, signal)[: recorded.t.size],
                err_msg=f"{name} {signal}",
            )


def test_the_bags_alone_give_the_same_identification_in_either_order(identified, tmp_path):
    output, _ = identified
    done = command("identify", "--bags", output / "dynamic" / "bag", output / "static" / "bag",
                   "--output", tmp_path, timeout=600)
    assert done.returncode == 0, done.stderr
    assert P.load_params_file(tmp_path / I.IDENTIFIED) == P.load_params_file(output / I.IDENTIFIED)
    assert "(true: lugre)" in done.stdout        # the truth from the run's params copy


def test_bad_input_gets_a_clear_error_and_writes_nothing(identified, tmp_path):
    output, _ = identified
    corrupt = tmp_path / "corrupt.mcap"
    corrupt.write_bytes(b"not a bag at all" * 100)
    cases = [
        (("--bags", corrupt), "not an MCAP file"),
        (("--bags", output / "dynamic" / "bag"), "constant-velocity plateaus"),
        (("--bags", output / "static" / "bag"), "the mass must be given"),
        (("--mass", "-1"), "--mass must be > 0"),
        (("--params-file", tmp_path / "missing.yaml"), "no parameter file"),
        (("--composed", "--offline"), "--composed runs the nodes, --offline the core"),
        (("--bags", corrupt, "--composed"), "--bags fits recordings"),
    ]
    for i, (args, message) in enumerate(cases):
        out = tmp_path / f"out{i}"
        done = command("identify", *args, "--output", out, timeout=300)
        assert done.returncode == 2 and message in done.stderr, (args, done.stderr)
        assert not (out / I.IDENTIFIED).exists()


# Alone: its recorder is another process, and identify's once missed 7 consecutive states of
# the 16500 beside a second worker (before the test domains were coordinated).
@pytest.mark.serial
def test_a_force_experiment_through_separate_processes_is_the_core_s(tmp_path):
    """Check force_source_node, the plant and the recorder as three processes, bit for bit."""
    values, _ = I.dynamic_experiment(I.plant_values(None), level=1.0)
    duration = 2.0                  # into the ramp, 0.72 N by its end: pre-sliding
    params = P.write_params_file(tmp_path / "dynamic.yaml", values, "a short force experiment")
    bag = run_experiment(params, duration, tmp_path / "dynamic", log=lambda _: None,
                         force_source=True)
    recorded = load_signals(bag)
    core = I.run_dynamic_offline(values, duration + recorded.period)
    assert recorded.t.size == int(round(duration * P.defaults(P.PLANT)["rate"])) + 1
    for signal in "txvu":
        np.testing.assert_array_equal(getattr(recorded, signal),
                                      getattr(core, signal)[: recorded.t.size], err_msg=signal)
    assert recorded.u[-1] > 0.7 and recorded.x[-1] > 0.0        # the profile drove the axis


def test_force_source_node_refuses_a_bad_profile_with_the_reason():
    done = command("force_source_node", "--ros-args", "-p", "profile.times:=[0.0, 1.0]",
                   "-p", "profile.forces:=[0.0]", timeout=120)
    assert done.returncode == 2 and "as many times as forces" in done.stderr, done.stderr
