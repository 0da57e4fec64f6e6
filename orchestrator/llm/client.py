"""Async client for OpenAI-compatible chat completions: retries with backoff and jitter,
Retry-After, a per-endpoint concurrency limit and requests-per-minute limit, usage and cost."""

from __future__ import annotations

import abc
import asyncio
import email.utils
import functools
import itertools
import json
import os
import random
import re
import ssl
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import httpx

from orchestrator.llm.errors import (
    APIConnectionError,
    APIStatusError,
    APITimeoutError,
    AuthenticationError,
    BadRequestError,
    LLMError,
    PaymentRequiredError,
    RateLimitError,
    ResponseFormatError,
    ServerError,
)
from orchestrator.llm.models import ModelSpec
from orchestrator.llm.usage import Usage

# ---- retry policy ---------------------------------------------------------------------------
RETRYABLE_STATUS = frozenset({408, 409, 429})  #: plus every 5xx
NEVER_RETRY_STATUS = frozenset({400, 401, 402, 403, 404, 422})
INITIAL_BACKOFF_S = 0.5
BACKOFF_MULTIPLIER = 2.0
MAX_BACKOFF_S = 8.0
JITTER_FRACTION = 0.25  #: backoff is multiplied by U(1 - j, 1 + j)
MAX_RETRY_AFTER_S = 120.0

_THINK = re.compile(r"<think>(.*?)</think>", re.S | re.I)


@dataclass
class ChatResult:
    """One completed chat request (after retries)."""

    text: str
    reasoning: str | None
    raw_text: str
    usage: Usage
    latency_s: float
    retries: int
    cost_usd: float
    faults: list[str] = field(default_factory=list)


def strip_think(text: str) -> tuple[str, str | None]:
    """Split ``<think>...</think>`` blocks (DeepSeek-R1 style) from the answer."""
    thoughts = _THINK.findall(text)
    body = _THINK.sub("", text)
    if "<think>" in body.lower() and "</think>" not in body.lower():  # unterminated block
        body = body[: body.lower().index("<think>")]
    return body.strip(), ("\n".join(t.strip() for t in thoughts) or None)


def parse_retry_after(headers: httpx.Headers, *, now: float | None = None) -> float | None:
    """Seconds to wait from ``retry-after-ms`` or ``Retry-After`` (seconds or HTTP date)."""
    ms = headers.get("retry-after-ms")
    if ms is not None:
        try:
            return max(0.0, float(ms) / 1000.0)
        except ValueError:
            pass
    value = headers.get("retry-after")
    if value is None:
        return None
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    return max(0.0, when.timestamp() - (time.time() if now is None else now))


def backoff_delay(attempt: int, *, initial: float = INITIAL_BACKOFF_S) -> float:
    """Exponential backoff ``initial * 2**attempt`` capped at MAX_BACKOFF_S, with jitter."""
    base = min(initial * BACKOFF_MULTIPLIER**attempt, MAX_BACKOFF_S)
    return base * random.uniform(1.0 - JITTER_FRACTION, 1.0 + JITTER_FRACTION)


class RateLimiter:
    """Spaces request starts at least 60/rpm seconds apart (None: no limit)."""

    def __init__(self, rpm: float | None) -> None:
        self._interval = 60.0 / rpm if rpm else 0.0
        self._next = 0.0
        self._lock = asyncio.Lock()

    async def wait(self) -> None:
        if not self._interval:
            return
        async with self._lock:
            now = time.monotonic()
            delay = self._next - now
            self._next = max(now, self._next) + self._interval
        if delay > 0:
            await asyncio.sleep(delay)


class EndpointGate(abc.ABC):
    """Who may send the next request to an endpoint: its ``max_concurrency`` permits, its
    ``rpm`` spacing, and a back-off after a 429 that every request waits out. One gate per
    endpoint per process (:class:`PermitGate`), or one for a whole cluster
    (``orchestrator.studies.ray_executor.RayGate``)."""

    @abc.abstractmethod
    async def acquire(self) -> int:
        """Wait for a permit; returns its token."""

    @abc.abstractmethod
    async def release(self, token: int) -> None: ...

    @abc.abstractmethod
    async def back_off(self, seconds: float) -> None:
        """No permit is handed out for ``seconds`` from now (a 429's Retry-After)."""


