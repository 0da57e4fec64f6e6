"""A scripted OpenAI-compatible chat-completions server on 127.0.0.1, for tests and
benchmarks that need a real endpoint without a model (faults, latency, scripted answers).

By default it answers every agent role with a valid JSON answer derived from the prompt
(parameters spread over the ranges it is given). ``faults`` maps a request number (1-based)
to a fault: ``429``, ``500``, ``401``, ``400``, ``stall``, ``drop``, ``text``, ``missing``,
``out_of_range``, ``nan``; ``answers`` maps a role to the answer it always gives;
``respond(role, body, answer)`` replaces any answer with what it returns (a dict, sent as
JSON, or the reply's raw text: a generator of what real models send). Every
request body and header is recorded, with its arrival time, and so is the peak number of
requests in flight at once. ``certificate=PEM`` serves https with that certificate and the
key beside it (``.key``); a client trusts a self-signed one with ``SSL_CERT_FILE=PEM``.
"""

from __future__ import annotations

import json
import re
import socket
import ssl
import sys
import threading
import time
from collections.abc import Callable
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path


def _role(messages: list[dict]) -> str:
    system = messages[0]["content"]
    for role in ("ACTOR", "CRITIC", "TERMINATOR", "SELECTOR", "SCENARIST"):
        if f"You are the {role}" in system:
            return role.lower()
    return "juror"


def _iteration(text: str) -> int:
    m = re.search(r"iteration (\d+) (?:of|out of) (\d+)", text)
    return int(m.group(1)) if m else 1


def _ranges(body: dict, text: str) -> dict[str, tuple[float, float]]:
    fmt = body.get("response_format") or {}
    schema = (fmt.get("json_schema") or {}).get("schema") or fmt.get("schema")
    if schema:
        props = schema.get("properties", {})
        return {k: (v["minimum"], v["maximum"]) for k, v in props.items() if "minimum" in v}
    pairs = re.findall(r"- (\w+): \[([-\d.e]+), ([-\d.e]+)\]", text.split("ALL PARAMETERS")[0])
    return {k: (float(lo), float(hi)) for k, lo, hi in pairs}


def default_answer(body: dict) -> dict:
    messages = body["messages"]
    role = _role(messages)
    # the prompt: the first user message (after the system message, or opening with its
    # text where the model has no system role)
    text = next(m["content"] for m in messages if m["role"] == "user")
    it = _iteration(text)
    if role == "actor":
        ranges = _ranges(body, text)
        frac = ((it * 0.37) % 1.0) * 0.8 + 0.1
        out = {k: lo + frac * (hi - lo) for k, (lo, hi) in ranges.items()}
        return out | {"reasoning": f"scripted proposal {it}"}
    if role == "critic":
        return {
            "strategy": "EXPLORE" if it <= 1 else "EXPLOIT",
            "result_analysis": "scripted",
            "suggested_improvements": ["scripted suggestion"],
        }
    if role == "terminator":
        return {"decision": "CONTINUE", "reasoning": "scripted", "recommendations": ""}
    if role == "selector":
        kind = re.search(r"AVAILABLE CONTROLLER TYPES:\n- (\w+):", text).group(1)
        return {"controller_type": kind, "parameters": {}, "reasoning": "scripted"}
    if role == "scenarist":
        return {
            "id": "S",
            "randomness_level": 0.0,
            "param_uncertainty": 0.0,
            "initial_condition_range": [1.0, 1.0],
            "disturbance_level": 0.0,
            "reasoning": "x",
        }
    return {"decision": "EXPLORE_FURTHER", "new_range": None, "reasoning": "scripted"}


class _Server(ThreadingHTTPServer):
    # socketserver's default listen backlog is 5: a burst of new connections (a sweep's
    # runs starting together) overflows it and the dropped SYNs are retried after 1 s
    request_queue_size = 256

    def handle_error(self, request, client_address) -> None:
        # a client that went away (killed, timed out) is a scenario the tests stage
        if not isinstance(sys.exc_info()[1], ConnectionError):
            super().handle_error(request, client_address)


