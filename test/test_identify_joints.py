# SPDX-License-Identifier: Apache-2.0
"""``identify --joints``: every joint of a robot, from one many-joint run of each experiment.

Through the nodes the joints run each experiment at once (one joint_states of every joint, one
command for all); each joint's fit must be the one of that joint identified alone through the
core, and meet the single axis's targets. The same from the robot's bags.
"""
from pathlib import Path

import pytest

from friction_servo_ros import identify as I
from friction_servo_ros import parameters as P
from friction_servo_ros.commands import identify as command_identify
from friction_servo_ros.core import identification as ID

SIX = Path(__file__).resolve().parents[1] / "config" / "six_joints.yaml"
# The heaviest joint and the lightest, each under a static loop tuned for its mass: the base's
# bristle damping ratio (0.18) is far below the default axis's (0.5), and under the 1 kg loop
# its Stribeck plateaus stick and slip.
JOINTS = ["base", "wrist3"]
LOOP_MASSES = {"base": 8.0, "wrist3": 0.3}
TARGETS = {"fc": 0.02, "fs": 0.02, "vs": 0.02, "fv": 0.02, "sigma0": 0.1, "sigma1": 0.1}


def joint_values(path) -> dict:
    """{joint: its identified values under the plain names} of an identified.yaml."""
    values = P.load_params_file(path)["plant"]
    return {joint: I.joint_plant(values, joint) for joint in P.joint_names(values)}


def identified_alone(plant: dict, loop_mass: float) -> dict:
    """Identify one joint through the core alone, on the samples its recordings hold.

    A recording holds the plant's last state too, at t = duration: one sample more than the
    core's run of that duration.
    """
    period = 1.0 / P.defaults(P.PLANT)["rate"]
    values, duration = I.static_experiment(plant, loop_mass=loop_mass)
    static = I.run_static_offline(values, duration + period)
    result = ID.identify_static_map(static)
    values, duration = I.dynamic_experiment(plant, ID.rest_level(result.static))
    dynamic = I.run_dynamic_offline(values, duration + period)
    return P.coerce(P.PLANT, ID.add_dynamic(result, static, dynamic).parameters())


@pytest.fixture(scope="session")
def identified_joints(tmp_path_factory):
    from ros_harness import command
    output = tmp_path_factory.mktemp("identify-joints")
    done = command("identify", "--params-file", SIX, "--joints", *JOINTS, "--loop-mass",
                   *(str(LOOP_MASSES[joint]) for joint in JOINTS), "--composed",
                   "--output", output, timeout=900)
    assert done.returncode == 0, done.stdout + done.stderr
    return output, done


@pytest.mark.ros
@pytest.mark.xdist_group("test_identify_joints")
def test_identify_joints_through_the_nodes_is_each_joint_identified_alone(identified_joints,
                                                                         tmp_path):
    from ros_harness import command
    output, done = identified_joints
    found = joint_values(output / I.IDENTIFIED)
    assert list(found) == JOINTS
    plant = P.load_params_file(SIX)["plant"]
    for joint in JOINTS:
        assert found[joint] == identified_alone(I.joint_plant(plant, joint), LOOP_MASSES[joint])
        true = I.truth(I.joint_plant(plant, joint))
        for name, bound in TARGETS.items():
            key = f"friction.{name}"
            assert found[joint][key] == pytest.approx(true[key], rel=bound), (joint, name)
        assert f"# Friction identification of {joint} of " in done.stdout
        assert (output / "figures" / joint / "presliding.png").is_file()
    # a --params-file for the plant and the model-based laws of a robot
    values = P.load_params_file(output / I.IDENTIFIED)
    for node in ("plant", "controller"):
        P.validate(P.TABLES[node], values[node])
        assert values[node]["joints"] == JOINTS
    # the robot's bags alone, each joint picked out of the many-joint messages
    again = command("identify", "--bags", output / "static" / "bag", output / "dynamic" / "bag",
                    "--joints", *JOINTS, "--output", tmp_path, timeout=600)
    assert again.returncode == 0, again.stderr
    assert joint_values(tmp_path / I.IDENTIFIED) == found


@pytest.mark.slow
def test_identify_joints_offline_writes_the_joint_scheme(tmp_path):
    assert command_identify.main(["--params-file", str(SIX), "--joints", "wrist3", "--offline",
                                  "--output", str(tmp_path)]) == 0
    values = P.load_params_file(tmp_path / I.IDENTIFIED)["controller"]
    assert values["joints"] == ["wrist3"] and values["wrist3.mass"] == pytest.approx(0.3, rel=1e-3)
    assert "# Friction identification of wrist3 of" in (tmp_path / I.REPORT).read_text()


@pytest.mark.parametrize("args,message", [
    (["--joints", "base"], "the --params-file must give the plant's joints"),
    (["--params-file", str(SIX), "--joints", "gripper"], "no joint gripper"),
    (["--params-file", str(SIX), "--joints", "--mass", "1.0"], "--mass is one axis's"),
    (["--params-file", str(SIX), "--joints", "--joint", "base"], "--joint fits one joint"),
    (["--params-file", str(SIX), "--joints", "--loop-mass", "1", "2"],
     "one per joint of --joints"),
    (["--loop-mass", "0"], "--loop-mass must be > 0 kg"),
])
def test_bad_joint_arguments_are_refused_with_the_reason(args, message, tmp_path, capsys):
    try:
        code = command_identify.main([*args, "--offline", "--output", str(tmp_path / "out")])
    except SystemExit as exit:      # the argument parser's refusal
        code = exit.code
    assert code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "out" / I.IDENTIFIED).exists()
