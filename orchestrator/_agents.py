"""Agent backends (an OpenAI-compatible model, or the builtin deterministic agents) and the
runner that asks, validates, re-asks with the validation error quoted, and falls back."""

from __future__ import annotations

import abc
import hashlib
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from acjax import AcjaxError
from orchestrator._analysis import Attempt, best_k, exploration_statistics
from orchestrator._client import ChatResult, LLMClient, Usage, dumps, strip_think
from orchestrator._errors import (
    APIConnectionError,
    AuthenticationError,
    BadRequestError,
    LLMError,
    PaymentRequiredError,
)
from orchestrator._offload import simulate_off_loop
from orchestrator._prompts import PromptContext, recommended_strategy, terminator_analyses
from orchestrator._schemas import AnswerError, extract_json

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
    role: str
    messages: list[dict]
    schema: dict
    context: PromptContext
    extra: dict = field(default_factory=dict)


@dataclass
class CallRecord:
    """Everything about one agent call, as logged to MCAP."""

    role: str
    iteration: int
    messages: list[dict]
    attempts: list[dict] = field(default_factory=list)  # raw text, reasoning, error per try
    parsed: Any = None
    repairs: list[str] = field(default_factory=list)
    fallback: str | None = None
    prompt_tokens: int = 0
    completion_tokens: int = 0
    latency_s: float = 0.0
    retries: int = 0
    cost_usd: float = 0.0
    faults: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return self.__dict__.copy()


class AgentBackend(abc.ABC):
    """Produces the raw text of an answer; the runner parses and validates it."""

    name: str
    is_llm: bool

    @abc.abstractmethod
    async def complete(self, request: AgentRequest) -> ChatResult: ...

    async def aclose(self) -> None:
        return None


class LLMBackend(AgentBackend):
    is_llm = True

    def __init__(self, name: str, client: LLMClient) -> None:
        self.name = name
        self.client = client

    async def complete(self, request: AgentRequest) -> ChatResult:
        return await self.client.chat(
            request.messages, schema=request.schema, schema_name=f"{request.role}_answer"
        )

    async def aclose(self) -> None:
        await self.client.aclose()


# ---- builtin agents ---------------------------------------------------------------------
SCREEN_POPULATION = 24
EXPLOIT_SIGMA_START = 0.15
EXPLOIT_SIGMA_MIN = 0.02


def _to_unit(params: dict[str, float], ranges) -> np.ndarray:
    return np.array([(params[n] - lo) / (hi - lo) for n, (lo, hi) in ranges.items()])


def _from_unit(u: np.ndarray, ranges) -> dict[str, float]:
    return {
        n: float(lo + ui * (hi - lo)) for ui, (n, (lo, hi)) in zip(u, ranges.items(), strict=True)
    }


def builtin_actor(ctx: PromptContext, screen: Callable[[list[dict]], list[Attempt]]) -> dict:
    """Population screening that follows the Critic: EXPLORE samples the whole range,
    EXPLOIT samples around the best attempt with a step that shrinks with the iterations.
    All candidates are judged in one vmapped Monte Carlo call; the best one is proposed."""
    ranges = ctx.ranges
    d = len(ranges)
    rng = np.random.default_rng([ctx.seed, ctx.iteration, ctx.reconsiderations, 17])
    strategy = (ctx.feedback or {}).get("strategy", "EXPLORE")
    in_range = [
        a for a in ctx.history if all(lo <= a.params[n] <= hi for n, (lo, hi) in ranges.items())
    ]
    best = best_k(in_range, 1)[0] if in_range else None
    if strategy == "EXPLOIT" and best is not None:
        progress = ctx.iteration / max(ctx.max_iterations, 1)
        sigma = max(EXPLOIT_SIGMA_MIN, EXPLOIT_SIGMA_START * (1.0 - progress))
        centre = _to_unit(best.params, ranges)
        units = np.clip(centre + sigma * rng.standard_normal((SCREEN_POPULATION - 1, d)), 0, 1)
        units = np.vstack([centre, units])
        how = f"EXPLOIT around iteration {best.iteration} (step {sigma:.3f} of each range)"
    else:
        units = rng.uniform(0, 1, (SCREEN_POPULATION, d))
        units[0] = 0.5
        if best is not None:
            units[1] = _to_unit(best.params, ranges)
        how = "EXPLORE over the full ranges"
    candidates = [_from_unit(u, ranges) for u in units]
    results = screen(candidates)
    pick = min(range(len(results)), key=lambda i: results[i].score)
    chosen = candidates[pick]
    reasoning = (
        f"Builtin actor: {how}; screened {len(candidates)} candidates with the Monte Carlo "
        f"simulator and propose the best (score {results[pick].score:.4f}, MSE "
        f"{results[pick].metrics['mse']:.4f})."
    )
    return {**{k: round(v, 6) for k, v in chosen.items()}, "reasoning": reasoning}


