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
