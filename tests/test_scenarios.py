"""Scenario YAML: shipped ladders load; bad files name the file, the field and the choices."""

from __future__ import annotations

import pytest

import acjax
import plants


@pytest.mark.parametrize("name", plants.list_plants())
def test_every_plant_ships_a_three_rung_ladder(name):
    ladder = acjax.load_ladder(name)
    assert [s.id for s in ladder] == ["I", "II", "III"]
    assert ladder[0].randomness_level == 0 and ladder[0].param_uncertainty == 0
    assert all(s.targets is not None for s in ladder)


def test_ball_beam_ladder_has_the_papers_levels():
    one, two, three = acjax.load_ladder("ball_beam")
    assert one.initial_condition_range == (1.0, 1.0)
    assert (two.randomness_level, two.disturbance_level) == (0.01, 1.0)
    assert three.param_uncertainty == 0.2


def test_resolve_by_name_id_and_path(tmp_path):
    assert acjax.resolve_scenario("nominal", "ball_beam").id == "I"
    assert acjax.resolve_scenario("III", "ball_beam").param_uncertainty == 0.2
    path = tmp_path / "mine.yaml"
    path.write_text("id: custom\ninitial_condition_range: [0.5, 1.5]\nrandomness_level: 0.02\n")
    assert acjax.resolve_scenario(str(path), "ball_beam").id == "custom"
    with pytest.raises(acjax.ScenarioError, match="valid: nominal, I, II, III"):
        acjax.resolve_scenario("IV", "ball_beam")


def test_bad_field_names_file_field_and_allowed_values(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("id: x\ninitial_condition_range: [0, 1]\nsolver: midpoint\n")
    with pytest.raises(acjax.ScenarioError) as err:
        acjax.load_scenario_file(path)
    text = str(err.value)
    assert str(path) in text and "field scenarios.0.solver" in text
    assert "'euler', 'rk4' or 'tsit5'" in text


def test_unknown_key_and_bad_range_are_errors(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("id: x\ninitial_condition_range: [2, 1]\nnoise: 0.1\n")
    with pytest.raises(acjax.ScenarioError) as err:
        acjax.load_scenario_file(path)
    assert "initial_condition_range" in str(err.value) and "noise" in str(err.value)
    path.write_text("id: x\ninitial_condition_range: [0, 1]\nparam_uncertainty: -0.1\n")
    with pytest.raises(acjax.ScenarioError, match="param_uncertainty"):
        acjax.load_scenario_file(path)
    path.write_text("id: [unclosed\n")
    with pytest.raises(acjax.ScenarioError, match="not valid YAML"):
        acjax.load_scenario_file(path)


def test_targets_are_one_spec_however_the_file_writes_them(tmp_path):
    """The paper's three targets and a spec's text load as the same Spec; an old log's
    scenario (targets as the paper's dict) reads as one too."""
    base = "id: x\ninitial_condition_range: [1, 1]\n"
    paper = tmp_path / "paper.yaml"
    paper.write_text(base + "targets: {mse: 0.9, settling_time: 3, overshoot: 10}\n")
    text = tmp_path / "text.yaml"
    text.write_text(base + 'targets: "mse <= 0.9, settling_time <= 3, overshoot <= 10"\n')
    one, two = (acjax.load_scenario_file(p)[0] for p in (paper, text))
    assert isinstance(one.targets, acjax.Spec) and one.targets == two.targets
    assert one.spec() == two.spec() == acjax.Spec.from_targets(
        acjax.Targets(mse=0.9, settling_time=3, overshoot=10))
    again = acjax.Scenario.model_validate(one.model_dump(mode="json"))
    assert again.targets == one.targets
    with pytest.raises(acjax.ScenarioError, match="targets"):
        paper.write_text(base + "targets: {mse: -1, settling_time: 3, overshoot: 10}\n")
        acjax.load_scenario_file(paper)


def test_the_gradient_tuner_takes_a_scenario_with_spec_text_targets(tmp_path):
    import json
    import subprocess
    import sys

    path = tmp_path / "spec.yaml"
    path.write_text('id: S\ninitial_condition_range: [1, 1]\ntargets: "mse <= 0.9, '
                    'settling_time <= 3"\n')  # fmt: skip
    done = subprocess.run(
        [sys.executable, "-m", "acjax.cli", "baseline", "grad", "--plant", "dc_motor",
         "--controller", "P", "--scenario", str(path), "--steps", "3", "--samples", "4",
         "--json"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["steps"] == 3 and set(result["params"]) == {"Kp"}
