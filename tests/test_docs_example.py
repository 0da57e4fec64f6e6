"""The plant and ladder the docs teach with (docs/examples: spring.py, spring.yaml), run as
the page tells a user to, from a folder of their own: the plant's defaults, a simulation
checked against scipy's solve_ivp and a ladder's rung chosen by id (the design run is the
page's own block, run by test_docs_commands.py)."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from acjax.cli import main

EXAMPLES = Path(__file__).resolve().parent.parent / "docs" / "examples"


@pytest.fixture
def folder(tmp_path, monkeypatch):
    for name in ("spring.py", "spring.yaml"):
        shutil.copy(EXAMPLES / name, tmp_path / name)
    monkeypatch.chdir(tmp_path)
    yield tmp_path
    sys.modules.pop("spring", None)


def test_the_example_plant_takes_the_documented_defaults(folder, monkeypatch):
    from plants import get_plant

    monkeypatch.syspath_prepend(str(folder))
    plant = get_plant("spring:SPRING")
    plant.check()
    assert plant.title == "spring_cart" and plant.state_labels == ("x", "v")
    assert plant.input_name == "u" and plant.uncertain_params == ("m", "c", "k", "k3")
    assert plant.output_index == 0 and plant.x0 == (0.0, 0.0) and plant.fsf_signs == (1.0, 1.0)
    assert plant.controllers() == ()  # every family's ranges derived from the linearisation
    assert not bool(plant.failed(np.array([1e6, -1e6])))  # fails on divergence only
    assert bool(plant.failed(np.array([1e9, 0.0])))


def test_the_example_simulation_is_scipys_and_misses_what_the_page_says(folder, capsys):
    argv = ["simulate", "--plant", "spring:SPRING", "--controller", "PD", "--param", "Kp=20",
            "--param", "Kd=6", "--scenario", "spring.yaml", "--samples", "1", "--solver",
            "rk4", "--json"]  # fmt: skip
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out)
    assert [m["metric"] for m in result["misses"]] == ["overshoot"]

    # the page's cart under u = Kp e + Kd (e_k - e_{k-1}) / dt, e = -x, held over each dt
    # interval (e_{-1} = e_0) and clipped to +-20 N, integrated by scipy
    x, e_prev, xs = np.array([0.5, 0.0]), -0.5, []
    for k in range(800):
        xs.append(x[0])
        e = -x[0]
        u = float(np.clip(20.0 * e + 6.0 * (e - e_prev) / 0.01, -20.0, 20.0))
        e_prev = e
        x = solve_ivp(lambda t, y, u=u: [y[1], u - 0.2 * y[1] - 4.0 * y[0] - 8.0 * y[0] ** 3],
                      (k * 0.01, (k + 1) * 0.01), x, method="DOP853", rtol=1e-10,
                      atol=1e-12).y[:, -1]  # fmt: skip
    undershoot = -min(xs) / 0.5 * 100.0  # how far past the target, percent of the start
    assert result["metrics"]["overshoot"]["mean"] == pytest.approx(undershoot, rel=1e-4)


def test_a_rung_of_the_example_ladder_by_id_and_a_ladder_of_another_plant(folder, capsys):
    base = ["simulate", "--plant", "spring:SPRING", "--controller", "PD", "--param", "Kp=20",
            "--param", "Kd=6", "--samples", "2"]  # fmt: skip
    assert main([*base, "--scenario", "spring.yaml:II"]) == 0
    assert "scenario II:" in capsys.readouterr().out
    assert main([*base, "--scenario", "spring.yaml:IV"]) == 2
    assert "has no scenario 'IV'; valid: I, II" in capsys.readouterr().err
    other = Path("other.yaml")
    other.write_text(Path("spring.yaml").read_text().replace("spring_cart", "other_cart"))
    assert main([*base, "--scenario", "other.yaml"]) == 2
    assert "written for plant 'other_cart'" in capsys.readouterr().err


def test_the_set_point_ladder_fits_any_plant_and_the_pages_gains_meet_it(tmp_path, capsys,
                                                                         monkeypatch):  # fmt: skip
    """docs/examples/step.yaml, as the page runs it on a tf: plant: the spec met, at the
    settling time and overshoot the page quotes."""
    shutil.copy(EXAMPLES / "step.yaml", tmp_path / "step.yaml")
    monkeypatch.chdir(tmp_path)
    argv = ["simulate", "--plant", "tf:[19.95]/[1,0.39]@0.1", "--controller", "PI", "--param",
            "Kp=0.01", "--param", "Ki=0.006", "--scenario", "step.yaml", "--json"]  # fmt: skip
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["met"] and result["misses"] == []
    assert round(result["metrics"]["settling_time"]["mean"], 1) == 8.9
    assert round(result["metrics"]["overshoot"]["mean"]) == 4
