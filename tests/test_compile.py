"""Gains, scenario levels and seeds are traced: changing them must not recompile."""

from __future__ import annotations

import numpy as np

import acjax


def test_no_recompile_for_new_gains_levels_and_seeds():
    ladder = acjax.load_ladder("ball_beam")
    gains = np.array([[5.0, 10.0, 50.0, 5.0], [6.0, 12.0, 45.0, 6.0]])
    acjax.evaluate("ball_beam", "FSF", gains, ladder[0], samples=8, seed=0)
    before = acjax.trace_count()
    for i, scenario in enumerate([ladder[1], ladder[2], ladder[0], ladder[1], ladder[2]]):
        tweaked = scenario.model_copy(
            update={"randomness_level": 0.01 * i, "initial_condition_range": (0.5, 1.0 + i)}
        )
        acjax.evaluate("ball_beam", "FSF", gains * (1 + 0.1 * i), tweaked, samples=8, seed=i)
    assert acjax.trace_count() == before


def test_one_compile_per_population_size_and_sample_count():
    scenario = acjax.load_ladder("dc_motor")[0]
    acjax.evaluate("dc_motor", "P", {"Kp": 20.0}, scenario, samples=3)
    before = acjax.trace_count()
    acjax.evaluate("dc_motor", "P", [{"Kp": 20.0}, {"Kp": 30.0}], scenario, samples=3)
    assert acjax.trace_count() == before + 1  # new P
    acjax.evaluate("dc_motor", "P", {"Kp": 20.0}, scenario, samples=4)
    assert acjax.trace_count() == before + 3  # new N: the simulation and its draws
    acjax.evaluate("dc_motor", "P", {"Kp": 25.0}, scenario, samples=4)
    assert acjax.trace_count() == before + 3


def test_cached_draws_give_the_same_numbers_as_new_ones():
    """The draws of a (seed, scenario) are cached; a cache hit changes nothing, a new seed or
    new levels miss it, and the cache stays within its byte budget."""
    from acjax import _simulate

    scenario = acjax.load_ladder("double_pendulum")[1]
    gains = {"K1": 0.065, "K2": 10.97, "K3": 1.375, "K4": 2.124}
    acjax.clear_draw_cache()
    fresh = acjax.evaluate("double_pendulum", "FSF", gains, scenario, samples=6, seed=5)
    assert len(_simulate._DRAWS) == 1
    cached = acjax.evaluate("double_pendulum", "FSF", gains, scenario, samples=6, seed=5)
    assert len(_simulate._DRAWS) == 1
    for name in acjax.METRIC_NAMES:
        np.testing.assert_array_equal(cached.per_sample[name], fresh.per_sample[name])
    other = acjax.evaluate("double_pendulum", "FSF", gains, scenario, samples=6, seed=6)
    louder = scenario.model_copy(update={"randomness_level": 0.01})
    acjax.evaluate("double_pendulum", "FSF", gains, louder, samples=6, seed=5)
    assert len(_simulate._DRAWS) == 3
    assert not np.array_equal(other.per_sample["mse"], fresh.per_sample["mse"])
    budget = _simulate.DRAW_CACHE_BYTES
    try:
        _simulate.DRAW_CACHE_BYTES = 1  # nothing fits: every call draws anew, same numbers
        acjax.clear_draw_cache()
        again = acjax.evaluate("double_pendulum", "FSF", gains, scenario, samples=6, seed=5)
        assert len(_simulate._DRAWS) == 0
        np.testing.assert_array_equal(again.per_sample["mse"], fresh.per_sample["mse"])
    finally:
        _simulate.DRAW_CACHE_BYTES = budget


def test_population_shapes():
    scenario = acjax.load_ladder("double_pendulum")[1]
    gains = np.tile([0.065, 10.97, 1.375, 2.124], (5, 1))
    result = acjax.evaluate("double_pendulum", "FSF", gains, scenario, samples=7)
    for values in result.per_sample.values():
        assert values.shape == (5, 7)
    # identical candidates see identical draws (common random numbers)
    assert np.all(result.per_sample["mse"] == result.per_sample["mse"][0])
