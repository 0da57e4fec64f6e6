"""How one Monte Carlo call's time splits into a fixed per-call cost (about 0.5 us per time
step, whatever N: XLA's runtime stepping the time loop, see README) and per-trajectory
arithmetic: the call time against the number of samples.

Usage: python bench/bench_scaling.py [--plant double_pendulum] [--scenario II]
    [--samples 2,10,50,100,400,800]
FSF with the benchmark gains, P = 1, Euler, float64, cached draws (the simulation alone),
median of 15 calls per N, all in one process. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import acjax
from acjax import (
    Euler,
    PaperProfile,
    ScenarioArrays,
    batch_simulator,
    load_ladder,
    make_controller,
)
from acjax.internal import BENCH_GAINS
from plants import get_plant

acjax.configure()

REPEATS = 15


def main() -> None:
    import jax  # after acjax (imported above): it sets float64 and the host devices first

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--plant", default="double_pendulum")
    parser.add_argument("--scenario", default="II")
    parser.add_argument("--samples", default="2,10,50,100,400,800")
    args = parser.parse_args()
    plant = get_plant(args.plant)
    scenario = next(s for s in load_ladder(plant.name) if s.id == args.scenario)
    controller = make_controller("FSF", plant)
    dt = scenario.dt or plant.dt
    n_steps = int(round((scenario.horizon or plant.horizon) / dt))
    gains = np.asarray([BENCH_GAINS[plant.name]])
    scen = ScenarioArrays.from_scenario(scenario, np.float64)
    rows = []
    for n in (int(v) for v in args.samples.split(",")):
        fn = batch_simulator(
            plant, controller, solver=Euler(), profile=PaperProfile(), n_steps=n_steps, n_samples=n
        )
        draws = fn.draws(scen, jax.random.key(1), np.float64)

        def call(fn=fn, draws=draws):
            return fn.simulate(gains, scen, draws, np.asarray(dt), np.asarray(0.0))

        jax.block_until_ready(call())
        times = []
        for _ in range(REPEATS):
            start = time.perf_counter()
            jax.block_until_ready(call())
            times.append(time.perf_counter() - start)
        median = statistics.median(times)
        rows.append((n, median * 1e3, median / (n * n_steps) * 1e9))
    print(f"{plant.name}, scenario {scenario.id}, {n_steps} steps, cached draws")
    print("| samples N | " + " | ".join(str(r[0]) for r in rows) + " |")
    print("|---|" + "---|" * len(rows))
    print("| call ms | " + " | ".join(f"{r[1]:.2f}" for r in rows) + " |")
    print("| ns per trajectory-step | " + " | ".join(f"{r[2]:.0f}" for r in rows) + " |")


if __name__ == "__main__":
    main()
