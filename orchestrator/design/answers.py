"""The answer models both agent families share (the Critic's and the Terminator's) and the
Critic's strategy schedule."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

if TYPE_CHECKING:
    from orchestrator.design.agent import DesignContext

#: "Early in the process (first 30% of iterations) ... EXPLORE"
EXPLORE_FRACTION = 0.3


class CriticAnswer(BaseModel):
    model_config = ConfigDict(extra="ignore")
    strategy: Literal["EXPLORE", "EXPLOIT"]
    result_analysis: str
    suggested_improvements: list[str] = Field(default_factory=list)


class TerminatorAnswer(BaseModel):
    model_config = ConfigDict(extra="ignore")
    decision: Literal["TERMINATE_SUCCESS", "TERMINATE_REDESIGN", "CONTINUE"]
    reasoning: str
    recommendations: str = ""

    @field_validator("recommendations", mode="before")
    @classmethod
    def _join(cls, v: Any) -> Any:
        return "; ".join(map(str, v)) if isinstance(v, list) else v


def recommended_strategy(ctx: DesignContext) -> Literal["EXPLORE", "EXPLOIT"]:
    """The prompts' schedule: EXPLORE in the first 30 % of the iterations or while the latest
    design is unstable, else EXPLOIT."""
    early = ctx.iteration <= math.ceil(EXPLORE_FRACTION * ctx.max_iterations)
    poor = ctx.current is not None and not ctx.current.stable
    return "EXPLORE" if early or poor else "EXPLOIT"


def critic_strategy(ctx: DesignContext) -> str:
    """The strategy of the Critic's latest answer (EXPLORE before its first)."""
    return ctx.feedback.strategy if ctx.feedback is not None else "EXPLORE"
