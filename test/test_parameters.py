# SPDX-License-Identifier: Apache-2.0
"""The parameter tables, the paper's parameter files, and the objects built from them."""
import math
from pathlib import Path

import pytest

from friction_servo_ros import parameters as P
from friction_servo_ros.core.friction import FrictionCoefficients

CONFIG = Path(__file__).resolve().parents[1] / "config"
STUDY_FILES = ("study.yaml", "comparison.yaml", "robustness.yaml", "arm.yaml")  # no --params-files
ARM_FILES = ("two_link.yaml", "ur5.yaml")      # a robot's --params-files (arm.py)
PARAMS_FILES = sorted(p for p in CONFIG.glob("*.yaml")
                      if p.name not in STUDY_FILES + ARM_FILES)


def test_every_parameter_is_described_and_its_default_is_valid():
    for node, table in P.TABLES.items():
        names = [p.name for p in table]
        assert len(names) == len(set(names)), node
        for parameter in table:
            assert parameter.description.endswith("."), parameter.name
            parameter.check(parameter.default)


@pytest.mark.parametrize("path", PARAMS_FILES, ids=lambda p: p.name)
def test_parameter_files_hold_only_known_well_typed_values_that_build(path):
    values = P.load_params_file(path)
    for node, table in P.TABLES.items():
        P.validate(table, values[node])
    P.plant_config(values["plant"])
    P.trajectory(values["trajectory"])
    P.controller(values["controller"])


@pytest.mark.parametrize("name", ARM_FILES)
def test_a_robots_parameter_files_hold_known_values_that_build(name):
    """A robot's file over the arm's tables: every value known, the arm built from it."""
    from friction_servo_ros import arm
    values = arm.load(CONFIG / name)
    for node in ("plant", "controller", "trajectory"):
        P.validate(P.TABLES[node], values[node])
    plant = arm.plant(values["plant"])
    assert list(plant.body.names) == values["plant"]["joints"]
    arm.laws(values["controller"])
    assert len(arm.references(values["trajectory"])) == plant.body.size


def test_paper_numbers_reach_the_objects():
    friction = P.plant_config({}).friction
    assert (friction.vs, friction.sigma0, friction.fv) == (0.001, 1e5, 0.4)
    assert friction.sigma1 == pytest.approx(math.sqrt(1e5))
    control, s = P.controller(P.load_params_file(CONFIG / "nn.yaml")["controller"])
    assert s.size == 100 and s.width_sq == 10.0 and control.k1 == 10.0 and control.gamma == [100.0]
    assert control.lambda_ == 50.0 and control.ki == 0.0 and control.k2 == 0.0


@pytest.mark.parametrize("name,value,reason", [
    ("k1", -1.0, r"k1 = -1.0 is outside \[0, inf\]"),
    ("k1", "10", "k1 must be a number, got '10'"),
    ("k1", True, "k1 must be a number, got True"),
    ("lambda", 0.0, r"lambda = 0.0 is outside \(0, inf\]"),
    ("gamma", [1.0, math.nan], "gamma must be finite"),
    ("regressor", "case9", "regressor = 'case9' is not one of pid, case1"),
    ("robust", "smc", "robust = 'smc' is not one of none, sgn, tanh, saturation"),
    ("terms", ["coulomb", "magic"], "terms = 'magic' is not one of"),
    ("k3", 1.0, "unknown parameter 'k3'"),
])
def test_bad_values_are_rejected_naming_the_limit(name, value, reason):
    with pytest.raises(ValueError, match=reason):
        P.validate(P.CONTROLLER, {name: value})


def test_inconsistent_combinations_are_rejected():
    with pytest.raises(ValueError, match="gamma has 3 entries"):
        P.controller({"regressor": "case4", "gamma": [1.0, 1.0, 1.0]})
    with pytest.raises(ValueError, match="pairs"):
        P.controller({"regressor": "nn", "nn.centres": [0.0, 1.0, 2.0]})
    with pytest.raises(ValueError, match="unknown friction model"):
        P.plant_config({"friction.model": "magic"})


