# SPDX-License-Identifier: Apache-2.0
"""Identify-and-compensate against adapt: the comparison over plants (config/comparison.yaml)."""

import json

import pytest
import yaml

from friction_servo_ros import identify as I
from friction_servo_ros import parameters as P
from friction_servo_ros.resources import config_file
from friction_servo_ros.study import identified_source, load_study, run_offline, vary

from ros_harness import EXACT_COMMAND_TIMEOUT, command

# one worker for the module: its tests share the runs of a module fixture
pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("test_comparison")]

STUDY = "comparison.yaml"


# session, not module: under xdist a worker can run another module's test between two of
# these, which ends a module fixture and makes its runs again (it did, twice a run)
@pytest.fixture(scope="session")
def records(nominal_identification):
    duration, cases = load_study(STUDY)
    identified = nominal_identification[0].parameters()
    out = {}
    for case in cases:
        for record in run_offline(case, duration, identified=identified):
            out[(record["case"], record["plant"])] = record
    return out


def test_the_comparison_runs_every_law_on_every_plant_with_the_identified_model():
    duration, cases = load_study(STUDY)
    assert identified_source(STUDY) == "identify"
    assert {c.plant for c in cases} == {"nominal", "changed", "disturbed"}
    assert {c.case for c in cases if c.model} == {"static_feedforward", "lugre_observer"}
    changed = next(c for c in cases if c.plant == "changed").node_parameters({})["plant"]
    assert changed["friction.fc"] == pytest.approx(1.3) and changed["friction.sigma0"] == 5e4
    assert changed["mass"] == pytest.approx(1.2) and changed["drift.fc"] == 0.06


def test_what_the_comparison_finds(records):
    """Check the finding the manual states.

    With the model it was identified on, the fixed model tracks best; once the axis has changed,
    the paper's adaptive laws are several times better than either fixed-model law, as the paper
    argues.
    """
    assert not any(r["diverged"] for r in records.values())
    last = {key: r["rms_e_last1s"] for key, r in records.items()}
    for model_law in ("static_feedforward", "lugre_observer"):
        assert last[(model_law, "nominal")] < last[("case3", "nominal")]
        assert last[(model_law, "changed")] > 5 * last[("case3", "changed")]
        assert last[(model_law, "changed")] > 10 * last[(model_law, "nominal")]
    for plant in ("nominal", "changed", "disturbed"):
        assert last[("pid", plant)] > 10 * last[("case3", plant)]


@pytest.mark.parametrize("changes,message", [
    ({"scale": {"friction.fc": 1.3}, "add": {}}, "scale and set"),
    ({"scale": {"friction.model": 2}}, "cannot scale"),
    ({"set": {"mass": -1.0}}, "mass"),
    ({"set": {"friction.fk": 1.0}}, "unknown parameter"),
])
def test_a_bad_plant_variant_is_refused_with_the_reason(changes, message):
    with pytest.raises(ValueError, match=message):
        vary({}, changes)


def test_a_model_based_case_without_an_identified_model_is_refused(tmp_path):
    study = tmp_path / "study.yaml"
    study.write_text(
        f"duration: 1.0\ncases:\n  - {{case: obs, params: {config_file('lugre_observer.yaml')}, "
        "model: identified}\n"
    )
    done = command("study", "--study", study, "--offline", timeout=120)
    assert done.returncode == 2 and "need an identified model" in done.stderr, done.stderr


def test_the_comparison_identifies_its_nominal_plant_first_offline():
    done = command("study", "--study", STUDY, "--offline", "--cases", "lugre_observer",
                   "--duration", "0.2", "--json", timeout=300)
    assert done.returncode == 0, done.stderr
    records = json.loads(done.stdout)
    assert [(r["case"], r["plant"]) for r in records] == [
        ("lugre_observer", p) for p in ("nominal", "changed", "disturbed")]
    assert all(r["law"] == "LuGre observer" and r["regressors"] == "fixed lugre model"
               for r in records)


def test_the_comparison_through_the_nodes_equals_the_core(tmp_path, nominal_identification):
    """Check that each of the study's runs through the nodes has the core's metrics.

    The identified axis comes from a file (identify through the nodes is tested on its own).
    Composed: one process a run instead of four; that ``study --composed`` gives the records
    of separate processes is test_recording's study test.
    """
    identified_file = I.write_identified(
        tmp_path / I.IDENTIFIED, nominal_identification[0], "a test"
    )
    study = tmp_path / "comparison.yaml"
    document = yaml.safe_load(config_file(STUDY).read_text())
    document["identified"] = str(identified_file)
    # Bit for bit needs every command, as in every exact run (ros_harness.EXACT): beside the
    # other worker a controller once went 0.5 s (the default command_timeout) without one, and
    # the lockstep plant coasted a period.
    for variant in document["plants"].values():
        variant.setdefault("set", {})["command_timeout"] = EXACT_COMMAND_TIMEOUT
    study.write_text(yaml.safe_dump(document, sort_keys=False))
    out = tmp_path / "comparison"
    done = command("study", "--study", study, "--cases", "lugre_observer", "--duration", "0.5",
                   "--composed", "--output", out, "--json", timeout=1200)
    assert done.returncode == 0, done.stderr
    ros = json.loads(done.stdout)
    assert [(r["case"], r["plant"]) for r in ros] == [
        ("lugre_observer", p) for p in ("nominal", "changed", "disturbed")]
    identified = P.load_params_file(identified_file)["controller"]
    duration, cases = load_study(study)
    for case, record in zip([c for c in cases if c.case == "lugre_observer"], ros):
        # the nodes' run has the cycle at t = 0.5 s too: one sample more than 0.5 s of the core
        (core,) = run_offline(case, 0.501, identified=identified)
        for key in ("rms_e", "max_abs_e", "rms_u", "max_abs_u", "rms_e_last1s"):
            assert record[key] == core[key], (case.name, key)
    report = (out / "report.md").read_text()
    assert "A comparison of laws over plants" in report and "identified axis" in report
    for plant in ("nominal", "changed", "disturbed"):
        assert (out / "figures" / plant / "error.png").is_file()


def test_the_comparison_identifies_its_nominal_plant_through_the_nodes_into_its_folder(
        tmp_path, monkeypatch):
    """The study takes its one axis of what identify's through_nodes returns, and writes it.

    That is ({joint: (identification, dynamic)}, costs); the core's identification stands in
    for the nodes' here, in the same shape (the nodes' own is test_identify_command's).
    """
    from friction_servo_ros.commands import identify as command_identify
    from friction_servo_ros.commands import study as command_study
    folders = []

    def through_the_core(plant, output, mass, composed=False, **sweep):
        folders.append(output)
        return command_identify.offline(plant, mass, **sweep)
    monkeypatch.setattr(command_identify, "through_nodes", through_the_core)
    _, cases = load_study(STUDY)
    found = command_study.identification(STUDY, cases, tmp_path)
    assert folders == [tmp_path / "identify"]
    assert found["friction.model"] == "lugre" and found["mass"] == pytest.approx(1.0, rel=0.01)
    assert P.load_params_file(tmp_path / "identify" / I.IDENTIFIED)["plant"] == found
    assert "# Friction identification of the study's nominal plant" in \
        (tmp_path / "identify" / I.REPORT).read_text()