def builtin_critic(ctx: PromptContext) -> dict:
    a = ctx.current
    t = ctx.targets
    strategy = recommended_strategy(ctx)
    misses = []
    if a.metrics["mse"] > t.mse:
        misses.append(f"MSE {a.metrics['mse']:.4f} > {t.mse:g}")
    if a.metrics["settling_time"] > t.settling_time:
        misses.append(f"settling time {a.metrics['settling_time']:.2f}s > {t.settling_time:g}s")
    if a.metrics["overshoot"] > t.overshoot:
        misses.append(f"overshoot {a.metrics['overshoot']:.2f}% > {t.overshoot:g}%")
    stable = (
        "stable in every sample"
        if a.stable
        else f"unstable in {1 - a.stable_fraction:.0%} of samples"
    )
    analysis = f"Iteration {ctx.iteration}: {stable}; " + (
        "all targets met." if not misses else "not met: " + ", ".join(misses) + "."
    )
    if strategy == "EXPLORE":
        suggestions = ["Sample the full permissible ranges, including values near the boundaries."]
    else:
        suggestions = ["Make small adjustments around the best parameters so far."]
    if a.metrics["overshoot"] > t.overshoot:
        suggestions.append("Reduce overshoot: more damping (derivative / velocity gains).")
    return {
        "strategy": strategy,
        "result_analysis": analysis,
        "suggested_improvements": suggestions,
    }


def builtin_terminator(ctx: PromptContext, critic_strategy: str) -> dict:
    """The paper's DECISION CRITERIA, applied literally."""
    a, t = ctx.current, ctx.targets
    improvement, convergence = terminator_analyses(ctx)
    m = a.metrics
    targets_met = (
        m["mse"] <= t.mse
        and m["settling_time"] <= t.settling_time
        and m["overshoot"] <= t.overshoot
    )
    zc_ok = m["zero_crossings"] <= 5
    if ctx.iteration < ctx.min_iterations:
        return {
            "decision": "CONTINUE",
            "reasoning": f"iteration {ctx.iteration} < minimum {ctx.min_iterations}",
            "recommendations": "keep searching",
        }
    if critic_strategy != "EXPLOIT":
        return {
            "decision": "CONTINUE",
            "reasoning": f"critic strategy is {critic_strategy}",
            "recommendations": "keep exploring",
        }
    if targets_met and zc_ok and convergence["converged"] and a.stable:
        return {
            "decision": "TERMINATE_SUCCESS",
            "reasoning": "all targets met, zero crossings <= 5, parameters converged (max change "
            f"{convergence['max_change_percent']:.2f}% <= 5%)",
            "recommendations": "",
        }
    stalled = improvement["mse_change"] < 5.0
    bad = (not targets_met) or (not zc_ok) or convergence["max_change_percent"] > 20.0
    if bad and stalled and len(ctx.history) >= 2:
        return {
            "decision": "TERMINATE_REDESIGN",
            "reasoning": f"targets met: {targets_met}, zero crossings {m['zero_crossings']:.0f}, "
            f"max parameter change {convergence['max_change_percent']:.2f}%, "
            f"MSE improvement {improvement['mse_change']:.2f}% < 5%",
            "recommendations": "reconsider the parameter ranges",
        }
    return {
        "decision": "CONTINUE",
        "reasoning": "exploiting; not yet converged",
        "recommendations": "fine-tune around the best",
    }


