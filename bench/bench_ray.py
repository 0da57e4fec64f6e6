"""The same 20-run sweep on the local executor and on a 2-CPU local Ray cluster (started by
this process on 127.0.0.1), timed in the same process: the builtin agents (CPU-bound: the
Monte Carlo), and 5 scripted LLM models x 4 seeds (latency-bound: the scripted
OpenAI-compatible server in its own process, a fixed latency per request).

Usage: python bench/bench_ray.py [--latency 0.2] [--iterations 3] [--samples 100]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import os
import secrets
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

# a cluster on 127.0.0.1 only, with a token of its own; read when Ray is imported
os.environ.update({"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"})
os.environ.setdefault("RAY_AUTH_TOKEN", secrets.token_hex(16))

import acjax  # noqa: E402
from acjax.internal import machine_speed_probe_s  # noqa: E402
from bench.bench_sweep import _serve  # noqa: E402  (the scripted server in its own process)
from orchestrator import RunConfig  # noqa: E402
from orchestrator.paper.sweep import SweepConfig, run_sweep  # noqa: E402
from orchestrator.studies.executors import ExecutorOptions  # noqa: E402

acjax.configure()


def _timed(config: SweepConfig) -> float:
    start = time.monotonic()
    data = asyncio.run(run_sweep(config, show_progress=False))
    assert not data.failed(), data.failed()
    return time.monotonic() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--latency", type=float, default=0.2)
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--samples", type=int, default=100)
    args = parser.parse_args()
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    tmp = Path(tempfile.mkdtemp(prefix="acjax-bench-ray-"))
    ctx = multiprocessing.get_context("spawn")
    queue, stop = ctx.Queue(), ctx.Event()
    proc = ctx.Process(target=_serve, args=(args.latency, queue, stop), daemon=True)
    proc.start()
    base_url = queue.get(timeout=60)
    names = [f"model{i}" for i in range(5)]
    models = tmp / "models.yaml"
    models.write_text("models:\n" + "".join(
        f"  {n}:\n    base_url: {base_url}\n    model: {n}\n    max_concurrency: 16\n"
        for n in names
    ))  # fmt: skip
    common = dict(plant="dc_motor", controllers=["P"], scenarios=["I"],
                  max_iterations=args.iterations, min_iterations=1, max_reconsiderations=0,
                  samples=args.samples, models_file=str(models))  # fmt: skip
    studies = {
        "builtin, 20 seeds": dict(models=["builtin"], seeds=20),
        f"5 scripted models x 4 seeds, {args.latency:g} s a request": dict(models=names, seeds=4),
    }
    rows = []
    try:
        for label, study in studies.items():
            llm = study["models"] != ["builtin"]
            # an LLM run waits on the network: a tenth of a CPU each lets all 20 run at once
            on_ray = ExecutorOptions(kind="ray", cpus_per_run=0.1 if llm else 1.0)
            times = {}
            # each executor warmed up first (imports and compilations, in every Ray worker)
            runs = (("warm-local", None), ("warm-ray", on_ray), ("local", None), ("ray", on_ray))
            for name, executor in runs:
                config = SweepConfig(run=RunConfig(**common), out=str(tmp / f"{label}-{name}"),
                                     concurrency_per_model=20, executor=executor,
                                     **study)  # fmt: skip
                times[name] = _timed(config)
            rows.append({"study": label, "local_s": round(times["local"], 2),
                         "ray_s": round(times["ray"], 2),
                         "ray_over_local": round(times["ray"] / times["local"], 2)})  # fmt: skip
    finally:
        stop.set()
        queue.get(timeout=10)  # the server's peak in flight, sent as it stops
        proc.join(timeout=10)
        ray.shutdown()
    print(json.dumps({"rows": rows, "machine_speed_probe_s": machine_speed_probe_s()}, indent=2))


if __name__ == "__main__":
    main()