class _Handler(BaseHTTPRequestHandler):
    """One request to ``server.endpoint``: recorded, then faulted or answered."""

    protocol_version = "HTTP/1.1"
    # like production servers: without TCP_NODELAY the body, written after the headers,
    # waits for the client's delayed ACK (40 ms per response on Linux)
    disable_nagle_algorithm = True

    def log_message(self, *args):  # quiet
        pass

    def do_POST(self):  # noqa: N802
        endpoint = self.server.endpoint
        with endpoint._lock:
            endpoint.in_flight += 1
            endpoint.peak_in_flight = max(endpoint.peak_in_flight, endpoint.in_flight)
        try:
            self._answer(endpoint)
        finally:
            with endpoint._lock:
                endpoint.in_flight -= 1

    def _send(self, code: int, payload: bytes, headers: dict[str, str] | None = None) -> None:
        self.send_response(code)
        for key, value in (headers or {}).items():
            self.send_header(key, value)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(payload)))
        self.end_headers()
        self.wfile.write(payload)

    def _answer(self, endpoint: ScriptedEndpoint) -> None:
        body = json.loads(self.rfile.read(int(self.headers.get("Content-Length", 0))))
        with endpoint._lock:
            endpoint.requests.append(body)
            endpoint.arrivals.append(time.monotonic())
            endpoint.headers.append(dict(self.headers))
            n = len(endpoint.requests)
        fault = endpoint.faults.get(n)
        if endpoint.latency_s:
            time.sleep(endpoint.latency_s)
        if fault == "drop":
            self.connection.shutdown(socket.SHUT_RDWR)
            self.connection.close()
            return
        if fault == "stall":
            time.sleep(endpoint.stall_s)
        if fault in ("429", "500", "401", "400"):
            code = int(fault)
            payload = json.dumps({"error": {"message": f"scripted {code}"}}).encode()
            self._send(code, payload, {"Retry-After": "1"} if code == 429 else None)
            return
        choice = {"index": 0, "finish_reason": "stop",
                  "message": {"role": "assistant", "content": endpoint.content(body, fault)}}
        usage = {"prompt_tokens": 100, "completion_tokens": 20, "total_tokens": 120}
        reply = {"id": f"cmpl-{n}", "object": "chat.completion", "model": body.get("model"),
                 "choices": [choice], "usage": usage}  # fmt: skip
        self._send(200, json.dumps(reply).encode())


class ScriptedEndpoint:
    """Start with ``with ScriptedEndpoint(faults={...}) as server: server.base_url``."""

    def __init__(
        self,
        faults: dict[int, str] | None = None,
        *,
        stall_s: float = 2.0,
        latency_s: float = 0.0,
        think: bool = False,
        answers: dict[str, dict] | None = None,
        respond: Callable[[str, dict, dict], dict | str] | None = None,
        certificate: Path | None = None,
    ) -> None:
        self.certificate = certificate
        self.faults = dict(faults or {})
        self.answers = dict(answers or {})  #: role -> the answer it always gives
        self.respond = respond
        self.stall_s = stall_s
        self.latency_s = latency_s
        self.think = think
        self.requests: list[dict] = []
        self.headers: list[dict] = []
        self.arrivals: list[float] = []  #: time.monotonic() at each request's arrival
        self.in_flight = 0
        self.peak_in_flight = 0
        self._lock = threading.Lock()
        self._server = _Server(("127.0.0.1", 0), _Handler)
        self._server.endpoint = self
        if certificate is not None:
            context = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
            context.load_cert_chain(certificate, Path(certificate).with_suffix(".key"))
            self._server.socket = context.wrap_socket(self._server.socket, server_side=True)
        self._server.daemon_threads = True
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)

    def content(self, body: dict, fault: str | None) -> str:
        """The reply's text to the request ``body``: the role's answer, faulted by ``fault``
        (``text``, ``missing``, ``out_of_range``, ``nan``)."""
        answer = default_answer(body)
        role = _role(body["messages"])
        answer = self.answers.get(role, answer)
        if self.respond is not None:
            answer = self.respond(role, body, answer)
        if isinstance(answer, str):
            content = answer
        elif fault == "text":
            content = "I think the gain should be a bit higher, maybe twenty."
        elif fault == "missing":
            content = json.dumps({"reasoning": "forgot the keys"})
        elif fault == "out_of_range":
            content = json.dumps({k: (1e4 if k != "reasoning" else v) for k, v in answer.items()})
        elif fault == "nan":
            fields = (f'"{k}": NaN' if k != "reasoning" else f'"{k}": "nan"' for k in answer)
            content = "{" + ", ".join(fields) + "}"
        else:
            content = json.dumps(answer)
        if self.think:
            content = "<think>private chain of thought</think>\n" + content
        return content

    @property
    def base_url(self) -> str:
        scheme = "https" if self.certificate is not None else "http"
        return f"{scheme}://127.0.0.1:{self._server.server_address[1]}/v1"

    def __enter__(self) -> ScriptedEndpoint:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._server.shutdown()
        self._server.server_close()


def models_file(folder: Path, url: str, name: str, **extra) -> str:
    """A models file in ``folder`` whose model ``name`` is the server at ``url`` (no key),
    with ``extra`` fields; its path."""
    fields = {"base_url": url, "model": f"{name}-model", "response_format": "json_schema",
              "timeout_s": 10, **extra}  # fmt: skip
    path = Path(folder) / "models.yaml"
    path.write_text(f"models:\n  {name}:\n" + "".join(f"    {k}: {v}\n" for k, v in fields.items()))
    return str(path)
