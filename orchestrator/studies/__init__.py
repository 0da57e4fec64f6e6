"""Studies: the one driver, sweeps, executors (this process or Ray) and reports."""

from __future__ import annotations

from acjax.lazy import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "ExecutorOptions": "orchestrator.studies.executors",
        "SweepConfig": "orchestrator.studies.sweep",
        "run_sweep": "orchestrator.studies.sweep",
        "write_report": "orchestrator.studies.report",
    },
)
