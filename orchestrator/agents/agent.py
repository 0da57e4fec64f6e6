"""The abstract agent and the run state every agent sees (what each role defines in its own
module: prompt, answer model, validation, documented fallback, builtin policy), and the
Critic's strategy schedule over that state."""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Generic, Literal, TypeVar, cast

from pydantic import BaseModel

from acjax import Spec
from orchestrator.agents.analysis import Attempt
from orchestrator.agents.answers import CriticAnswer
from orchestrator.agents.schemas import model_schema, validate_model

Ranges = dict[str, tuple[float, float]]
#: "Early in the process (first 30% of iterations) ... EXPLORE"
EXPLORE_FRACTION = 0.3


@dataclass(kw_only=True)
class SearchContext:
    """The state of one search that every agent may look at: the parameter ranges, the spec,
    the iteration and its limits, the attempts so far, the latest one and the Critic's
    latest answer. Each agent family extends it with what its prompts show."""

    ranges: Ranges
    spec: Spec
    iteration: int = 1
    max_iterations: int = 20
    min_iterations: int = 5
    history: list[Attempt] = field(default_factory=list)
    current: Attempt | None = None
    feedback: CriticAnswer | None = None  #: the Critic's latest answer
    seed: int = 0


def recommended_strategy(ctx: SearchContext) -> Literal["EXPLORE", "EXPLOIT"]:
    """The prompts' schedule: EXPLORE in the first 30 % of the iterations or while the latest
    design is unstable, else EXPLOIT."""
    early = ctx.iteration <= math.ceil(EXPLORE_FRACTION * ctx.max_iterations)
    poor = ctx.current is not None and not ctx.current.stable
    return "EXPLORE" if early or poor else "EXPLOIT"


def critic_strategy(ctx: SearchContext) -> str:
    """The strategy of the Critic's latest answer (EXPLORE before its first)."""
    return ctx.feedback.strategy if ctx.feedback is not None else "EXPLORE"


Context = TypeVar("Context", bound=SearchContext)
Answer = TypeVar("Answer")


class Agent(abc.ABC, Generic[Context, Answer]):
    """One role over the run state ``Context`` answering ``Answer``. A design loop asks an
    agent through an :class:`~orchestrator.agents.runner.AgentRunner`; it never needs to know
    the role's details.

    - :meth:`messages`: the chat messages for the current run state;
    - :meth:`schema`: the JSON schema sent with the request;
    - :meth:`validate`: parsed JSON -> the answer, or ``AnswerError`` (quoted on re-ask);
    - :meth:`fallback`: the documented answer when every try failed;
    - :meth:`policy`: the builtin (offline) agent's JSON answer.
    """

    role: ClassVar[str]
    answer_model: ClassVar[type[BaseModel] | None] = None

    @abc.abstractmethod
    def messages(self, ctx: Context) -> list[dict]: ...

    def schema(self, ctx: Context) -> dict:
        assert self.answer_model is not None
        return model_schema(self.answer_model)

    def validate(self, data: Any, ctx: Context) -> Answer:
        assert self.answer_model is not None
        return cast(Answer, validate_model(self.answer_model, data))

    @abc.abstractmethod
    def fallback(self, ctx: Context, error: str, data: Any) -> Answer:
        """``error``: the last problem; ``data``: the last JSON that parsed, or None."""

    @abc.abstractmethod
    def policy(self, ctx: Context) -> dict:
        """The builtin agent's answer, the same JSON an LLM is asked for."""

    async def builtin_answer(self, ctx: Context) -> dict:
        """:meth:`policy`, awaited (an agent whose policy simulates runs it off the loop)."""
        return self.policy(ctx)
