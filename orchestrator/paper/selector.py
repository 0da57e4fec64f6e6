"""The Selector: picks the next controller type to design."""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal, final

from pydantic import BaseModel, ConfigDict, Field

from orchestrator.agents.agent import Agent
from orchestrator.agents.schemas import AnswerError, validate_model
from orchestrator.paper.context import PromptContext, messages, system_fields

Finite = Annotated[float, Field(allow_inf_nan=False)]


class SelectorAnswer(BaseModel):
    """What the Selector answers: the next controller kind and its starting parameters."""
    model_config = ConfigDict(extra="ignore")
    controller_type: Literal["P", "PI", "PD", "PID", "FSF"]
    parameters: dict[str, Finite] = Field(default_factory=dict)
    reasoning: str


@final
class Selector(Agent[PromptContext, SelectorAnswer]):
    """``ctx.available_controllers``: the controllers not tried yet, in the configured order."""

    role: ClassVar[str] = "selector"
    answer_model = SelectorAnswer

    def messages(self, ctx: PromptContext) -> list[dict]:
        spec = ctx.spec
        available = "\n".join(
            f"- {c}: ({', '.join(f'{p}: [{lo:g}, {hi:g}]' for p, (lo, hi) in r.items())})"
            for c, r in ctx.available_controllers.items()
        )
        fields = system_fields(ctx) | {
            "target_mse": f"{spec.upper('mse'):g}",
            "target_ts": f"{spec.upper('settling_time'):g}s",
            "target_os": f"{spec.upper('overshoot'):g}%",
            "available_controllers": available,
            "controller_choices": "|".join(ctx.available_controllers),
        }
        return messages(self.role, fields, fields)

    def validate(self, data: Any, ctx: PromptContext) -> SelectorAnswer:
        answer = validate_model(SelectorAnswer, data)
        if answer.controller_type not in ctx.available_controllers:
            raise AnswerError(
                f"controller_type must be one of {', '.join(ctx.available_controllers)}"
            )
        return answer

    def fallback(self, ctx: PromptContext, error: str, data: Any) -> SelectorAnswer:
        """The next controller in the configured order."""
        first = next(iter(ctx.available_controllers))
        return SelectorAnswer(controller_type=first, reasoning="fallback: next in order")

    def policy(self, ctx: PromptContext) -> dict:
        kind = next(iter(ctx.available_controllers))
        ranges = ctx.available_controllers[kind]
        return {
            "controller_type": kind,
            "parameters": {p: round((lo + hi) / 2, 6) for p, (lo, hi) in ranges.items()},
            "reasoning": "Builtin selector: the next controller of the configured order, "
            "starting at the middle of its ranges.",
        }
