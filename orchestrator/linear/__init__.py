"""The linear-loop designer: the loop agents, a loop task through the design loop, acjax design."""

from __future__ import annotations

from acjax.internal import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "LoopActor": "orchestrator.linear.actor",
        "LoopCritic": "orchestrator.linear.critic",
        "LoopTerminator": "orchestrator.linear.terminator",
        "LoopContext": "orchestrator.linear.context",
        "TaskOutcome": "orchestrator.linear.outcome",
        "run_loop_task": "orchestrator.linear.task",
        "LoopDesignConfig": "orchestrator.linear.designer",
        "design_loop": "orchestrator.linear.designer",
    },
)