class PermitGate(EndpointGate):
    """The gate of one process: ``max_concurrency`` permits, request starts spaced 60/rpm
    seconds apart, and a shared back-off. ``lease_s``: a permit held longer is taken back
    (its holder died mid-request: a worker process of a cluster); None: never. ``clock``:
    what leases and back-offs are measured by (a waiter checks it again on every release
    and at least when the next lease or back-off ends)."""

    def __init__(
        self,
        max_concurrency: int,
        rpm: float | None = None,
        *,
        lease_s: float | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.max_concurrency = max_concurrency
        self.lease_s = lease_s
        self._clock = clock  #: the seconds leases and back-offs are measured in
        self._limiter = RateLimiter(rpm)
        self._held: dict[int, float] = {}  #: token -> when it was handed out
        self._tokens = itertools.count(1)
        self._not_before = 0.0
        self._changed = asyncio.Condition()

    def _reclaim(self, now: float) -> None:
        if self.lease_s is not None:
            for token, since in list(self._held.items()):
                if now - since > self.lease_s:
                    del self._held[token]

    async def acquire(self) -> int:
        async with self._changed:
            while True:
                now = self._clock()
                self._reclaim(now)
                if now < self._not_before:
                    wait: float | None = self._not_before - now
                elif len(self._held) < self.max_concurrency:
                    break
                else:  # wait for a release, or for the oldest lease to run out
                    oldest = min(self._held.values())
                    wait = None if self.lease_s is None else oldest + self.lease_s - now
                try:
                    await asyncio.wait_for(self._changed.wait(), wait)
                except TimeoutError:
                    pass
            token = next(self._tokens)
            self._held[token] = self._clock()
        await self._limiter.wait()
        return token

    async def release(self, token: int) -> None:
        async with self._changed:
            self._held.pop(token, None)
            self._changed.notify_all()

    async def back_off(self, seconds: float) -> None:
        async with self._changed:
            self._not_before = max(self._not_before, self._clock() + seconds)
            self._changed.notify_all()

    @property
    def in_use(self) -> int:
        return len(self._held)


def fold_system(messages: list[dict]) -> list[dict]:
    """``messages`` (string contents) for a model without a system role: the system
    messages' text, wherever they stand, opens the first user message (or is one, first,
    where there is none); ``messages`` itself is left unchanged."""
    system = "\n\n".join(m["content"] for m in messages if m["role"] == "system")
    rest = [m for m in messages if m["role"] != "system"]
    if not system:
        return rest
    for i, m in enumerate(rest):
        if m["role"] == "user":
            return [*rest[:i], {**m, "content": f"{system}\n\n{m['content']}"}, *rest[i + 1 :]]
    return [{"role": "user", "content": system}, *rest]


def response_format_payload(spec: ModelSpec, name: str, schema: dict) -> dict | None:
    """Translate "answer with this JSON schema" into what the endpoint understands."""
    if spec.response_format == "json_schema":
        return {"type": "json_schema", "json_schema": {"name": name, "schema": schema}}
    if spec.response_format == "json_object":
        return {"type": "json_object"}
    if spec.response_format == "json_object_schema":  # llama.cpp server
        return {"type": "json_object", "schema": schema}
    return None


def _certificate_failure(exc: BaseException) -> str | None:
    """The reason, where ``exc`` was caused by a server certificate that fails verification."""
    while exc is not None:
        if isinstance(exc, ssl.SSLCertVerificationError):
            return exc.verify_message or "certificate verify failed"
        exc = exc.__cause__ or exc.__context__
    return None


@functools.lru_cache(maxsize=4)
def _ssl_context(cert_file: str | None, cert_dir: str | None) -> ssl.SSLContext:
    """httpx's default context (certifi's CAs, or ``$SSL_CERT_FILE`` / ``$SSL_CERT_DIR``,
    the arguments that key it), made once: loading a CA bundle takes ~50 ms of the event
    loop, which a study paid for each model's client."""
    return httpx.create_ssl_context()


class LLMClient:
    """One endpoint (a :class:`ModelSpec`). Use ``async with`` or call :meth:`aclose`."""

    def __init__(
        self,
        spec: ModelSpec,
        *,
        name: str = "",
        transport: httpx.AsyncBaseTransport | None = None,
        initial_backoff_s: float = INITIAL_BACKOFF_S,
        gate: EndpointGate | None = None,
    ) -> None:
        self.spec = spec
        self.name = name or spec.model
        self._initial_backoff = initial_backoff_s
        #: the endpoint's limits: this client's own, or a gate shared with other clients
        self._gate = gate if gate is not None else PermitGate(spec.max_concurrency, spec.rpm)
        headers = {"Content-Type": "application/json"}
        key = spec.api_key()
        if key:
            headers["Authorization"] = f"Bearer {key}"
        # one connection per request in flight: the gate's permits bound them
        limits = httpx.Limits(
            max_connections=spec.max_concurrency, max_keepalive_connections=spec.max_concurrency
        )
        self._http = httpx.AsyncClient(
            base_url=spec.base_url.rstrip("/") + "/",
            headers=headers,
            timeout=httpx.Timeout(spec.timeout_s),
            limits=limits,
            transport=transport,
            verify=_ssl_context(os.environ.get("SSL_CERT_FILE"), os.environ.get("SSL_CERT_DIR")),
        )

    async def __aenter__(self) -> LLMClient:
        return self

    async def __aexit__(self, *exc) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        await self._http.aclose()

    def _cost(self, usage: Usage) -> float:
        return (
            usage.prompt_tokens * self.spec.price_in_per_mtok
            + usage.completion_tokens * self.spec.price_out_per_mtok
        ) / 1e6

    def payload(
        self, messages: list[dict], schema: dict | None, schema_name: str, seed: int | None = None
    ) -> dict:
        """The request body; ``seed`` is sent when given (one client serves many runs, so the
        seed belongs to the request, not to the client)."""
        body: dict[str, Any] = {
            "model": self.spec.model,
            "messages": messages if self.spec.system_role else fold_system(messages),
            "temperature": self.spec.temperature,
        }
        if self.spec.max_tokens:
            body["max_tokens"] = self.spec.max_tokens
        if seed is not None:
            body["seed"] = seed
        if schema is not None:
            fmt = response_format_payload(self.spec, schema_name, schema)
            if fmt is not None:
                body["response_format"] = fmt
        return body

    async def chat(
        self,
        messages: list[dict],
        *,
        schema: dict | None = None,
        schema_name: str = "answer",
        seed: int | None = None,
    ) -> ChatResult:
        """Send one chat request, retrying what is worth retrying; raises an LLMError.
        ``seed``: the sampling seed of the run this request belongs to."""
        body = self.payload(messages, schema, schema_name, seed)
        faults: list[str] = []
        attempt = 0
        started = time.monotonic()
        while True:
            delay: float | None = None
            token = await self._gate.acquire()
            try:
                response = await self._http.post("chat/completions", json=body)
            except httpx.TimeoutException:
                error: LLMError = APITimeoutError(
                    f"model {self.name}: no answer within {self.spec.timeout_s:g} s",
                    model=self.name,
                )
            except httpx.TransportError as exc:
                untrusted = _certificate_failure(exc)
                if untrusted is not None:  # retrying cannot help
                    raise APIConnectionError(
                        f"model {self.name}: the certificate of {self.spec.base_url} is not "
                        f"trusted ({untrusted}); if the endpoint uses its own CA, set "
                        "$SSL_CERT_FILE to that CA's certificate bundle",
                        model=self.name,
                    ) from None
                error = APIConnectionError(
                    f"model {self.name}: cannot reach {self.spec.base_url} ({type(exc).__name__})",
                    model=self.name,
                )
            else:
                if response.status_code == 200:
                    return self._result(response, started, attempt, faults)
                error, delay = self._status_error(response)
                if response.status_code in NEVER_RETRY_STATUS:
                    error.retries = attempt
                    raise error
                if not (response.status_code in RETRYABLE_STATUS or response.status_code >= 500):
                    error.retries = attempt
                    raise error
            finally:
                await self._gate.release(token)
            faults.append(str(error))
            if attempt >= self.spec.max_retries:
                error.retries = attempt
                raise error
            if delay is None:
                delay = backoff_delay(attempt, initial=self._initial_backoff)
            wait = min(delay, MAX_RETRY_AFTER_S)
            if isinstance(error, RateLimitError):
                await self._gate.back_off(wait)  # every request to the endpoint waits it out
            await asyncio.sleep(wait)
            attempt += 1

    def _status_error(self, response: httpx.Response) -> tuple[APIStatusError, float | None]:
        code = response.status_code
        try:
            detail = response.json().get("error", {})
            detail = detail.get("message", "") if isinstance(detail, dict) else str(detail)
        except (ValueError, AttributeError):
            detail = response.text[:200]
        what = f"model {self.name}: HTTP {code}" + (f": {detail}" if detail else "")
        kinds: dict[int, tuple[type[APIStatusError], str]] = {
            401: (AuthenticationError, f"check the key in ${self.spec.api_key_env}"),
            403: (AuthenticationError, f"check the key in ${self.spec.api_key_env}"),
            402: (PaymentRequiredError, "the account has no credit"),
            429: (RateLimitError, "lower max_concurrency or rpm in the models file"),
        }
        cls, hint = kinds.get(code, (None, ""))
        if cls is None:
            if code >= 500:
                cls, hint = ServerError, "the endpoint failed; retry later"
            elif code in (400, 404, 422):
                cls, hint = BadRequestError, "check the model name and response_format"
            else:
                cls, hint = APIStatusError, ""
        message = what + (f" ({hint})" if hint else "")
        return cls(message, status_code=code, model=self.name), parse_retry_after(response.headers)

    def _result(
        self, response: httpx.Response, started: float, retries: int, faults: list[str]
    ) -> ChatResult:
        try:
            data = response.json()
            message = data["choices"][0]["message"]
            raw = message.get("content") or ""
        except (ValueError, KeyError, IndexError, TypeError, AttributeError):
            raise ResponseFormatError(
                f"model {self.name}: HTTP 200 but not a chat completion: {response.text[:200]!r}",
                model=self.name,
                retries=retries,
            ) from None
        text, thoughts = strip_think(raw)
        reasoning = message.get("reasoning_content") or message.get("reasoning") or thoughts
        usage_data = data.get("usage") or {}
        usage = Usage(
            prompt_tokens=int(usage_data.get("prompt_tokens") or 0),
            completion_tokens=int(usage_data.get("completion_tokens") or 0),
        )
        return ChatResult(
            text=text,
            reasoning=reasoning,
            raw_text=raw,
            usage=usage,
            latency_s=time.monotonic() - started,
            retries=retries,
            cost_usd=self._cost(usage),
            faults=faults,
        )


def dumps(obj: Any) -> str:
    return json.dumps(obj, ensure_ascii=False)
