"""Where agents' answers come from (an OpenAI-compatible model, the builtin policies, or a
recorded run) and the runner that asks an agent, validates, re-asks with the validation
error quoted, and falls back."""

from __future__ import annotations

import abc
import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import orchestrator.timing as timing
from acjax import AcjaxError, ConfigError
from orchestrator.agents.agent import Agent, Answer, Context, SearchContext
from orchestrator.agents.schemas import AnswerError, extract_json
from orchestrator.llm.client import ChatResult, LLMClient, dumps, strip_think
from orchestrator.llm.errors import (
    APIConnectionError,
    AuthenticationError,
    BadRequestError,
    LLMError,
    PaymentRequiredError,
)
from orchestrator.llm.models import get_model
from orchestrator.log.schema import AgentCall, CallAttempt, Usage

#: Re-asks after an invalid answer before the documented fallback is used.
MAX_REASKS = 2
#: Consecutive requests that end in an LLMError (after the client's retries) before the run
#: is abandoned: the endpoint is down, not flaky.
MAX_CONSECUTIVE_FAILURES = 3
#: Errors that no retry or fallback can fix: the run stops with the message.
FATAL_ERRORS = (AuthenticationError, PaymentRequiredError, BadRequestError)

BUILTIN_NAME = "builtin agents, no LLM"


@dataclass
class AgentRequest:
    """One request to a backend: the agent asked, its messages (with any re-ask turns), the
    answer's JSON schema, the run state and the run's sampling seed (sent to the model)."""

    agent: Agent[Any, Any]
    messages: list[dict]
    schema: dict
    context: SearchContext
    seed: int | None = None

    @property
    def role(self) -> str:
        return self.agent.role


class AgentBackend(abc.ABC):
    """Produces the raw text of an answer; the runner parses and validates it."""

    name: str
    is_llm: bool

    @abc.abstractmethod
    async def complete(self, request: AgentRequest) -> ChatResult: ...

    async def aclose(self) -> None:
        return None


class LLMBackend(AgentBackend):
    """Answers from an LLM endpoint through :class:`~orchestrator.llm.LLMClient`."""
    is_llm = True

    def __init__(self, name: str, client: LLMClient) -> None:
        self.name = name
        self.client = client

    async def complete(self, request: AgentRequest) -> ChatResult:
        return await self.client.chat(
            request.messages, schema=request.schema, schema_name=f"{request.role}_answer",
            seed=request.seed,
        )  # fmt: skip

    async def aclose(self) -> None:
        await self.client.aclose()


class BuiltinBackend(AgentBackend):
    """Deterministic agents that speak the same JSON as an LLM; no network, no key."""

    is_llm = False
    name = "builtin"

    async def complete(self, request: AgentRequest) -> ChatResult:
        start = time.monotonic()
        answer = await request.agent.builtin_answer(request.context)
        text = dumps(answer)
        return ChatResult(text, None, text, Usage(), time.monotonic() - start, 0, 0.0)


class AgentRunner:
    """Ask an agent; validate; re-ask up to MAX_REASKS times quoting the error; fall back.

    The agent's ``validate`` turns parsed JSON into the answer or raises AnswerError; its
    ``fallback`` gives the documented default. Every rejected answer counts as one repair
    (re-asked, or replaced by the fallback), and so does a fallback after failed requests.
    ``seed``: the run's sampling seed, sent with every request (a backend is shared by the
    runs of a study, each with its own seed).
    """

    def __init__(
        self,
        backend: AgentBackend,
        on_record: Callable[[AgentCall], None],
        *,
        seed: int | None = None,
    ) -> None:
        self.backend = backend
        self.on_record = on_record
        self.seed = seed
        self._usage = Usage()
        self._consecutive_failures = 0

    def usage(self) -> Usage:
        """The counters of every call so far (LLM calls: none for the builtin agents)."""
        u = self._usage
        llm_calls = u.agent_calls if self.backend.is_llm else 0
        return u.model_copy(
            update={"llm_calls": llm_calls, "cost_usd": round(u.cost_usd, 6),
                    "latency_s": round(u.latency_s, 3)}
        )  # fmt: skip

    async def ask(self, agent: Agent[Context, Answer], ctx: Context) -> tuple[Answer, AgentCall]:
        with timing.phase("agents"):  # prompts, parsing, validation (the LLM's wait apart)
            return await self._ask(agent, ctx)

    async def _ask(self, agent: Agent[Context, Answer],
                   ctx: Context) -> tuple[Answer, AgentCall]:  # fmt: skip
        request = AgentRequest(agent, agent.messages(ctx), agent.schema(ctx), ctx, self.seed)
        record = AgentCall(
            role=agent.role, iteration=ctx.iteration, messages=list(request.messages)
        )
        messages = list(request.messages)
        last_error = ""
        last_data: Any = None
        usage = self._usage
        for _ in range(MAX_REASKS + 1):
            usage.agent_calls += 1
            try:
                with timing.phase("llm" if self.backend.is_llm else "agents"):
                    result = await self.backend.complete(
                        AgentRequest(agent, messages, request.schema, ctx, self.seed)
                    )
            except FATAL_ERRORS:
                usage.errors += 1
                raise
            except LLMError as exc:
                usage.errors += 1
                usage.retries += exc.retries
                record.retries += exc.retries
                self._consecutive_failures += 1
                last_error = f"request failed: {exc}"
                record.faults.append(last_error)
                record.attempts.append(attempt_entry(messages, error=last_error))
                if self._consecutive_failures >= MAX_CONSECUTIVE_FAILURES:
                    self.on_record(record)
                    raise
                continue
            self._consecutive_failures = 0
            self._account(record, result)
            try:
                last_data = extract_json(result.text)
                answer = agent.validate(last_data, ctx)
            except AnswerError as exc:
                last_error = str(exc)
                usage.repairs += 1
                record.repairs.append(last_error)
                record.attempts.append(attempt_entry(messages, result, last_error))
                messages = [
                    *messages,
                    {"role": "assistant", "content": result.raw_text},
                    {
                        "role": "user",
                        "content": f"Your answer was rejected: {last_error}. Respond again "
                        "with only the JSON object in the required format.",
                    },
                ]
                continue
            record.attempts.append(attempt_entry(messages, result))
            record.parsed = _as_data(answer)
            self.on_record(record)
            return answer, record
        answer = agent.fallback(ctx, last_error, last_data)
        if record.attempts and record.attempts[-1].raw_text is None:
            usage.repairs += 1  # the last try failed as a request: the fallback is the repair
        record.fallback = f"fallback after: {last_error}"
        record.parsed = _as_data(answer)
        self.on_record(record)
        return answer, record

    def _account(self, record: AgentCall, result: ChatResult) -> None:
        record.prompt_tokens += result.usage.prompt_tokens
        record.completion_tokens += result.usage.completion_tokens
        record.latency_s += result.latency_s
        record.retries += result.retries
        record.cost_usd += result.cost_usd
        record.faults += result.faults
        usage = self._usage
        usage.prompt_tokens += result.usage.prompt_tokens
        usage.completion_tokens += result.usage.completion_tokens
        usage.cost_usd += result.cost_usd
        usage.retries += result.retries
        usage.latency_s += result.latency_s


