"""Run logs: one record type per MCAP topic, the usage record, the MCAP writer and reader."""

from __future__ import annotations

from acjax.internal import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "AgentCall": "orchestrator.log.schema",
        "CallAttempt": "orchestrator.log.schema",
        "Proposal": "orchestrator.log.schema",
        "Record": "orchestrator.log.schema",
        "RunConfigRecord": "orchestrator.log.schema",
        "RunSummary": "orchestrator.log.schema",
        "ScenarioSummary": "orchestrator.log.schema",
        "Trajectory": "orchestrator.log.schema",
        "Usage": "orchestrator.llm.usage",
        "WorkflowEvent": "orchestrator.log.schema",
        "RunLog": "orchestrator.log.mcap",
        "read_log": "orchestrator.log.mcap",
        "records": "orchestrator.log.mcap",
    },
)
