"""The Scenarist: designs the next rung of the scenario ladder (noise, uncertainty, initial
conditions, disturbance). Asked only with ``--scenario-source agent``."""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, final

from pydantic import BaseModel, ConfigDict, Field

from acjax import Scenario
from orchestrator.agents.agent import Agent
from orchestrator.paper.context import PromptContext, messages, system_fields

Finite = Annotated[float, Field(allow_inf_nan=False)]
#: the scenario fields the Scenarist chooses (the rest of a rung stays as shipped)
SCENARIO_FIELDS = (
    "id",
    "randomness_level",
    "param_uncertainty",
    "initial_condition_range",
    "disturbance_level",
)
_LEVEL_FOCUS = {1: "nominal conditions", 2: "measurement noise and actuator disturbances"}


class ScenaristAnswer(BaseModel):
    """What the Scenarist answers: one scenario of the ladder and its levels."""
    model_config = ConfigDict(extra="ignore")
    id: str
    randomness_level: Annotated[float, Field(ge=0, le=10, allow_inf_nan=False)]
    param_uncertainty: Annotated[float, Field(ge=0, lt=1, allow_inf_nan=False)]
    initial_condition_range: tuple[Finite, Finite]
    disturbance_level: Annotated[float, Field(ge=0, le=1e3, allow_inf_nan=False)]
    reasoning: str = ""

    def apply(self, rung: Scenario) -> Scenario:
        """``rung`` with the fields this answer chooses (a set-point step's rung keeps its
        plant at rest: its initial condition is not the Scenarist's to move)."""
        lo, hi = sorted(self.initial_condition_range)
        if rung.reference != 0.0:
            lo, hi = rung.initial_condition_range
        return rung.model_copy(
            update={
                "id": self.id or rung.id,
                "randomness_level": self.randomness_level,
                "param_uncertainty": self.param_uncertainty,
                "initial_condition_range": (lo, hi),
                "disturbance_level": self.disturbance_level,
            }
        )


def rung_fields(rung: Scenario) -> dict:
    """The shipped rung's values of the fields the Scenarist chooses."""
    return {k: getattr(rung, k) for k in SCENARIO_FIELDS}


@final
class Scenarist(Agent[PromptContext, ScenaristAnswer]):
    """``ctx.ladder_rung``: the shipped rung of this level (:func:`rung_fields`)."""

    role: ClassVar[str] = "scenarist"
    answer_model = ScenaristAnswer

    def messages(self, ctx: PromptContext) -> list[dict]:
        initial = {p: (lo + hi) / 2 for p, (lo, hi) in ctx.ranges.items()}
        stage = ("initial", "intermediate", "advanced")[min(ctx.scenario_level, 3) - 1]
        fields = system_fields(ctx) | {
            "parameters": ", ".join(f"{k}: {v:g}" for k, v in initial.items()),
            "level_focus": _LEVEL_FOCUS.get(ctx.scenario_level, "parametric uncertainty"),
            "stage": stage,
            "level": ctx.scenario_level,
            "n_levels": ctx.n_levels,
        }
        return messages(self.role, fields, fields)

    def fallback(self, ctx: PromptContext, error: str, data: Any) -> ScenaristAnswer:
        """The shipped rung."""
        return ScenaristAnswer.model_validate(ctx.ladder_rung)

    def policy(self, ctx: PromptContext) -> dict:
        rung = dict(ctx.ladder_rung or {})
        rung["reasoning"] = "Builtin scenarist: the plant's shipped scenario ladder."
        return rung
