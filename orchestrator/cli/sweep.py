"""``acjax sweep``: models x seeds of ``acjax run``, concurrently, resumable."""

from __future__ import annotations

import argparse

from acjax import internal as commandline
from orchestrator.cli.common import executor_options, run_config
from orchestrator.options import add_options


def cmd_sweep(args: argparse.Namespace) -> int:
    import asyncio

    from orchestrator.paper.sweep import SweepConfig, run_sweep

    models = args.models
    config = SweepConfig(
        run=run_config(args, model="builtin", seed=0, out=None),
        models=models,
        seeds=args.seeds,
        out=args.out,
        concurrency_per_model=args.concurrency_per_model,
        replay=args.replay,
        executor=executor_options(args),
        fresh=args.fresh,
    )
    data = asyncio.run(run_sweep(config, show_progress=not args.quiet))
    done, failed = data.done(), data.failed()
    print(f"sweep {args.out}: {len(done)} runs done, {len(failed)} failed, {data.wall_s:.1f} s")
    for r in failed.values():
        print(f"  {r.model} seed {r.seed}: {r.error}")
    print(f"manifest: {args.out}/manifest.json; report: acjax report {args.out}")
    return 1 if failed and not done else 0  # every run failed


def register_sweep(sub: argparse._SubParsersAction) -> None:
    sw = sub.add_parser(
        "sweep",
        help="models x seeds, concurrently, with resume and replay",
        description="Run every (model, seed) pair concurrently in one event loop, each limited "
        "by its endpoint's limits; one MCAP per run and a manifest. Rerunning the same "
        "command resumes: finished runs are skipped, unfinished ones continue from their last "
        "recorded answer. --replay DIR re-executes a recorded sweep without network.",
        **commandline.examples(
            "acjax sweep --plant double_pendulum --controllers FSF --models builtin --seeds 3",
            'acjax sweep --plant double_pendulum --controllers FSF \\\n'
            '    --models deepseek-v3,deepseek-r1-70b,llama-4-17b,gpt-4o-mini,gemma2-27b \\\n'
            "    --seeds 10 --out sweeps/dip",
            "acjax sweep ... --out sweeps/dip-replay --replay sweeps/dip",
            "acjax sweep ... --executor ray --ray-address auto --out /shared/sweeps/dip",
            "acjax report sweeps/dip",
        ),
    )
    add_options(sw, exclude=("model", "seed"))
    commandline.add_models(sw, required=True)
    sw.add_argument(
        "--seeds", type=commandline.positive, default=10, help="seeds 0..N-1 per model (10)"
    )
    sw.add_argument(
        "--concurrency-per-model",
        type=commandline.positive,
        default=8,
        help="runs of one model at a time (default 8)",
    )
    sw.add_argument("--out", default="sweeps/run", help="directory (default sweeps/run)")
    sw.add_argument("--replay", metavar="DIR", help="answer from this recorded sweep")
    commandline.add_quiet(sw)
    commandline.add_fresh(sw)
    commandline.add_executor(sw)
    sw.set_defaults(handler=cmd_sweep)
