"""The answer models both agent families share: the Critic's and the Terminator's."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator


class CriticAnswer(BaseModel):
    """What a Critic answers: EXPLORE or EXPLOIT, its analysis and its advice to the Actor."""
    model_config = ConfigDict(extra="ignore")
    strategy: Literal["EXPLORE", "EXPLOIT"]
    result_analysis: str
    suggested_improvements: list[str] = Field(default_factory=list)


class TerminatorAnswer(BaseModel):
    """What a Terminator answers: TERMINATE_SUCCESS, TERMINATE_REDESIGN or CONTINUE, and why."""
    model_config = ConfigDict(extra="ignore")
    decision: Literal["TERMINATE_SUCCESS", "TERMINATE_REDESIGN", "CONTINUE"]
    reasoning: str
    recommendations: str = ""

    @field_validator("recommendations", mode="before")
    @classmethod
    def _join(cls, v: Any) -> Any:
        return "; ".join(map(str, v)) if isinstance(v, list) else v

