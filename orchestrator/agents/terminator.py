"""The Terminator both agent families build on: its answer, documented fallback and builtin
answer form (each family writes its prompt and decision rule)."""

from __future__ import annotations

from typing import Any, ClassVar, Generic

from orchestrator.agents.agent import Agent, Context
from orchestrator.agents.answers import TerminatorAnswer


class TerminatorBase(Agent[Context, TerminatorAnswer], Generic[Context]):
    """A Terminator: after each iteration, CONTINUE, TERMINATE_SUCCESS or
    TERMINATE_REDESIGN. Each family writes its prompt and builtin policy."""

    role: ClassVar[str] = "terminator"
    answer_model = TerminatorAnswer

    def fallback(self, ctx: Context, error: str, data: Any) -> TerminatorAnswer:
        """CONTINUE: the iteration limit still ends the search."""
        return TerminatorAnswer(
            decision="CONTINUE", reasoning="fallback: terminator answer unusable"
        )

    @staticmethod
    def answer(decision: str, reasoning: str, recommendations: str) -> dict:
        """A builtin policy's answer, in the JSON an LLM gives."""
        return {"decision": decision, "reasoning": reasoning, "recommendations": recommendations}
