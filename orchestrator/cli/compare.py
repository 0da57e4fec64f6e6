"""``acjax compare``: the paper's tables, agents against the baselines."""

from __future__ import annotations

import argparse
import sys

from acjax import internal as commandline
from acjax.errors import ConfigError


def _run_best(path: str, plant: str) -> dict[str, tuple[str, dict[str, float]]]:
    """Each scenario's best design in the run log ``path``, which must be a design run of
    ``plant`` that reached at least one proposal."""
    from orchestrator.log.mcap import LogError, read_run_log, records
    from orchestrator.log.schema import Proposal, RunConfigRecord, RunSummary

    messages, _ = read_run_log(path)
    configs = records(messages, RunConfigRecord)
    if configs and configs[0].plant != plant:
        raise ConfigError(f"{path} is a run of {configs[0].plant}, not of --plant {plant}")
    if not records(messages, Proposal):
        raise LogError(f"{path} holds no evaluated design (its run stopped before one)")
    summaries = records(messages, RunSummary)
    if summaries:
        return {
            s.id: (s.controller, s.best_params) for s in summaries[-1].scenarios if s.best_params
        }
    best: dict[str, tuple[float, str, dict]] = {}  # unfinished run: best proposal per scenario
    for p in records(messages, Proposal):
        if p.scenario not in best or p.score < best[p.scenario][0]:
            best[p.scenario] = (p.score, p.controller, p.params)
    return {k: (c, p) for k, (_, c, p) in best.items()}


def cmd_compare(args: argparse.Namespace) -> int:
    from acjax import resolve_plant
    from acjax.baselines import compare, markdown

    plant = resolve_plant(args.plant, u_max=args.u_max)
    scenarios = None if args.scenarios == "all" else args.scenarios.split(",")
    run_best = _run_best(args.run, plant.name) if args.run else None
    report = compare(
        plant,
        samples=args.samples,
        seed=args.seed,
        scenarios=scenarios,
        run_best=run_best,
        grad_steps=args.grad_steps,
        progress=None if args.json else (lambda s: print(s, file=sys.stderr, flush=True)),
    )
    text = markdown(report)
    if args.markdown:
        from pathlib import Path

        Path(args.markdown).parent.mkdir(parents=True, exist_ok=True)
        Path(args.markdown).write_text(text)
    if args.json:
        from acjax.cli import emit_json

        emit_json(report)
    else:
        print(text)
    return 0


def register_compare(sub: argparse._SubParsersAction) -> None:
    cmp_ = sub.add_parser(
        "compare",
        help="the paper's tables: agents vs LQR vs PID tuner vs gradient tuner",
        description="Evaluate, with the same seeds, the paper's AgenticControl parameters "
        "(Tables 2-4), LQR, the PID tuner, the published PIDTuner gains, the gradient tuner "
        "and (with --run) an agent run's best parameters; the paper's numbers beside ours.",
        **commandline.examples("acjax compare --plant inverted_pendulum --markdown ip.md",
                               "acjax compare --plant ball_beam --run bb.mcap --json"),
    )
    commandline.add_plant(cmp_)
    commandline.add_u_max(cmp_)
    commandline.add_samples(cmp_)
    commandline.add_seed(cmp_)
    cmp_.add_argument("--scenarios", default="all", help="all or a comma list of ladder ids")
    cmp_.add_argument("--run", help="an agent run's .mcap: add its best parameters")
    cmp_.add_argument("--grad-steps", type=commandline.positive, default=100,
                      help="gradient tuner steps (100)")
    cmp_.add_argument("--markdown", help="also write the table to this Markdown file")
    commandline.add_json(cmp_)
    cmp_.set_defaults(handler=cmd_compare)
