"""ControlEval, the ControlAgent benchmark: every task and trial through the linear designer."""

from __future__ import annotations

from acjax.internal import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "ControlEvalConfig": "orchestrator.controleval.study",
        "TaskOutcome": "orchestrator.linear.outcome",
        "run_controleval": "orchestrator.controleval.study",
    },
)
