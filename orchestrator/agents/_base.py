"""The abstract agent: what every role defines in its own module (prompt, answer model,
validation, documented fallback, builtin policy)."""

from __future__ import annotations

import abc
from typing import Any, ClassVar, Generic, TypeVar

from pydantic import BaseModel

from orchestrator._prompts import PromptContext
from orchestrator._schemas import model_schema, validate_model

Answer = TypeVar("Answer")


class Agent(abc.ABC, Generic[Answer]):
    """One of the paper's six roles. The workflow asks an agent through an
    :class:`~orchestrator.AgentRunner`; it never needs to know the role's details.

    - :meth:`messages`: the chat messages for the current run state;
    - :meth:`schema`: the JSON schema sent with the request;
    - :meth:`validate`: parsed JSON -> the answer, or :class:`AnswerError` (quoted on re-ask);
    - :meth:`fallback`: the documented answer when every try failed;
    - :meth:`policy`: the builtin (offline) agent's JSON answer.
    """

    role: ClassVar[str]
    answer_model: ClassVar[type[BaseModel] | None] = None

    @abc.abstractmethod
    def messages(self, ctx: PromptContext) -> list[dict]: ...

    def schema(self, ctx: PromptContext) -> dict:
        assert self.answer_model is not None
        return model_schema(self.answer_model)

    def validate(self, data: Any, ctx: PromptContext) -> Answer:
        assert self.answer_model is not None
        return validate_model(self.answer_model, data)  # type: ignore[return-value]

    @abc.abstractmethod
    def fallback(self, ctx: PromptContext, error: str, data: Any) -> Answer:
        """``error``: the last problem; ``data``: the last JSON that parsed, or None."""

    @abc.abstractmethod
    def policy(self, ctx: PromptContext) -> dict:
        """The builtin agent's answer, the same JSON an LLM is asked for."""

    async def builtin_answer(self, ctx: PromptContext) -> dict:
        """:meth:`policy`, awaited (an agent whose policy simulates runs it off the loop)."""
        return self.policy(ctx)