def test_params_file_layout_and_errors(tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text("/**:\n  ros__parameters:\n    rate: 2000.0\n"
                    "plant:\n  ros__parameters:\n    friction:\n      fc: 2.0\n")
    values = P.load_params_file(good)
    assert values["plant"] == {"rate": 2000.0, "friction.fc": 2.0}
    assert values["controller"] == {"rate": 2000.0}
    corrupt = tmp_path / "corrupt.yaml"
    corrupt.write_text("plant: [unclosed\n")
    with pytest.raises(ValueError, match="cannot read parameter file"):
        P.load_params_file(corrupt)
    flat = tmp_path / "flat.yaml"
    flat.write_text("plant:\n  k1: 1.0\n")
    with pytest.raises(ValueError, match="no ros__parameters"):
        P.load_params_file(flat)


def test_friction_parameters_cover_every_coefficient():
    names = {p.name for p in P.PLANT}
    assert {f"friction.{n}" for n in FrictionCoefficients.names()} <= names


def test_integers_for_doubles_are_those_numbers_and_nothing_else_is_widened(tmp_path):
    path = tmp_path / "integers.yaml"
    path.write_text("/**:\n  ros__parameters:\n    rate: 500\n"
                    "controller:\n  ros__parameters:\n    k1: 80\n    gamma: [10, 1.5]\n"
                    "    nn:\n      nodes_position: 4\n"
                    "plant:\n  ros__parameters:\n    duration: 2\n    friction:\n      fc: 1\n")
    values = P.load_params_file(path)
    assert [(v, type(v)) for v in (values["controller"]["k1"], values["plant"]["duration"],
                                   values["plant"]["friction.fc"], values["trajectory"]["rate"])] \
        == [(80.0, float), (2.0, float), (1.0, float), (500.0, float)]
    assert values["controller"]["gamma"] == [10.0, 1.5]
    assert all(type(g) is float for g in values["controller"]["gamma"])
    assert type(values["controller"]["nn.nodes_position"]) is int     # an integer stays one
    P.validate(P.CONTROLLER, values["controller"])
    k1 = next(p for p in P.CONTROLLER if p.name == "k1")
    assert k1.coerce(True) is True and k1.coerce("80") == "80"         # left for check() to refuse


def test_a_params_file_written_by_the_package_has_no_yaml_aliases(tmp_path):
    """Check that a list shared by two nodes is written twice, not as a YAML alias.

    rcl refuses aliases ("Will not support aliasing").
    """
    joints = ["axis", "other"]
    path = P.write_params_file(tmp_path / "p.yaml", {"plant": {"command_joints": joints},
                                                     "controller": {"command_joints": joints}})
    text = path.read_text()
    assert "&" not in text and "*" not in text
    assert P.load_params_file(path)["controller"]["command_joints"] == joints


def test_a_parameter_that_is_also_a_group_s_name_is_written_and_read_back(tmp_path):
    """Check ``dynamics`` beside ``dynamics.adapt``: the group's members go flat.

    As ur5.yaml has them; nested, the value and the group would share one key.
    """
    values = {"controller": {"dynamics": "adaptive", "dynamics.adapt": "payload",
                             "dynamics.gamma": [1.0, 2.0], "elbow.friction.fc": 1.5}}
    path = P.write_params_file(tmp_path / "p.yaml", values)
    assert P.load_params_file(path)["controller"] == values["controller"]
    assert "elbow:\n" in path.read_text()       # no clash there: nested as ROS writes it


def test_the_manual_s_parameter_page_is_generated_from_the_tables():
    page = (CONFIG.parent / "doc" / "parameters.md").read_text()
    assert page == P.reference(), ("doc/parameters.md is stale: "
                                   "python -m friction_servo_ros.parameters > doc/parameters.md")
    assert set(P.NODES) == set(P.TABLES)
    undescribed = [f"{node}.{p.name}" for node, table in P.TABLES.items() for p in table
                   if len(p.description.split()) < 3]
    assert not undescribed, undescribed
