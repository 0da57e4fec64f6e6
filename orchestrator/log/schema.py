"""The records of a run's MCAP log, one pydantic model per topic: the writer serialises
them, every reader (report, compare, resume, ``acjax log show``) parses them, and their JSON
Schemas are written into the file. Unknown fields are kept, so files written by other
versions stay readable."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from acjax import DEFAULT_SAMPLES
from orchestrator.llm.usage import Usage
from orchestrator.options import DEFAULT_MAX_RECONSIDERATIONS

#: a metric value; null where it never happens (a settling time of +inf) or is not finite
MetricValue = float | None

#: Every verdict and what it claims, checked by code (only ``met`` and ``infeasible`` prove
#: something of the family)
VERDICTS = {
    "met": "the best design meets the spec, checked by code",
    "infeasible": "no design can meet the spec, proven and the proof named: a certificate "
                  "(no gains make the linearised loop Hurwitz, a proof for the "
                  "linearisation; or a loop's gain margin cannot reach the bound), or a "
                  "certified lower bound beyond the target",
    "not met": "the search converged or spent its budget and its best design misses; the "
               "limit beside it says what the actuator allows, and proves nothing for the "
               "family",
    "not converged": "an iteration limit ended a search that was still improving",
    "rejected": "the loop metrics met the spec and the independent judge did not",
}


def read_verdict(verdict: str | None, *, proven: bool = False) -> str | None:
    """A verdict in today's words: older logs' ``unreachable`` is ``infeasible`` where a
    proof stands beside it (``proven``), else ``not met``."""
    if verdict == "unreachable":
        return "infeasible" if proven else "not met"
    return verdict


class Record(BaseModel):
    """One message of a run log; ``topic`` names its MCAP channel."""

    model_config = ConfigDict(extra="allow", ser_json_inf_nan="null")
    topic: ClassVar[str]
    description: ClassVar[str]


class RunConfigRecord(Record):
    """``/run/config``: the run's options, plant, model, seed, ladder and endpoint (never a key)."""
    topic: ClassVar[str] = "/run/config"
    description: ClassVar[str] = "Run configuration (model, plant, scenarios); never secrets"
    plant: str
    model: str = "builtin"
    seed: int = 0
    samples: int = DEFAULT_SAMPLES
    controllers: list[str] | None = None
    scenarios: list[str] | None = None
    max_iterations: int | None = None
    min_iterations: int | None = None
    max_reconsiderations: int = DEFAULT_MAX_RECONSIDERATIONS
    profile: str = "paper"
    scenario_source: str = "ladder"
    targets: dict[str, float] | None = None
    on_unreachable: str = "continue"
    models_file: str | None = None
    out: str | None = None
    backend: str | None = None
    replay: str | None = None
    endpoint: dict[str, Any] | None = None
    #: a ControlEval task's spec: its bounds (metric, lower, upper); a design run's: its text
    spec: list[dict[str, Any]] | str | None = None
    #: a design run's ladder, as designed (every scenario's fields)
    ladder: list[dict[str, Any]] | None = None
    #: the actuator limit the run gave its plant (None: the plant's own)
    u_max: float | None = None
    #: a loop design's controller sample time (None: judged in continuous time)
    controller_dt: float | None = None
    #: a loop design's uncertainty fraction and set-point step (None: none, and 1)
    uncertainty: float | None = None
    step: float | None = None
    #: a loop design's anti-windup law (None: none)
    anti_windup: str | None = None


class CallAttempt(BaseModel):
    """One try of an agent call: enough to replay it (``raw_text`` None: the request failed)."""

    model_config = ConfigDict(extra="allow")
    request_sha: str
    error: str | None = None
    raw_text: str | None = None
    reasoning: str | None = None
    prompt_tokens: int = 0
    completion_tokens: int = 0
    cost_usd: float = 0.0
    retries: int = 0
    faults: list[str] = Field(default_factory=list)
    latency_s: float = 0.0


class AgentCall(Record):
    """Everything about one agent call: the messages, each try, the answer used."""

    topic: ClassVar[str] = "/agent/call"
    description: ClassVar[str] = "One agent call: messages, raw text, parsed JSON, repairs, usage"
    role: str
    iteration: int
    messages: list[dict[str, Any]]
    attempts: list[CallAttempt] = Field(default_factory=list)
    parsed: Any = None
    repairs: list[str] = Field(default_factory=list)
    fallback: str | None = None
    prompt_tokens: int = 0
    completion_tokens: int = 0
    latency_s: float = 0.0
    retries: int = 0
    cost_usd: float = 0.0
    faults: list[str] = Field(default_factory=list)
    scenario: str | None = None
    controller: str | None = None


class Proposal(Record):
    """One evaluated proposal with the Monte Carlo mean of each metric."""

    topic: ClassVar[str] = "/eval/proposal"
    description: ClassVar[str] = "One evaluated proposal with its Monte Carlo metric summary"
    scenario: str
    controller: str
    iteration: int
    round: int = 0
    params: dict[str, float]
    metrics: dict[str, MetricValue]
    stable_fraction: float
    score: float
    strategy: str = "UNKNOWN"
    ranges: dict[str, list[float]] = Field(default_factory=dict)
    line: str = ""
    samples: int = DEFAULT_SAMPLES


