"""Gains, scenario levels and seeds are traced: changing them must not recompile; the
compiled time loop keeps the shape that makes it fast."""

from __future__ import annotations

import re

import jax
import numpy as np
import pytest

import acjax
import plants
from acjax import _simulate


def test_no_recompile_for_new_gains_levels_and_seeds():
    ladder = acjax.load_ladder("ball_beam")
    gains = np.array([[5.0, 10.0, 50.0, 5.0], [6.0, 12.0, 45.0, 6.0]])
    acjax.evaluate("ball_beam", "FSF", gains, ladder[0], samples=8, seed=0)
    before = _simulate.trace_count()
    for i, scenario in enumerate([ladder[1], ladder[2], ladder[0], ladder[1], ladder[2]]):
        tweaked = scenario.model_copy(
            update={"randomness_level": 0.01 * i, "initial_condition_range": (0.5, 1.0 + i)}
        )
        acjax.evaluate("ball_beam", "FSF", gains * (1 + 0.1 * i), tweaked, samples=8, seed=i)
    assert _simulate.trace_count() == before


def test_one_compile_per_population_size_and_sample_count(monkeypatch):
    # sample counts no other test uses: their simulations and draws are not traced yet in
    # this process, whatever ran before (nor read from disk instead: acjax._programs)
    from acjax import _programs

    monkeypatch.setattr(_programs, "folder", lambda: None)
    scenario = acjax.load_ladder("dc_motor")[0]
    acjax.evaluate("dc_motor", "P", {"Kp": 20.0}, scenario, samples=37)
    before = _simulate.trace_count()
    acjax.evaluate("dc_motor", "P", [{"Kp": 20.0}, {"Kp": 30.0}], scenario, samples=37)
    assert _simulate.trace_count() == before + 1  # new P
    acjax.evaluate("dc_motor", "P", {"Kp": 20.0}, scenario, samples=41)
    assert _simulate.trace_count() == before + 3  # new N: the simulation and its draws
    acjax.evaluate("dc_motor", "P", {"Kp": 25.0}, scenario, samples=41)
    assert _simulate.trace_count() == before + 3


def _double_pendulum_fsf(*, n_steps: int, n_samples: int):
    plant = plants.get_plant("double_pendulum")
    fn = acjax.batch_simulator(
        plant,
        acjax.make_controller("FSF", plant),
        solver="euler",
        profile="paper",
        n_steps=n_steps,
        n_samples=n_samples,
    )
    return plant, fn


