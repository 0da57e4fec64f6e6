"""Linear loops: the loop agents and their context, a loop through the design loop, ControlEval."""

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
        "DesignConfig": "orchestrator.controleval.design",
        "design_loop": "orchestrator.controleval.design",
    },
)
