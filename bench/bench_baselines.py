"""Time the LQR solve + autodiff gradient check per plant, and the gradient tuner's 200 Adam
steps on the double pendulum (100 samples), with in-run baselines.

Usage: python bench/bench_baselines.py [--steps 200] [--samples 100]
Baselines measured in the same process: scipy's Riccati solve alone (for LQR), and one
forward Monte Carlo evaluation (for the gradient tuner's cost of a value-and-gradient step).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import scipy.linalg

import acjax
import plants
from acjax.baselines import gradtune, linearize, lqr

acjax.configure()


def _median(fn, repeats=7) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--samples", type=int, default=100)
    args = parser.parse_args()
    print(
        "| plant | LQR + check, first call s | LQR + check, after compile ms "
        "| scipy CARE alone ms | grad_norm_rel |"
    )
    print("|---|---|---|---|---|")
    for name in ("inverted_pendulum", "ball_beam", "double_pendulum", "dc_motor"):
        plant = plants.get_plant(name)
        start = time.perf_counter()
        result = lqr(plant)
        first = time.perf_counter() - start
        steady = _median(lambda p=plant: lqr(p))
        a, b = linearize(plant)
        care = _median(
            lambda a=a, b=b, r=result: scipy.linalg.solve_continuous_are(
                a, b, np.diag(r.q), np.array([[r.r]])
            )
        )
        print(
            f"| {name} | {first:.2f} | {steady * 1e3:.1f} | {care * 1e3:.2f} | "
            f"{result.grad_norm_rel:.1e} |"
        )

    plant = plants.DOUBLE_PENDULUM
    scenario = acjax.load_ladder(plant.name)[0]
    gradtune(plant, "FSF", scenario, steps=1, samples=args.samples)  # compile
    start = time.perf_counter()
    result = gradtune(plant, "FSF", scenario, steps=args.steps, samples=args.samples)
    wall = time.perf_counter() - start
    acjax.evaluate(plant, "FSF", result.params, scenario, samples=args.samples)
    forward = _median(
        lambda: acjax.evaluate(plant, "FSF", result.params, scenario, samples=args.samples)
    )
    per_step = wall / args.steps
    print(
        f"\ngradient tuner, double pendulum, {args.samples} samples: {args.steps} steps in "
        f"{wall:.1f} s ({per_step * 1e3:.1f} ms/step; one forward MC evaluation "
        f"{forward * 1e3:.1f} ms; ratio {per_step / forward:.1f}x); cost "
        f"{result.cost_curve[0]:.4f} -> {min(result.cost_curve):.4f}"
    )


if __name__ == "__main__":
    main()
