"""Where a ladder run's record goes: the MCAP log (every agent call tagged with the scenario
and controller it served, the workflow events, the best designs' trajectories, the summary)
and the progress lines a person watches."""

from __future__ import annotations

from collections.abc import Callable

from orchestrator.log.mcap import RunLog
from orchestrator.log.schema import AgentCall, RunSummary, Trajectory, WorkflowEvent
from orchestrator.paper.results import ScenarioResult, verdict_line


class RunReporter:
    """The record of one run: ``log`` and ``progress`` (a line to show; None: silent)."""

    def __init__(self, log: RunLog, progress: Callable[[str], None] | None = None) -> None:
        self.log = log
        self.show = progress or (lambda line: None)
        self.stage: tuple[str | None, str | None] = (None, None)  #: (scenario, controller)

    def call(self, record: AgentCall) -> None:
        """An agent call, tagged with the stage it served."""
        record.scenario, record.controller = self.stage
        self.log.write(record)

    def event(self, kind: str, **data) -> None:
        """A workflow event."""
        self.log.write(WorkflowEvent(event=kind, **data))

    def trajectory(self, scenario: str, controller: str, params: dict, trajectory: dict) -> None:
        """A scenario's best design's trajectory summary."""
        self.log.write(Trajectory(scenario=scenario, controller=controller, params=params,
                                  **trajectory))  # fmt: skip

    def verdict(self, result: ScenarioResult, u_max: float) -> None:
        """A scenario's verdict as its progress line."""
        self.show(verdict_line(result.summary(), u_max))

    def summary(self, summary: RunSummary) -> None:
        """The run's last record."""
        self.log.write(summary)