def builtin_juror(ctx: PromptContext) -> dict:
    """Shift a range whose best value sits on a boundary; otherwise halve it around the best."""
    stats = exploration_statistics(ctx.history, ctx.ranges)["parameters"]
    best = best_k(ctx.history, 1)[0] if ctx.history else None
    if best is None:
        return {
            "decision": "EXPLORE_FURTHER",
            "new_range": None,
            "reasoning": "no attempts to judge",
        }
    new_range, notes = {}, []
    for name, (lo, hi) in ctx.ranges.items():
        width = hi - lo
        value = best.params[name]
        side = stats.get(name, {}).get("best_at_boundary")
        if side is not None:
            new_lo, new_hi = value - width / 2, value + width / 2
            notes.append(f"{name}: best {value:g} at the {side} boundary, range shifted")
        else:
            new_lo, new_hi = max(lo, value - width / 4), min(hi, value + width / 4)
            notes.append(f"{name}: best {value:g} inside, range halved around it")
        if lo > 0:
            new_lo = max(new_lo, lo * 0.1)  # keep gains that were positive positive
        if new_hi - new_lo < 1e-9:
            new_lo, new_hi = lo, hi
        new_range[name] = [round(new_lo, 6), round(new_hi, 6)]
    return {"decision": "RECONSIDER_RANGE", "new_range": new_range, "reasoning": "; ".join(notes)}


def builtin_selector(ctx: PromptContext) -> dict:
    kind = next(iter(ctx.available_controllers))
    ranges = ctx.available_controllers[kind]
    return {
        "controller_type": kind,
        "parameters": {p: round((lo + hi) / 2, 6) for p, (lo, hi) in ranges.items()},
        "reasoning": "Builtin selector: the next controller of the configured order, "
        "starting at the middle of its ranges.",
    }


def builtin_scenarist(ctx: PromptContext) -> dict:
    rung = dict(ctx.ladder_rung or {})
    rung["reasoning"] = "Builtin scenarist: the plant's shipped scenario ladder."
    return rung


class BuiltinBackend(AgentBackend):
    """Deterministic agents that speak the same JSON as an LLM; no network, no key."""

    is_llm = False
    name = "builtin"

    async def complete(self, request: AgentRequest) -> ChatResult:
        start = time.monotonic()
        ctx = request.context
        role = request.role
        if role == "actor":
            answer = await simulate_off_loop(builtin_actor, ctx, request.extra["screen"])
        elif role == "critic":
            answer = builtin_critic(ctx)
        elif role == "terminator":
            answer = builtin_terminator(ctx, request.extra["critic_strategy"])
        elif role == "juror":
            answer = builtin_juror(ctx)
        elif role == "selector":
            answer = builtin_selector(ctx)
        elif role == "scenarist":
            answer = builtin_scenarist(ctx)
        else:
            raise ValueError(f"unknown role {role!r}")
        text = dumps(answer)
        return ChatResult(text, None, text, Usage(), time.monotonic() - start, 0, 0.0)


