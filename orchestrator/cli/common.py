"""What the orchestrator's commands share: the run options, the executor options, the
loop-design options, running the agents to an end and ``--json``."""

from __future__ import annotations

import argparse
import sys

from acjax import internal as commandline


def executor_options(args: argparse.Namespace):
    """The executor options (--executor, --ray-*) of a study command."""
    from orchestrator.studies.executors import ExecutorOptions

    return ExecutorOptions(kind=args.executor, address=args.ray_address,
                           results=args.ray_results, retries=args.ray_retries,
                           cpus_per_run=args.ray_cpus_per_run)  # fmt: skip


def run_config(args: argparse.Namespace, **overrides):
    """The RunConfig of the design options ``acjax run`` and ``acjax sweep`` share, with what
    the command sets itself (a sweep's model, seed and log path)."""
    from orchestrator.options import from_args

    return from_args(args, **overrides)


def run_agents(coroutine):
    """Run a design that asks agents to its end; an LLM error that ends it is one line on
    stderr and None (the command exits 1)."""
    import asyncio

    from orchestrator.llm.errors import LLMError

    try:
        return asyncio.run(coroutine)
    except LLMError as exc:
        print(f"acjax: error: {exc}", file=sys.stderr)
        return None


def emit(record) -> int:
    """``--json``: the record as one JSON object."""
    from acjax.cli import emit_json

    emit_json(record.model_dump(mode="json"))
    return 0


#: A loop design's families in the order tried, and its Actor iterations per family
#: (orchestrator.linear.task's defaults; here as text, so that parsing imports nothing)
LOOP_FAMILIES, LOOP_MAX_ITERATIONS = ("PI", "LEADLAG", "PID"), 10


def add_loop_options(parser: argparse.ArgumentParser) -> None:
    """``--controllers`` and ``--max-iterations`` of a linear loop design."""
    order = ",".join(LOOP_FAMILIES)
    parser.add_argument("--controllers", type=commandline.comma_list, default=list(LOOP_FAMILIES),
                        help=f"controller families in the order tried (PI, LEADLAG, PID, P, PD; "
                        f"default "
                        f"{order})")  # fmt: skip
    parser.add_argument("--max-iterations", type=commandline.positive,
                        default=LOOP_MAX_ITERATIONS,
                        help=f"Actor iterations per controller family (default "
                        f"{LOOP_MAX_ITERATIONS})")  # fmt: skip