class Trajectory(Record):
    """The mean and 5-95 % band of a scenario's best design over time (downsampled)."""

    topic: ClassVar[str] = "/eval/trajectory"
    description: ClassVar[str] = "Downsampled mean trajectories of a scenario's best proposal"
    scenario: str
    controller: str
    params: dict[str, float]
    dt: float
    output: str
    y_mean: list[float]
    y_p05: list[float]
    y_p95: list[float]
    u_mean: list[float]
    u_p05: list[float]
    u_p95: list[float]


#: The events a run writes
EventKind = Literal[
    "controller_selected",
    "scenario_start",
    "terminator_overridden",
    "termination",
    "scenario_verdict",
    "search_continued",
    "juror_decision",
    "controller_switch",
    "rung_left_out",
    "spec_tightened",
]
#: Events that logs of older versions hold: read, never written
LegacyEventKind = Literal["scenario_success"]


class WorkflowEvent(Record):
    """A step of the workflow; which fields are set depends on ``event``."""

    topic: ClassVar[str] = "/workflow/event"
    description: ClassVar[str] = "Scenario start, termination, juror decision, controller switch"
    event: EventKind | LegacyEventKind
    scenario: str | dict[str, Any] | None = None  #: an id; scenario_start: the whole scenario
    controller: str | None = None
    level: int | None = None
    iteration: int | None = None
    decision: str | None = None
    reasoning: str | None = None
    reason: str | None = None
    remaining: list[str] | None = None
    params: dict[str, float] | None = None
    old_range: dict[str, list[float]] | None = None
    new_range: dict[str, list[float]] | None = None
    reconsiderations: int | None = None
    next: str | None = None
    verdict: str | None = None  #: one of :data:`VERDICTS`
    declared_success: bool | None = None
    misses: list[dict[str, Any]] | None = None
    reference: dict[str, Any] | None = None
    limit: dict[str, Any] | None = None  #: the best input within the actuator limit
    #: why no design of the family can meet the spec (no search ran)
    certificate: dict[str, Any] | None = None
    iterations: int | None = None

    @model_validator(mode="after")
    def _today(self) -> WorkflowEvent:
        self.verdict = read_verdict(self.verdict, proven=self.certificate is not None)
        return self


class ScenarioSummary(BaseModel):
    """One scenario's final design and verdict in a summary: its controller, parameters, metrics,
    misses, reference, limit and certificate."""
    model_config = ConfigDict(extra="allow", ser_json_inf_nan="null")
    id: str
    controller: str
    best_params: dict[str, float] | None = None
    best_metrics: dict[str, MetricValue] | None = None
    stable_fraction: float | None = None
    iterations: int = 0
    success: bool = False
    #: one of :data:`VERDICTS`, judged by code (the missed bounds in ``misses``)
    verdict: str | None = None
    declared_success: bool = False  #: what the Terminator claimed
    misses: list[dict[str, Any]] = Field(default_factory=list)
    reference: dict[str, Any] | None = None  #: LQR under the same Monte Carlo
    #: the best input within the actuator limit under the same Monte Carlo
    limit: dict[str, Any] | None = None
    #: why no gains of the family make the linearised loop Hurwitz (no search ran)
    certificate: dict[str, Any] | None = None
    #: the best design handed over: family, params and C(s)'s num / den, or FSF's K and the
    #: state names (acjax.export.controller_design); ``controller`` names the family
    design: dict[str, Any] | None = None
    #: where the spec bounds a loop metric, the design's loop linearised over the rung's
    #: uncertainty set (nominal, the box's vertices, every sample's parameters):
    #: ``{metric: {nominal, worst, p5, at}}``, p5 the value 95 % of the samples do better than
    loop_metrics: dict[str, Any] | None = None

    @model_validator(mode="after")
    def _today(self) -> ScenarioSummary:
        proven = self.certificate is not None or bool((self.limit or {}).get("proof"))
        self.verdict = read_verdict(self.verdict, proven=proven)
        return self


class RunSummary(Record, Usage):
    """``/run/summary``: the run's verdicts, each scenario's final design, and its usage."""
    topic: ClassVar[str] = "/run/summary"
    description: ClassVar[str] = "Final summary of the run"
    plant: str
    model: str
    success: bool
    scenarios: list[ScenarioSummary] = Field(default_factory=list)  #: each one's last design
    #: every (controller, scenario) verdict in the order reached, certified ones included
    designs: list[ScenarioSummary] = Field(default_factory=list)
    #: controller -> scenario id -> verdict, for every controller tried
    verdicts: dict[str, dict[str, str]] = Field(default_factory=dict)
    iterations: int = 0  #: of every scenario's last search
    evaluations: int = 0
    wall_s: float = 0.0
    mcap: str = ""
    replayed_answers: int | None = None
    #: seconds of each phase of the run (orchestrator.timing.PHASES) and ``wall``, their sum;
    #: None where runs shared the process (a sweep's concurrent runs)
    time_profile: dict[str, float] | None = None

    @model_validator(mode="after")
    def _today(self) -> RunSummary:
        proven = {(d.controller, d.id): d.verdict for d in self.designs}
        self.verdicts = {c: {i: read_verdict(v, proven=proven.get((c, i)) == "infeasible")
                             for i, v in rows.items()}
                         for c, rows in self.verdicts.items()}  # fmt: skip
        return self


RECORD_TYPES: tuple[type[Record], ...] = (
    RunConfigRecord,
    AgentCall,
    Proposal,
    Trajectory,
    WorkflowEvent,
    RunSummary,
)
BY_TOPIC: dict[str, type[Record]] = {r.topic: r for r in RECORD_TYPES}