def test_an_int_seed_is_its_jax_key_and_shares_its_cached_draws():
    """A simulator takes an int seed for ``jax.random.key(seed)`` (made on the host), a typed
    key or a legacy raw key: the same numbers, one cache entry and one compile; a key of
    another implementation works too (other numbers)."""
    plant, fn = _double_pendulum_fsf(n_steps=40, n_samples=4)
    scen = acjax.ScenarioArrays.from_scenario(acjax.load_ladder("double_pendulum")[1])
    gains = np.array([[0.065, 10.97, 1.375, 2.124]])
    _simulate.clear_draw_cache()
    by_seed = fn(gains, scen, 11, plant.dt, 0.0)
    before = _simulate.trace_count()
    by_key = fn(gains, scen, jax.random.key(11), plant.dt, 0.0)
    by_raw = fn(gains, scen, jax.random.PRNGKey(11), plant.dt, 0.0)
    assert _simulate.trace_count() == before
    assert len(_simulate.CACHE.draws) == 1
    for other in (by_key, by_raw):
        np.testing.assert_array_equal(np.asarray(other["metrics"]), np.asarray(by_seed["metrics"]))
    # and the draws are the ones draw_samples makes from jax.random.key(11) inside jit
    expected = jax.jit(lambda s, k: _simulate.draw_samples(plant, s, k, 4, 40, np.float64))(
        scen, jax.random.key(11)
    )
    for a, b in zip(fn.draws(scen, 11, np.float64), expected, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    rbg = fn(gains, scen, jax.random.key(11, impl="rbg"), plant.dt, 0.0)
    assert len(_simulate.CACHE.draws) == 2
    assert not np.array_equal(np.asarray(rbg["metrics"]), np.asarray(by_seed["metrics"]))


def test_cached_draws_give_the_same_numbers_as_new_ones():
    """The draws of a (seed, scenario) are cached; a cache hit changes nothing, a new seed or
    new levels miss it, and the cache stays within its byte budget."""
    scenario = acjax.load_ladder("double_pendulum")[1]
    gains = {"K1": 0.065, "K2": 10.97, "K3": 1.375, "K4": 2.124}
    _simulate.clear_draw_cache()
    fresh = acjax.evaluate("double_pendulum", "FSF", gains, scenario, samples=6, seed=5)
    assert len(_simulate.CACHE.draws) == 1
    cached = acjax.evaluate("double_pendulum", "FSF", gains, scenario, samples=6, seed=5)
    assert len(_simulate.CACHE.draws) == 1
    for name in acjax.METRIC_NAMES:
        np.testing.assert_array_equal(cached.per_sample[name], fresh.per_sample[name])
    other = acjax.evaluate("double_pendulum", "FSF", gains, scenario, samples=6, seed=6)
    louder = scenario.model_copy(update={"randomness_level": 0.01})
    acjax.evaluate("double_pendulum", "FSF", gains, louder, samples=6, seed=5)
    assert len(_simulate.CACHE.draws) == 3
    assert not np.array_equal(other.per_sample["mse"], fresh.per_sample["mse"])
    draws = _simulate.CACHE.draws
    assert draws.nbytes <= draws.max_bytes == _simulate.DRAW_CACHE_BYTES
    try:
        draws.max_bytes = 1  # nothing fits: every call draws anew, same numbers
        _simulate.clear_draw_cache()
        again = acjax.evaluate("double_pendulum", "FSF", gains, scenario, samples=6, seed=5)
        assert len(draws) == 0
        np.testing.assert_array_equal(again.per_sample["mse"], fresh.per_sample["mse"])
    finally:
        draws.max_bytes = _simulate.DRAW_CACHE_BYTES


def test_the_simulator_cache_is_bounded_resets_and_counts_every_trace(monkeypatch):
    """Compiled simulators beyond the bound are forgotten, least recently used first (one
    asked for again is traced again); reset forgets everything; traces counted from many
    threads at once are all counted."""
    import threading

    from acjax import _programs

    monkeypatch.setattr(_programs, "folder", lambda: None)  # no simulator read from disk
    cache = _simulate.CACHE
    compiled = cache.compiled
    scenario = acjax.load_ladder("dc_motor")[0]
    bound = compiled.max_items
    try:
        compiled.max_items = 2
        for samples in (31, 32, 33):  # three configurations: the first is evicted
            acjax.evaluate("dc_motor", "P", {"Kp": 5.0}, scenario, samples=samples)
            assert len(compiled) <= 2
        before = _simulate.trace_count()
        acjax.evaluate("dc_motor", "P", {"Kp": 5.0}, scenario, samples=33)
        assert _simulate.trace_count() == before  # still there
        acjax.evaluate("dc_motor", "P", {"Kp": 5.0}, scenario, samples=31)
        assert _simulate.trace_count() == before + 1  # evicted: traced again
    finally:
        compiled.max_items = bound
    cache.reset()
    assert cache.stats() | {"traces": 0} == {"compiled": 0, "draw_functions": 0, "draws": 0,
                                             "draw_bytes": 0, "traces": 0}  # fmt: skip
    before = _simulate.trace_count()
    threads = [threading.Thread(target=lambda: [cache.count_trace() for _ in range(1000)])
               for _ in range(8)]  # fmt: skip
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert _simulate.trace_count() == before + 8000


def test_population_shapes():
    scenario = acjax.load_ladder("double_pendulum")[1]
    gains = np.tile([0.065, 10.97, 1.375, 2.124], (5, 1))
    result = acjax.evaluate("double_pendulum", "FSF", gains, scenario, samples=7)
    for values in result.per_sample.values():
        assert values.shape == (5, 7)
    # identical candidates see identical draws (common random numbers)
    assert np.all(result.per_sample["mse"] == result.per_sample["mse"][0])


def _loop_body_kernels(hlo: str, trip_count: int) -> list[int]:
    """Kernels (instructions other than parameters, tuples, views and constants) in the body
    of each while loop of ``trip_count`` iterations in the optimised HLO text ``hlo``."""
    bodies, current = {}, None
    for line in hlo.splitlines():
        header = re.match(r"^(?:ENTRY )?%?([\w.\-]+) .*\{$", line)
        if header:
            current = bodies.setdefault(header.group(1), [])
        elif line.startswith("}"):
            current = None
        elif current is not None:
            op = re.match(r"\s*(?:ROOT )?%?[\w.\-]+ = \S+ ([\w\-]+)\(", line)
            if op and op.group(1) not in _VIEWS:
                current.append(op.group(1))
    loops = re.findall(r" while\(.*body=%?([\w.\-]+).*\"known_trip_count\":\{\"n\":\"(\d+)\"", hlo)
    return [len(bodies[body]) for body, n in loops if int(n) == trip_count]


_VIEWS = {"parameter", "get-tuple-element", "tuple", "bitcast", "constant"}


@pytest.mark.perf
@pytest.mark.skipif(jax.default_backend() != "cpu", reason="XLA's CPU runtime")
@pytest.mark.parametrize(
    "plant_name, kind, samples, record",
    [
        ("double_pendulum", "FSF", 100, False),
        ("dc_motor", "P", 10, True),
        ("ball_beam", "PID", 8, False),
    ],
)
def test_time_loop_body_runs_one_kernel_after_another(plant_name, kind, samples, record):
    """XLA's CPU runtime runs a loop body of at most 8 kernels one after another on the
    calling thread, and a larger one through its concurrent scheduler at about 1 us more
    per step. The Euler time loop stays within that (the simulator's docstring says how),
    whether its samples are split over the host devices (100) or not."""
    plant = plants.get_plant(plant_name)
    controller = acjax.make_controller(kind, plant)
    n_steps = int(round(plant.horizon / plant.dt))
    fn = acjax.batch_simulator(
        plant,
        controller,
        solver="euler",
        profile="paper",
        n_steps=n_steps,
        n_samples=samples,
        record=record,
    )
    scen = acjax.ScenarioArrays.from_scenario(acjax.load_ladder(plant_name)[1])
    draws = fn.draws(scen, jax.random.key(0), np.float64)
    gains = np.ones((1, len(controller.param_names)))
    levels = _simulate.pack_levels(scen, np.float64, plant.dt, 0.0)
    hlo = fn._simulate.lower(gains, levels, draws)
    kernels = _loop_body_kernels(hlo.compile().as_text(), _simulate.METRIC_CHUNK)
    assert kernels, "no time loop found in the compiled program"
    assert max(kernels) <= _simulate.SEQUENTIAL_MAX_KERNELS, kernels


def test_draws_split_over_devices_are_the_draws_made_on_one():
    """Where a call's samples are split over the host devices, its draws are made split
    the same way; the random bits are a function of the position, so they are the very
    numbers one device makes."""
    scen = acjax.ScenarioArrays.from_scenario(acjax.load_ladder("double_pendulum")[1])
    n = 2 * _simulate.SHARD_MIN_SAMPLES
    plant, fn = _double_pendulum_fsf(n_steps=50, n_samples=n)
    key = jax.random.key(3)
    split = fn.draws(scen, key, np.float64)
    one = jax.jit(lambda s, k: _simulate.draw_samples(plant, s, k, n, 50, np.float64))(scen, key)
    if len(jax.devices()) > 1:
        assert all(len(a.sharding.device_set) == len(jax.devices()) for a in split)
    for a, b in zip(split, one, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
