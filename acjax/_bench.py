"""``acjax bench mc``: compile time, steady-state Monte Carlo call time, and the same work
done by a per-sample NumPy loop and by scipy's solve_ivp, measured in one process."""

from __future__ import annotations

import itertools
import statistics
import time

import jax
import numpy as np

from acjax._controllers import make_controller
from acjax._errors import ConfigError
from acjax._metrics import PaperProfile
from acjax._montecarlo import DTYPES
from acjax._names import DEFAULT_SAMPLES
from acjax._plants import resolve_plant
from acjax._reference import numpy_euler_monte_carlo, solve_ivp_monte_carlo
from acjax._scenario import load_ladder
from acjax._simulate import ScenarioArrays, batch_simulator, trace_count

#: Stabilising FSF gains per plant (paper / LQR values) used by the benchmark.
BENCH_GAINS = {
    "dc_motor": [0.5, 0.5, 10.0],
    "ball_beam": [5.0, 10.0, 50.0, 5.0],
    "inverted_pendulum": [10.5, 0.63],
    "double_pendulum": [0.065, 10.97, 1.375, 2.124],
}


#: Timed runs of the NumPy loop (its median is the baseline).
NUMPY_REPEATS = 3


#: Iterations of the plain Python loop that says how fast the machine is right now.
SPEED_PROBE_ITERATIONS = 5_000_000


def machine_speed_probe_s() -> float:
    """Seconds a fixed plain Python loop takes now: these VMs change speed by 2-3x from
    minute to minute, so every benchmark prints this next to its figures (0.18-0.8 s seen on the
    development VM)."""
    start = time.perf_counter()
    total = 0
    for i in range(SPEED_PROBE_ITERATIONS):
        total += i
    return round(time.perf_counter() - start, 3)


def _median_ms(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e3


def bench_mc(
    plant_name: str,
    *,
    samples: int = DEFAULT_SAMPLES,
    population: int = 64,
    solver: str = "euler",
    dtype: str = "float64",
    scenario_id: str = "II",
    repeats: int = 21,
    numpy_samples: int | None = None,
    solve_ivp_samples: int = 2,
) -> dict:
    """Measure everything in one process; the baselines run the same plant, gains, horizon
    and scenario. NumPy and solve_ivp are timed on a subset of samples and scaled to N."""
    plant = resolve_plant(plant_name)
    by_id = {s.id: s for s in load_ladder(plant.name)}
    if scenario_id not in by_id:
        raise ConfigError(f"unknown scenario {scenario_id!r} for {plant.name}; valid: "
                          f"{', '.join(by_id)}")  # fmt: skip
    scenario = by_id[scenario_id]
    controller = make_controller("FSF", plant)
    jd = DTYPES[dtype]
    dt = scenario.dt or plant.dt
    n_steps = int(round((scenario.horizon or plant.horizon) / dt))
    base = np.asarray(BENCH_GAINS[plant.name])
    fn = batch_simulator(
        plant, controller, solver=solver, profile=PaperProfile(), n_steps=n_steps, n_samples=samples
    )
    scen = ScenarioArrays.from_scenario(scenario, jd)

    def call(gains, scen=scen, seed=0):
        # host inputs and an int seed, as acjax.evaluate passes them
        return fn(
            np.asarray(gains, jd),
            scen,
            seed,
            np.asarray(dt, jd),
            np.asarray(0.0, jd),
        )

    one = base[None, :]
    pop = base * (1.0 + 0.05 * np.random.default_rng(0).uniform(-1, 1, (population, base.size)))
    start = time.perf_counter()
    jax.block_until_ready(call(one))
    compile_s = time.perf_counter() - start
    seeds = itertools.count(1000)  # a new seed per call: new draws, as for a new design run
    mc_ms = _median_ms(lambda: call(one, seed=next(seeds)), repeats)
    # the same seed and scenario: cached draws, as for every proposal after a run's first
    mc_cached_ms = _median_ms(lambda: call(one), repeats)
    jax.block_until_ready(call(pop))
    pop_ms = _median_ms(lambda: call(pop, seed=next(seeds)), max(3, repeats // 2))

    before = trace_count()
    ladder = load_ladder(plant.name)
    for i in range(5):
        level = ScenarioArrays.from_scenario(ladder[i % len(ladder)], jd)
        jax.block_until_ready(call(one * (1 + 0.1 * i), level, seed=i))
    compilations_after_warmup = trace_count() - before

    n_np = numpy_samples or min(samples, 20)
    numpy_ms = _median_ms(
        lambda: numpy_euler_monte_carlo(plant, base, scenario, n_np), NUMPY_REPEATS
    ) * (samples / n_np)
    start = time.perf_counter()
    solve_ivp_monte_carlo(plant, base, scenario, solve_ivp_samples)
    ivp_ms = (time.perf_counter() - start) * 1e3 * samples / solve_ivp_samples

    return {
        "plant": plant.name,
        "scenario": scenario.id,
        "samples": samples,
        "population": population,
        "steps": n_steps,
        "solver": solver,
        "dtype": dtype,
        "compile_s": round(compile_s, 3),
        "mc_median_ms": round(mc_ms, 3),
        "mc_cached_draws_ms": round(mc_cached_ms, 3),
        "population_median_ms": round(pop_ms, 3),
        "numpy_loop_ms": round(numpy_ms, 1),
        "numpy_samples_timed": n_np,
        "solve_ivp_ms": round(ivp_ms, 1),
        "solve_ivp_samples_timed": solve_ivp_samples,
        "speedup_vs_numpy_loop": round(numpy_ms / mc_ms, 1),
        "speedup_vs_numpy_loop_cached_draws": round(numpy_ms / mc_cached_ms, 1),
        "speedup_vs_solve_ivp": round(ivp_ms / mc_ms, 1),
        "trajectories_per_s": round(population * samples / (pop_ms / 1e3), 1),
        "ns_per_trajectory_step": round(pop_ms * 1e6 / (population * samples * n_steps), 2),
        "compilations_after_warmup": compilations_after_warmup,
        "devices": [str(d) for d in jax.devices()],
        "machine_speed_probe_s": machine_speed_probe_s(),
    }
