"""A ControlEval task's outcome as the study records it and ``--json`` prints it."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from orchestrator.log.schema import Usage


class ControllerReport(BaseModel):
    kind: str
    params: dict[str, float]
    num: list[float]
    den: list[float]


class TaskOutcome(Usage):
    """One task and trial; ``success`` is the python-control judge's verdict on the final
    design, ``metrics`` and ``misses`` its; the agents' usage as every run reports it."""

    model_config = ConfigDict(ser_json_inf_nan="null")
    model: str
    file: str
    id: int
    trial: int
    category: str
    controller: ControllerReport | None
    success: bool
    #: met (the judge agrees), unreachable (every family's search stalled short of the
    #: spec), not converged (an iteration limit ended a search), or rejected (the loop metrics
    #: met the spec, the judge did not)
    verdict: str
    metrics: dict[str, float | None]
    misses: list[dict[str, Any]] = Field(default_factory=list)
    #: where in the uncertainty set each metric's worst case lies (none: the nominal plant)
    worst_at: dict[str, str] = Field(default_factory=dict)
    #: under uncertainty, each metric's nominal, worst (``at``) and 5th percentile (``p5``)
    #: over the plants drawn from the box
    spread: dict[str, dict[str, Any]] = Field(default_factory=dict)
    #: what the design was judged under beyond the nominal continuous loop, in words
    conditions: list[str] = Field(default_factory=list)
    iterations: int
    families: dict[str, str] = Field(default_factory=dict)  #: family -> how its search ended
    claimed_success: bool = False  #: a Terminator declared success the code did not find
    #: times the judge rejected a design and the search went on with the missed bounds tighter
    tightenings: int = 0
    evaluations: int = 0
    wall_s: float = 0.0
    mcap: str = ""

    @property
    def key(self) -> tuple[str, str, int, int]:
        return (self.model, self.file, self.id, self.trial)
