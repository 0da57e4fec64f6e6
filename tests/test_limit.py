"""The best input within the actuator limit: an open-loop replay of a design's applied input
reproduces the design sample for sample, the optimiser improves on its starts (on the
unstable pendulum too, through the stabilising feedback around each start), and the limit
never exceeds any input it started from (the inverted pendulum at most LQR's 0.2567, the DC
motor below the 0.9 that P control cannot reach)."""

from __future__ import annotations

import numpy as np
import pytest

import acjax
import plants
from acjax import MonteCarloOptions, evaluate, load_ladder
from acjax._limit import without_disturbance
from acjax.baselines import lqr
from acjax.limits import OpenLoopInput, best_input
from acjax.metrics import PaperProfile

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


def _runs(name: str, index: int, samples: int, design: tuple[str, dict]):
    plant = plants.get_plant(name)
    scenario = load_ladder(name)[index]
    kw = {"samples": samples, "seed": 0, "profile": PROFILE, "record": True}
    lqr_run = evaluate(plant, "FSF", lqr(plant).gains, scenario, **kw)
    return plant, scenario, lqr_run, evaluate(plant, *design, scenario, **kw)


def test_the_inverted_pendulums_limit_is_at_most_lqr_and_below_a_worse_design():
    plant, scenario, lqr_run, p_run = _runs("inverted_pendulum", 0, 100, ("P", {"Kp": 5.0}))
    limit = best_input(plant, scenario, MonteCarloOptions(profile=PROFILE),
                       starts=[lqr_run.u[0]], feedback=lqr(plant).k)  # fmt: skip
    report = limit.to_json()
    assert report["design"] == "optimal input" and "local optimisation" in report["note"]
    mse = limit.per_sample["mse"]
    assert np.all(mse <= lqr_run.per_sample["mse"][0])  # sample for sample
    assert limit.means()["mse"] == pytest.approx(0.2567, abs=5e-4)
    assert limit.means()["stable"] == 1.0
    assert p_run.means()["mse"] > lqr_run.means()["mse"] > 0
    combined = limit.with_design(p_run)
    assert combined.means()["mse"] < p_run.means()["mse"]
    assert np.all(combined.per_sample["mse"] <= p_run.per_sample["mse"][0])


def test_the_stabilising_feedback_lets_the_search_improve_an_unstable_plants_design():
    # open loop, every step of Adam (about its rate on every u_k) makes the upright pendulum
    # fall over, so the search never leaves a good start; around the start's trajectory
    # with LQR's gain it does
    plant, scenario, _, p_run = _runs("inverted_pendulum", 0, 8, ("P", {"Kp": 5.0}))
    options = MonteCarloOptions(samples=8, profile=PROFILE)
    open_loop = best_input(plant, scenario, options, starts=[p_run.u[0]])
    stabilised = best_input(plant, scenario, options, starts=[p_run.u[0]],
                            feedback=lqr(plant).k)  # fmt: skip
    design = p_run.means()["mse"]
    assert open_loop.means()["mse"] == pytest.approx(design, rel=1e-9)
    assert stabilised.means()["mse"] < design - 1e-3


def test_the_dc_motors_limit_is_below_what_p_control_reaches():
    plant, scenario, _, design = _runs("dc_motor", 0, 100, ("P", {"Kp": 8.63}))
    limit = best_input(plant, scenario, MonteCarloOptions(profile=PROFILE),
                       starts=[design.u[0]])  # fmt: skip
    assert design.means()["mse"] > 0.9 > limit.means()["mse"]


def test_the_optimiser_improves_on_its_starts():
    plant = plants.get_plant("dc_motor")
    scenario = load_ladder("dc_motor")[0]
    n_steps = round(scenario.horizon / scenario.dt)
    idle = evaluate(plant, OpenLoopInput(n_steps), np.zeros((1, n_steps)), scenario, samples=4,
                    profile=PROFILE)  # fmt: skip
    limit = best_input(plant, scenario, MonteCarloOptions(samples=4, profile=PROFILE), steps=100)
    assert limit.means()["mse"] < 0.5 * idle.means()["mse"]


def test_the_search_stops_once_it_stalls_and_not_before(monkeypatch):
    """A search told that any gain is a stall stops at its second check (the first has
    nothing to compare with) and ends where a search of that many steps ends; one that
    never stalls runs its steps out and does better."""
    import acjax._limit as limit_module

    plant = plants.get_plant("dc_motor")
    scenario = load_ladder("dc_motor")[0]
    options = MonteCarloOptions(samples=3, profile=PROFILE)
    check = limit_module.CHECK_STEPS
    short = best_input(plant, scenario, options, steps=2 * check)
    full = best_input(plant, scenario, options, steps=4 * check)
    monkeypatch.setattr(limit_module, "STALLED", np.inf)  # every check stalls: stop at two
    limit_module._optimiser.cache_clear()
    try:
        stalled = best_input(plant, scenario, options, steps=4 * check)
    finally:
        limit_module._optimiser.cache_clear()  # nothing compiled under the patch is kept
    assert np.allclose(stalled.per_sample["mse"], short.per_sample["mse"], rtol=1e-12)
    assert np.all(full.per_sample["mse"] < short.per_sample["mse"])
