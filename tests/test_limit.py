"""The best input within the actuator limit: an open-loop replay of a design's applied input
reproduces the design sample for sample, the optimiser improves on its starts, and the limit
never exceeds the design's own MSE (the inverted pendulum at about 0.257, the DC motor below
the 0.9 that P control cannot reach)."""

from __future__ import annotations

import numpy as np
import pytest

import acjax
import plants
from acjax import evaluate, load_ladder
from acjax._limit import OpenLoopInput, best_input, without_disturbance
from acjax._lqr import lqr
from acjax._metrics import PaperProfile

PROFILE = PaperProfile().noise_robust()


@pytest.fixture(scope="module", autouse=True)
def _x64():
    acjax.configure()


def test_an_open_loop_replay_of_the_applied_input_is_the_design():
    plant = plants.get_plant("dc_motor")
    scenario = load_ladder("dc_motor")[1]  # noise and a disturbance
    design = evaluate(plant, "P", {"Kp": 8.63}, scenario, samples=8, seed=3, profile=PROFILE,
                      record=True)  # fmt: skip
    n_steps = design.u.shape[-1]
    replay = evaluate(plant, OpenLoopInput(n_steps), design.u[0], without_disturbance(scenario),
                      samples=8, seed=3, profile=PROFILE)  # fmt: skip
    for name in ("mse", "settling_time", "overshoot", "stable"):
        assert np.allclose(np.diag(replay.per_sample[name]), design.per_sample[name][0]), name


def test_the_inverted_pendulums_limit_is_lqrs_and_never_above_the_design():
    plant = plants.get_plant("inverted_pendulum")
    scenario = load_ladder("inverted_pendulum")[0]
    design = evaluate(plant, "FSF", lqr(plant).gains, scenario, samples=100, seed=0,
                      profile=PROFILE, record=True)  # fmt: skip
    limit = best_input(plant, scenario, samples=100, seed=0, profile=PROFILE,
                       design_input=design.u[0])  # fmt: skip
    assert limit["design"] == "optimal input" and "local optimisation" in limit["note"]
    assert limit["metrics"]["mse"] <= design.means()["mse"]
    assert limit["metrics"]["mse"] == pytest.approx(0.257, abs=0.002)
    assert limit["metrics"]["stable"] == 1.0


def test_the_dc_motors_limit_is_below_what_p_control_reaches():
    plant = plants.get_plant("dc_motor")
    scenario = load_ladder("dc_motor")[0]
    design = evaluate(plant, "P", {"Kp": 8.63}, scenario, samples=100, seed=0, profile=PROFILE,
                      record=True)  # fmt: skip
    limit = best_input(plant, scenario, samples=100, seed=0, profile=PROFILE,
                       design_input=design.u[0])  # fmt: skip
    assert design.means()["mse"] > 0.9 > limit["metrics"]["mse"]


def test_the_optimiser_improves_on_its_starts():
    plant = plants.get_plant("dc_motor")
    scenario = load_ladder("dc_motor")[0]
    n_steps = round(scenario.horizon / scenario.dt)
    idle = evaluate(plant, OpenLoopInput(n_steps), np.zeros((1, n_steps)), scenario, samples=4,
                    profile=PROFILE)  # fmt: skip
    limit = best_input(plant, scenario, samples=4, seed=0, profile=PROFILE, steps=100)
    assert limit["metrics"]["mse"] < 0.5 * idle.means()["mse"]
