"""Run ``acjax bench mc`` for every plant (float64 and float32) and print a Markdown table.

Usage: python bench/bench_mc.py [--samples 100] [--population 64] [--out bench/results.json]
Every ratio is against baselines measured in the same process (these machines are noisy).
"""

from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path

import acjax
from acjax.internal import bench_mc
from plants import list_plants

acjax.configure()

COLUMNS = [
    ("plant", "plant"),
    ("dtype", "dtype"),
    ("compile_s", "compile s"),
    ("mc_median_ms", "MC call ms (P=1)"),
    ("mc_cached_draws_ms", "same, cached draws ms"),
    ("population_median_ms", "population ms"),
    ("numpy_loop_ms", "NumPy loop ms"),
    ("solve_ivp_ms", "solve_ivp ms"),
    ("speedup_vs_numpy_loop", "x NumPy"),
    ("speedup_vs_numpy_loop_cached_draws", "x NumPy, cached draws"),
    ("speedup_vs_solve_ivp", "x solve_ivp"),
    ("trajectories_per_s", "traj/s"),
    ("ns_per_trajectory_step", "ns/traj-step"),
    ("compilations_after_warmup", "recompiles"),
    ("machine_speed_probe_s", "speed probe s"),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--population", type=int, default=64)
    parser.add_argument("--plants", default=",".join(list_plants()[:4]))
    parser.add_argument("--dtypes", default="float64,float32")
    parser.add_argument("--out", default=None, help="also write the rows as JSON")
    args = parser.parse_args()
    rows = []
    for plant in args.plants.split(","):
        for dtype in args.dtypes.split(","):
            rows.append(
                bench_mc(plant, samples=args.samples, population=args.population, dtype=dtype)
            )
            print(f"# done {plant} {dtype}", flush=True)
    print(
        f"\nmachine: {platform.processor() or platform.machine()}, "
        f"{__import__('os').cpu_count()} cores, scenario II (noise + disturbance), "
        f"{args.samples} samples x 1000-2000 Euler steps, population {args.population}\n"
    )
    print("| " + " | ".join(h for _, h in COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS))
    for row in rows:
        print("| " + " | ".join(str(row[k]) for k, _ in COLUMNS) + " |")
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
