"""The HTTP client against a real scripted server on 127.0.0.1: retries, Retry-After,
timeouts, dropped connections, errors that must not be retried, usage and cost."""

from __future__ import annotations

import asyncio
import copy
import json
from pathlib import Path

import httpx
import pytest

from orchestrator import (
    APIConnectionError,
    AuthenticationError,
    BadRequestError,
    LLMClient,
    ModelSpec,
    ServerError,
)
from orchestrator.llm import ScriptedEndpoint, load_models
from orchestrator.llm.client import (
    MAX_BACKOFF_S,
    backoff_delay,
    fold_system,
    parse_retry_after,
    strip_think,
)

#: a self-signed certificate for localhost and 127.0.0.1 (its key beside it)
CERT = Path(__file__).with_name("certs") / "localhost.pem"

ACTOR_MESSAGES = [
    {"role": "system", "content": "You are the ACTOR in a control system optimization framework."},
    {
        "role": "user",
        "content": "You are currently at iteration 1 of 5.\n- Kp: [1.0000, 2.0000]\nALL PARAMETERS",
    },
]


def spec(url: str, **kw) -> ModelSpec:
    base = {
        "base_url": url,
        "model": "scripted",
        "api_key_env": "ACJAX_TEST_KEY",
        "timeout_s": 1.0,
        "max_retries": 3,
        "price_in_per_mtok": 1.0,
        "price_out_per_mtok": 2.0,
    }
    return ModelSpec(**(base | kw))


async def chat(server: ScriptedEndpoint, **kw):
    async with LLMClient(spec(server.base_url, **kw), initial_backoff_s=0.05) as client:
        return await client.chat(ACTOR_MESSAGES, schema={"type": "object"})


@pytest.fixture(autouse=True)
def _key(monkeypatch):
    monkeypatch.setenv("ACJAX_TEST_KEY", "sk-test-SECRET-123")


def test_success_usage_cost_and_auth_header():
    with ScriptedEndpoint() as server:
        result = asyncio.run(chat(server))
    assert result.retries == 0 and result.usage.prompt_tokens == 100
    assert result.cost_usd == pytest.approx((100 * 1.0 + 20 * 2.0) / 1e6)
    assert server.headers[0]["Authorization"] == "Bearer sk-test-SECRET-123"
    assert server.requests[0]["response_format"]["type"] == "json_schema"


def test_429_honours_retry_after():
    with ScriptedEndpoint(faults={1: "429"}) as server:
        result = asyncio.run(chat(server))
    assert result.retries == 1 and len(server.requests) == 2
    assert server.arrivals[1] - server.arrivals[0] >= 0.95  # Retry-After: 1
    assert "HTTP 429" in result.faults[0]


def test_500_is_retried_with_backoff():
    with ScriptedEndpoint(faults={1: "500", 2: "500"}) as server:
        result = asyncio.run(chat(server))
    assert result.retries == 2 and len(server.requests) == 3


def test_500_every_time_raises_server_error_after_max_retries():
    with ScriptedEndpoint(faults={i: "500" for i in range(1, 10)}) as server:
        with pytest.raises(ServerError, match="model scripted: HTTP 500") as err:
            asyncio.run(chat(server, max_retries=2))
    assert err.value.retries == 2 and len(server.requests) == 3


def test_stall_past_timeout_is_retried():
    with ScriptedEndpoint(faults={1: "stall"}, stall_s=1.5) as server:
        result = asyncio.run(chat(server, timeout_s=0.5))
    assert result.retries == 1 and "no answer within 0.5 s" in result.faults[0]


def test_dropped_connection_is_retried():
    with ScriptedEndpoint(faults={1: "drop"}) as server:
        result = asyncio.run(chat(server))
    assert result.retries == 1 and "cannot reach" in result.faults[0]


@pytest.mark.parametrize(
    ("fault", "error"), [("401", AuthenticationError), ("400", BadRequestError)]
)
def test_client_errors_are_not_retried_and_hide_the_key(fault, error):
    with ScriptedEndpoint(faults={1: fault}) as server:
        with pytest.raises(error) as err:
            asyncio.run(chat(server))
    assert len(server.requests) == 1
    assert "sk-test-SECRET" not in str(err.value)
    if fault == "401":
        assert "$ACJAX_TEST_KEY" in str(err.value)


def test_connection_refused_names_the_endpoint():
    with pytest.raises(APIConnectionError, match="cannot reach http://127.0.0.1:9/v1"):
        asyncio.run(LLMClient(spec("http://127.0.0.1:9/v1", max_retries=0)).chat(ACTOR_MESSAGES))


def test_https_endpoint_trusted_through_ssl_cert_file(monkeypatch):
    # a self-signed endpoint: refused with the default CAs, reached once $SSL_CERT_FILE
    # names its certificate (as for a company's own CA)
    with ScriptedEndpoint(certificate=CERT) as server:
        assert server.base_url.startswith("https://127.0.0.1:")
        monkeypatch.delenv("SSL_CERT_FILE", raising=False)
        monkeypatch.delenv("SSL_CERT_DIR", raising=False)
        with pytest.raises(APIConnectionError, match="certificate of https.* is not trusted "
                           r"\(self.signed certificate\).*SSL_CERT_FILE") as err:  # fmt: skip
            asyncio.run(chat(server))
        assert err.value.retries == 0 and not server.requests  # refused at once
        monkeypatch.setenv("SSL_CERT_FILE", str(CERT))
        result = asyncio.run(chat(server))
    assert result.retries == 0 and len(server.requests) == 1


