"""Sweep concurrency: 5 models x 10 seeds against the scripted OpenAI-compatible test server
with 200 ms latency per request, against the longest single run measured in the same process.

Usage: python bench/bench_sweep.py [--models 5] [--seeds 10] [--latency 0.2]
    [--stub-network] [--stub-simulation]
Prints wall time, the single-run baseline, their ratio (target <= 1.2), requests per second,
the event loop's lag, and the CPU seconds the sweep took: its process, its event-loop thread
and the server's process (two cores give 2 x wall). The stubs are for finding where the time
goes: ``--stub-network`` answers every agent request after ``latency`` seconds without HTTP
(the scripted server's answers), ``--stub-simulation`` reuses one simulation result per
controller (no XLA calls).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import acjax  # noqa: E402
from acjax._bench import machine_speed_probe_s  # noqa: E402
from orchestrator import RunConfig, run_design  # noqa: E402
from orchestrator._sweep import SweepConfig, run_sweep  # noqa: E402
from tests._fake_server import FakeOpenAI  # noqa: E402

acjax.configure()


def _serve(latency: float, queue, stop) -> None:
    """The scripted server in its own process, so that it does not share the sweep's GIL."""
    with FakeOpenAI(latency_s=latency) as server:
        queue.put(server.base_url)
        stop.wait()


def _cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds of process ``pid`` so far (Linux /proc; None elsewhere)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _stub_network(latency: float) -> None:
    from orchestrator import _client
    from tests._fake_server import default_answer

    async def chat(self, messages, *, schema=None, schema_name="answer"):
        started = time.monotonic()
        await asyncio.sleep(latency)
        text = json.dumps(default_answer(self.payload(messages, schema, schema_name)))
        return _client.ChatResult(
            text=text,
            reasoning=None,
            raw_text=text,
            usage=_client.Usage(100, 20),
            latency_s=time.monotonic() - started,
            retries=0,
            cost_usd=0.0,
        )

    _client.LLMClient.chat = chat


def _stub_simulation() -> None:
    from orchestrator import _workflow

    real, results = _workflow.evaluate, {}

    def evaluate(plant, controller, params, scenario, **kwargs):
        key = (str(controller), kwargs.get("record", False))
        if key not in results:
            results[key] = real(plant, controller, params, scenario, **kwargs)
        return results[key]

    _workflow.evaluate = evaluate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--models", type=int, default=5)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--latency", type=float, default=0.2)
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--stub-network", action="store_true")
    parser.add_argument("--stub-simulation", action="store_true")
    args = parser.parse_args()
    if args.stub_network:
        _stub_network(args.latency)
    if args.stub_simulation:
        _stub_simulation()
    os.environ["ACJAX_BENCH_KEY"] = "sk-bench"
    tmp = Path(tempfile.mkdtemp(prefix="acjax-bench-sweep-"))
    ctx = multiprocessing.get_context("spawn")
    queue, stop = ctx.Queue(), ctx.Event()
    proc = ctx.Process(target=_serve, args=(args.latency, queue, stop), daemon=True)
    proc.start()
    base_url = queue.get(timeout=60)
    try:
        names = [f"model{i}" for i in range(args.models)]
        models = tmp / "models.yaml"
        models.write_text(
            "models:\n"
            + "".join(
                f"  {n}:\n    base_url: {base_url}\n    model: {n}\n"
                "    api_key_env: ACJAX_BENCH_KEY\n    max_concurrency: 16\n"
                for n in names
            )
        )
        common = dict(
            plant="dc_motor",
            controllers=["P"],
            scenarios=["I"],
            max_iterations=args.iterations,
            min_iterations=1,
            max_reconsiderations=0,
            samples=10,
            models_file=str(models),
        )
        # warm-up (compile), then the baseline: runs of the sweep, each alone (first and last
        # model and seed; every run makes the same number of requests to the scripted server)
        warm = RunConfig(model=names[0], seed=99, out=str(tmp / "w.mcap"), **common)
        asyncio.run(run_design(warm))
        singles = []
        for model, seed in ((names[0], 0), (names[-1], args.seeds - 1)):
            start = time.monotonic()
            asyncio.run(
                run_design(
                    RunConfig(model=model, seed=seed, out=str(tmp / f"s{seed}.mcap"), **common)
                )
            )
            singles.append(time.monotonic() - start)
        config = SweepConfig(
            models=names,
            seeds=args.seeds,
            out=str(tmp / "sweep"),
            concurrency_per_model=args.seeds,
            **common,
        )
        server_before = _cpu_seconds(proc.pid)
        cpu_before, main_before = time.process_time(), time.thread_time()
        start = time.monotonic()
        data = asyncio.run(run_sweep(config, show_progress=False))
        wall = time.monotonic() - start
        cpu = {
            "sweep_process_cpu_s": round(time.process_time() - cpu_before, 2),
            "event_loop_thread_cpu_s": round(time.thread_time() - main_before, 2),
        }
        server_after = _cpu_seconds(proc.pid)
        if server_before is not None and server_after is not None:
            cpu["server_cpu_s"] = round(server_after - server_before, 2)
        requests = sum(
            r["summary"]["agent_calls"] for r in data["runs"].values() if r["status"] == "done"
        )
    finally:
        stop.set()
        proc.join(timeout=10)
    single = max(singles)
    done = sum(r["status"] == "done" for r in data["runs"].values())
    row = {
        "runs": args.models * args.seeds,
        "stubs": [n for n in ("network", "simulation") if getattr(args, f"stub_{n}")],
        "runs_done": done,
        "latency_s": args.latency,
        "sweep_wall_s": round(wall, 2),
        "longest_single_run_s": round(single, 2),
        "ratio": round(wall / single, 2),
        "requests": requests,
        "requests_per_s": round(requests / wall, 1),
        **cpu,
        "event_loop_lag_max_s": data["last_sweep"]["event_loop_lag_max_s"],
        "event_loop_lag_p50_s": data["last_sweep"]["event_loop_lag_p50_s"],
        **{k: v for k, v in data["last_sweep"].items() if k.startswith("simulation_")},
        "machine_speed_probe_s": machine_speed_probe_s(),
    }
    print(json.dumps(row, indent=2))


if __name__ == "__main__":
    main()
