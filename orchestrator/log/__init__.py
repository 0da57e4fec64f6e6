"""Run logs: one record type per MCAP topic, the usage record, the MCAP writer and reader."""

from __future__ import annotations

from acjax.lazy import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "AgentCall": "orchestrator.log.records",
        "CallAttempt": "orchestrator.log.records",
        "Proposal": "orchestrator.log.records",
        "Record": "orchestrator.log.records",
        "RunConfigRecord": "orchestrator.log.records",
        "RunSummary": "orchestrator.log.records",
        "ScenarioSummary": "orchestrator.log.records",
        "Trajectory": "orchestrator.log.records",
        "Usage": "orchestrator.log.records",
        "WorkflowEvent": "orchestrator.log.records",
        "RunLog": "orchestrator.log.mcap",
        "read_log": "orchestrator.log.mcap",
        "records": "orchestrator.log.mcap",
    },
)