def test_concurrency_limit_is_respected():
    async def many(server):
        async with LLMClient(spec(server.base_url, max_concurrency=2)) as client:
            await asyncio.gather(*(client.chat(ACTOR_MESSAGES) for _ in range(6)))

    with ScriptedEndpoint(latency_s=0.2) as server:
        asyncio.run(many(server))
    assert len(server.requests) == 6 and server.peak_in_flight == 2


def test_response_format_translation():
    client = LLMClient(spec("http://127.0.0.1:9/v1", response_format="json_object_schema"))
    body = client.payload(ACTOR_MESSAGES, {"type": "object"}, "actor")
    assert body["response_format"] == {"type": "json_object", "schema": {"type": "object"}}
    client = LLMClient(spec("http://127.0.0.1:9/v1", response_format="none"))
    assert "response_format" not in client.payload(ACTOR_MESSAGES, {"type": "object"}, "actor")


def test_a_model_without_a_system_role_gets_the_system_prompt_in_its_user_message():
    body = LLMClient(spec("http://127.0.0.1:9/v1")).payload(ACTOR_MESSAGES, None, "actor")
    assert body["messages"] == ACTOR_MESSAGES
    client = LLMClient(spec("http://127.0.0.1:9/v1", system_role=False))
    system, user = (m["content"] for m in ACTOR_MESSAGES)
    # a re-ask: the first prompt, the answer refused, the request to answer again
    asked = [*ACTOR_MESSAGES, {"role": "assistant", "content": "twenty"},
             {"role": "user", "content": "Answer with JSON only."}]  # fmt: skip
    before = copy.deepcopy(asked)
    assert client.payload(asked, None, "actor")["messages"] == [
        {"role": "user", "content": f"{system}\n\n{user}"}, *asked[2:]]  # fmt: skip
    assert asked == before  # the agent's own messages (and what is logged) are unchanged
    two = [{"role": "system", "content": "A"}, {"role": "user", "content": "B"},
           {"role": "system", "content": "C"}]  # fmt: skip
    assert fold_system(two) == [{"role": "user", "content": "A\n\nC\n\nB"}]
    assert fold_system(two[:1]) == [{"role": "user", "content": "A"}]
    assert load_models()["local-gemma"].system_role is False
    # the scripted endpoint finds the prompt in the folded message and answers the role
    with ScriptedEndpoint() as server:
        result = asyncio.run(chat(server, system_role=False))
    assert [m["role"] for m in server.requests[0]["messages"]] == ["user"]
    assert json.loads(result.text)["reasoning"] == "scripted proposal 1"  # the Actor's, iteration 1


def test_retry_after_parsing_and_backoff_bounds():
    assert parse_retry_after(httpx.Headers({"retry-after-ms": "250"})) == 0.25
    assert parse_retry_after(httpx.Headers({"retry-after": "3"})) == 3.0
    date = "Wed, 21 Oct 2015 07:28:00 GMT"
    assert parse_retry_after(httpx.Headers({"retry-after": date}), now=1445412480 - 10) == 10
    assert parse_retry_after(httpx.Headers({})) is None
    for attempt in range(8):
        d = backoff_delay(attempt)
        base = min(0.5 * 2**attempt, MAX_BACKOFF_S)
        assert 0.75 * base <= d <= 1.25 * base


def test_think_blocks_are_stripped_and_kept():
    text, thoughts = strip_think('<think>step 1</think>\n{"a": 1}')
    assert text == '{"a": 1}' and thoughts == "step 1"
    with ScriptedEndpoint(think=True) as server:
        result = asyncio.run(chat(server))
    assert result.reasoning == "private chain of thought" and result.text.startswith("{")


def test_requests_per_minute_limit_spaces_requests():
    async def three(server):
        async with LLMClient(spec(server.base_url, rpm=120, max_concurrency=8)) as client:
            await asyncio.gather(*(client.chat(ACTOR_MESSAGES) for _ in range(3)))

    with ScriptedEndpoint() as server:
        asyncio.run(three(server))
    gaps = [b - a for a, b in zip(server.arrivals, server.arrivals[1:], strict=False)]
    assert len(server.requests) == 3 and min(gaps) >= 0.45  # 120 rpm: 0.5 s apart


def test_permit_gate_limits_backs_off_and_reclaims_a_dead_holders_lease():
    from orchestrator.llm.client import PermitGate

    now = [0.0]  # the gate's clock, moved by hand: nothing depends on this machine's speed

    async def settle():  # let every waiter run as often as it can
        for _ in range(20):
            await asyncio.sleep(0)

    async def scenario():
        gate = PermitGate(2, lease_s=0.3, clock=lambda: now[0])
        a, b = await gate.acquire(), await gate.acquire()  # at t = 0
        third = asyncio.create_task(gate.acquire())
        await settle()
        assert not third.done() and gate.in_use == 2  # the limit holds
        now[0] = 0.1
        await gate.release(a)
        c = await asyncio.wait_for(third, 30)  # at t = 0.1
        # b's holder "dies": its permit comes back once its lease has run out, not before
        fourth = asyncio.create_task(gate.acquire())
        now[0] = 0.29
        await gate.release(-1)  # no such token: harmless, and every waiter looks again
        await settle()
        assert not fourth.done()
        now[0] = 0.35  # b's lease is over, c's is not
        await gate.release(-1)
        d = await asyncio.wait_for(fourth, 30)
        assert gate.in_use == 2
        await gate.release(c)
        await gate.release(d)
        await gate.release(b)  # released late: harmless
        assert gate.in_use == 0
        await gate.back_off(0.3)  # a 429: nobody starts before t = 0.65
        fifth = asyncio.create_task(gate.acquire())
        now[0] = 0.6
        await gate.release(-1)
        await settle()
        assert not fifth.done()
        now[0] = 0.66
        await gate.release(-1)
        await gate.release(await asyncio.wait_for(fifth, 30))

    asyncio.run(scenario())
