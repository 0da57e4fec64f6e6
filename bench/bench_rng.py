"""Random bits and Gaussian draws of one double-pendulum Monte Carlo (100 samples x 1000
steps x 5 streams, float32): jax's threefry keys against the same keys in acjax's fused
implementation (the same numbers), and acjax's Gaussians (``standard_normal``, its
vectorised inverse error function on the fused bits), interleaved in one process.

Usage: python bench/bench_rng.py [--samples 100] [--steps 1000] [--repeats 31]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

import acjax
from acjax.internal import compiler_options, fused_threefry_key, standard_normal

acjax.configure()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=31)
    args = parser.parse_args()
    import jax  # after acjax (imported above): it sets float64 and the host devices first
    import jax.numpy as jnp

    shape = (args.steps, 5, args.samples)
    options = compiler_options()  # the simulator's and its draws' (512-bit vectors on AVX-512)
    kinds = {
        "bits": jax.jit(lambda k: jax.random.bits(k, shape, jnp.uint32), compiler_options=options),
        "normal": jax.jit(
            lambda k: jax.random.normal(k, shape, jnp.float32), compiler_options=options
        ),
    }
    keys = {"jax": lambda k: k, "fused": fused_threefry_key}
    times: dict[str, list[float]] = {f"{k}_{w}": [] for k in kinds for w in keys}
    ours = jax.jit(
        lambda k: standard_normal(fused_threefry_key(k), shape), compiler_options=options
    )
    jax.block_until_ready(ours(jax.random.key(0)))
    times["acjax_normal"] = []
    for fn in kinds.values():
        results = {w: np.asarray(fn(wrap(jax.random.key(0)))) for w, wrap in keys.items()}
        assert np.array_equal(results["jax"], results["fused"]), "the numbers differ"
    for i in range(args.repeats):
        for name, fn in kinds.items():
            for which, wrap in keys.items():
                key = wrap(jax.random.key(i))
                start = time.perf_counter()
                jax.block_until_ready(fn(key))
                times[f"{name}_{which}"].append(time.perf_counter() - start)
        key = jax.random.key(i)
        start = time.perf_counter()
        jax.block_until_ready(ours(key))
        times["acjax_normal"].append(time.perf_counter() - start)
    row = {"numbers": int(np.prod(shape))}
    for name in kinds:
        jax_ms = statistics.median(times[f"{name}_jax"]) * 1e3
        fused_ms = statistics.median(times[f"{name}_fused"]) * 1e3
        row |= {
            f"{name}_jax_ms": round(jax_ms, 3),
            f"{name}_fused_ms": round(fused_ms, 3),
            f"{name}_speedup": round(jax_ms / fused_ms, 2),
        }
    ours_ms = statistics.median(times["acjax_normal"]) * 1e3
    row |= {
        "acjax_normal_ms": round(ours_ms, 3),
        "acjax_normal_speedup_vs_jax": round(row["normal_jax_ms"] / ours_ms, 2),
        "acjax_normal_speedup_vs_fused": round(row["normal_fused_ms"] / ours_ms, 2),
    }
    print(json.dumps(row, indent=2))


if __name__ == "__main__":
    main()