def request_sha(messages: list[dict]) -> str:
    """Hash of a request's messages: replay matches recorded answers by it."""
    return hashlib.sha256(json.dumps(messages, sort_keys=True).encode()).hexdigest()[:16]


def attempt_entry(
    messages: list[dict], result: ChatResult | None = None, error: str | None = None
) -> CallAttempt:
    """One try of an agent call as logged (enough to replay it)."""
    if result is None:
        return CallAttempt(request_sha=request_sha(messages), error=error)
    return CallAttempt(
        request_sha=request_sha(messages),
        error=error,
        raw_text=result.raw_text,
        reasoning=result.reasoning,
        prompt_tokens=result.usage.prompt_tokens,
        completion_tokens=result.usage.completion_tokens,
        cost_usd=result.cost_usd,
        retries=result.retries,
        faults=list(result.faults),
        latency_s=result.latency_s,
    )


class ReplayError(AcjaxError):
    """A request has no recorded answer (names the run, role and iteration)."""


class ReplayBackend(AgentBackend):
    """Answers every request from a recorded run, in order per role, checked by the
    request's hash; with ``fallback`` (resume) it hands over to that backend once the
    recording is used up or stops matching."""

    def __init__(
        self,
        calls: list[AgentCall],
        *,
        source: str,
        name: str,
        is_llm: bool,
        fallback: AgentBackend | None = None,
    ) -> None:
        self.name = name
        self.is_llm = is_llm
        self.source = source
        self.fallback = fallback
        self.replayed = 0
        self._queues: dict[str, list[CallAttempt]] = {}
        for call in calls:
            self._queues.setdefault(call.role, []).extend(call.attempts)
        self._live = False

    async def complete(self, request: AgentRequest) -> ChatResult:
        queue = self._queues.get(request.role, [])
        sha = request_sha(request.messages)
        if not self._live and queue and queue[0].request_sha == sha:
            entry = queue.pop(0)
            self.replayed += 1
            if entry.raw_text is None:
                raise APIConnectionError(entry.error or "recorded failure", model=self.name)
            text, thoughts = strip_think(entry.raw_text)
            return ChatResult(
                text,
                entry.reasoning or thoughts,
                entry.raw_text,
                Usage(prompt_tokens=entry.prompt_tokens, completion_tokens=entry.completion_tokens),
                entry.latency_s,
                entry.retries,
                entry.cost_usd,
                list(entry.faults),
            )
        if self.fallback is not None:
            self._live = True
            return await self.fallback.complete(request)
        raise ReplayError(
            f"replay of {self.source}: no recorded answer for the {request.role} at iteration "
            f"{request.context.iteration} (the request differs from the recording or the "
            "recording ends here)"
        )

    async def aclose(self) -> None:
        return None  # the fallback belongs to whoever created it


def _as_data(answer: Any) -> Any:
    return answer.model_dump() if hasattr(answer, "model_dump") else answer


def backend_for(
    model: str,
    *,
    models_file: str | None = None,
    transport=None,
    gate=None,
    spec=None,
) -> tuple[AgentBackend, list[str]]:
    """The live backend of ``model`` (``builtin`` or a models-file name) and the secrets its
    logs must never contain; ``gate``: the endpoint limits to share (see
    :class:`~orchestrator.llm.client.EndpointGate`), else the client's own; ``spec``: the
    model's :class:`~orchestrator.ModelSpec` already read (else from the models file)."""
    if model == "builtin":
        return BuiltinBackend(), []
    spec = spec or get_model(model, models_file)
    key = spec.api_key()
    if spec.api_key_env and not key:
        raise ConfigError(f"model {model} needs an API key: set ${spec.api_key_env}")
    client = LLMClient(spec, name=model, transport=transport, gate=gate)
    return LLMBackend(model, client), [key or ""]
