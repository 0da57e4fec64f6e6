"""``acjax log``: run logs read back."""

from __future__ import annotations

import argparse
import json
import sys

from acjax import internal as commandline


def cmd_log_show(args: argparse.Namespace) -> int:
    from orchestrator.log.mcap import read_run_log
    from orchestrator.log.schema import (
        BY_TOPIC,
        AgentCall,
        Proposal,
        RunConfigRecord,
        RunSummary,
        WorkflowEvent,
    )

    messages, complete = read_run_log(args.file)
    role = args.role.lower() if args.role else None
    for m in messages:
        if m.topic not in BY_TOPIC:
            continue  # a topic this version does not know
        r = m.record
        if isinstance(r, RunConfigRecord) and not role:
            print(f"=== RUN {r.plant} | model {r.model} | seed {r.seed} ===")
        elif isinstance(r, WorkflowEvent) and not role:
            fields = r.model_dump(mode="json", exclude_none=True, exclude={"event"})
            print(f"=== {r.event.upper()} === " + json.dumps(fields))
        elif isinstance(r, Proposal) and not role:
            print(r.line)
        elif isinstance(r, AgentCall) and (role is None or r.role == role):
            print(
                f"--- {r.role.upper()} (iteration {r.iteration}"
                + (f", scenario {r.scenario}" if r.scenario else "")
                + ")"
            )
            if args.prompts:
                for msg in r.messages:
                    print(f"[{msg['role']}]\n{msg['content']}\n")
            print(json.dumps(r.parsed, indent=4))
            if r.repairs or r.fallback:
                print(f"    repairs: {r.repairs} fallback: {r.fallback}")
        elif isinstance(r, RunSummary) and not role:
            fields = r.model_dump(include={"success", "agent_calls", "repairs", "cost_usd"})
            print("=== FINAL REPORT === " + json.dumps(fields))
    if not complete:
        print(
            f"(log {args.file} was not finished: recovered {len(messages)} messages)",
            file=sys.stderr,
        )
    return 0


def register_log(sub: argparse._SubParsersAction) -> None:
    log = sub.add_parser(
        "log", help="read run logs", description="Read MCAP run logs.",
        **commandline.examples("acjax log show run.mcap --role actor"),
    )  # fmt: skip
    log_sub = log.add_subparsers(dest="log_command", metavar="LOG")
    show = log_sub.add_parser(
        "show",
        help="print a run like the paper's Supplementary C",
        description="Print the metric lines, workflow events and each agent's JSON answer.",
        **commandline.examples("acjax log show run.mcap", "acjax log show run.mcap --role "
                               "actor --prompts"),
    )  # fmt: skip
    show.add_argument("file", help="run.mcap (an unfinished file is recovered)")
    show.add_argument(
        "--role", choices=("selector", "scenarist", "actor", "critic", "terminator", "juror")
    )
    show.add_argument("--prompts", action="store_true", help="also print the prompts")
    show.set_defaults(handler=cmd_log_show)
    log.set_defaults(handler=lambda a: (log.print_help(), 2)[1])
