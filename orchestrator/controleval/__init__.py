"""ControlEval: the loop agents and their context, each task through the design loop, the study."""

from __future__ import annotations

from acjax.lazy import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "LoopActor": "orchestrator.controleval.actor",
        "LoopCritic": "orchestrator.controleval.critic",
        "LoopTerminator": "orchestrator.controleval.terminator",
        "LoopContext": "orchestrator.controleval.context",
        "ControlEvalConfig": "orchestrator.controleval.study",
        "TaskOutcome": "orchestrator.controleval.study",
        "run_controleval": "orchestrator.controleval.study",
        "design_task": "orchestrator.controleval.study",
    },
)
