"""The paper's Algorithm 1 (the workflow over a ladder), its six agents and sweeps of it."""

from __future__ import annotations

from acjax.internal import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "RunConfig": "orchestrator.options",
        "run_ladder": "orchestrator.paper.workflow",
        "SweepConfig": "orchestrator.paper.sweep",
        "run_sweep": "orchestrator.paper.sweep",
        "metric_line": "orchestrator.paper.workflow",
        "PromptContext": "orchestrator.paper.context",
        "Actor": "orchestrator.paper.actor",
        "Critic": "orchestrator.paper.critic",
        "Terminator": "orchestrator.paper.terminator",
        "Juror": "orchestrator.paper.juror",
        "JurorAnswer": "orchestrator.paper.juror",
        "Selector": "orchestrator.paper.selector",
        "SelectorAnswer": "orchestrator.paper.selector",
        "Scenarist": "orchestrator.paper.scenarist",
        "ScenaristAnswer": "orchestrator.paper.scenarist",
    },
)