class AgentRunner:
    """Ask an agent; validate; re-ask up to MAX_REASKS times quoting the error; fall back.

    ``validate(data)`` turns parsed JSON into the answer or raises AnswerError;
    ``fallback(error, last_data)`` returns the documented default (``last_data`` is the last
    JSON that parsed, or None). Every rejected answer counts as one repair (re-asked, or
    replaced by the fallback), and so does a fallback after failed requests.
    """

    def __init__(self, backend: AgentBackend, on_record: Callable[[CallRecord], None]) -> None:
        self.backend = backend
        self.on_record = on_record
        self.calls = 0
        self.repairs = 0
        self.retries = 0
        self.errors = 0
        self.prompt_tokens = 0
        self.completion_tokens = 0
        self.cost_usd = 0.0
        self._consecutive_failures = 0

    async def ask(
        self,
        request: AgentRequest,
        validate: Callable[[Any], Any],
        fallback: Callable[[str, Any], Any],
    ) -> tuple[Any, CallRecord]:
        record = CallRecord(request.role, request.context.iteration, list(request.messages))
        messages = list(request.messages)
        last_error = ""
        last_data: Any = None
        for _ in range(MAX_REASKS + 1):
            self.calls += 1
            try:
                result = await self.backend.complete(
                    AgentRequest(
                        request.role, messages, request.schema, request.context, request.extra
                    )
                )
            except FATAL_ERRORS:
                self.errors += 1
                raise
            except LLMError as exc:
                self.errors += 1
                self.retries += exc.retries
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
                answer = validate(last_data)
            except AnswerError as exc:
                last_error = str(exc)
                self.repairs += 1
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
        answer = fallback(last_error, last_data)
        if record.attempts and "raw_text" not in record.attempts[-1]:
            self.repairs += 1  # the last try failed as a request: the fallback is the repair
        record.fallback = f"fallback after: {last_error}"
        record.parsed = _as_data(answer)
        self.on_record(record)
        return answer, record

    def _account(self, record: CallRecord, result: ChatResult) -> None:
        record.prompt_tokens += result.usage.prompt_tokens
        record.completion_tokens += result.usage.completion_tokens
        record.latency_s += result.latency_s
        record.retries += result.retries
        record.cost_usd += result.cost_usd
        record.faults += result.faults
        self.prompt_tokens += result.usage.prompt_tokens
        self.completion_tokens += result.usage.completion_tokens
        self.cost_usd += result.cost_usd
        self.retries += result.retries


def request_sha(messages: list[dict]) -> str:
    """Hash of a request's messages: replay matches recorded answers by it."""
    return hashlib.sha256(json.dumps(messages, sort_keys=True).encode()).hexdigest()[:16]


def attempt_entry(
    messages: list[dict], result: ChatResult | None = None, error: str | None = None
) -> dict:
    """One try of an agent call as logged (enough to replay it)."""
    entry: dict[str, Any] = {"request_sha": request_sha(messages), "error": error}
    if result is not None:
        entry |= {
            "raw_text": result.raw_text,
            "reasoning": result.reasoning,
            "prompt_tokens": result.usage.prompt_tokens,
            "completion_tokens": result.usage.completion_tokens,
            "cost_usd": result.cost_usd,
            "retries": result.retries,
            "faults": result.faults,
            "latency_s": result.latency_s,
        }
    return entry


class ReplayError(AcjaxError):
    """A request has no recorded answer (names the run, role and iteration)."""


class ReplayBackend(AgentBackend):
    """Answers every request from a recorded run, in order per role, checked by the
    request's hash; with ``fallback`` (resume) it hands over to that backend once the
    recording is used up or stops matching."""

    def __init__(
        self,
        calls: list[dict],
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
        self._queues: dict[str, list[dict]] = {}
        for call in calls:
            self._queues.setdefault(call["role"], []).extend(call["attempts"])
        self._live = False

    async def complete(self, request: AgentRequest) -> ChatResult:
        queue = self._queues.get(request.role, [])
        sha = request_sha(request.messages)
        if not self._live and queue and queue[0]["request_sha"] == sha:
            entry = queue.pop(0)
            self.replayed += 1
            if entry.get("raw_text") is None:
                raise APIConnectionError(entry["error"] or "recorded failure", model=self.name)
            text, thoughts = strip_think(entry["raw_text"])
            usage = Usage(entry.get("prompt_tokens", 0), entry.get("completion_tokens", 0))
            return ChatResult(
                text,
                entry.get("reasoning") or thoughts,
                entry["raw_text"],
                usage,
                entry.get("latency_s", 0.0),
                entry.get("retries", 0),
                entry.get("cost_usd", 0.0),
                list(entry.get("faults", [])),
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


def clip_params(data: Any, ranges: dict[str, tuple[float, float]]) -> dict[str, float] | None:
    """The Actor's fallback: numeric, finite values clipped into range (None if unusable)."""
    if not isinstance(data, dict):
        return None
    out = {}
    for name, (lo, hi) in ranges.items():
        try:
            value = float(data[name])
        except (KeyError, TypeError, ValueError):
            return None
        if not math.isfinite(value):
            return None
        out[name] = min(max(value, lo), hi)
    return out
