"""Studies: the one driver, executors (this process or Ray), progress, reports, plots, export."""

from __future__ import annotations

from acjax.internal import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "ExecutorOptions": "orchestrator.studies.executors",
        "write_report": "orchestrator.studies.report",
    },
)
