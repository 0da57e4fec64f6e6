"""Whatever an endpoint proposes, a run ends with its verdicts: property-based runs of the
whole workflow (``acjax run``, in this process) against a scripted OpenAI-compatible server
on 127.0.0.1 whose answers are drawn from what real models send: gains inside their ranges,
far outside, at 1e6 and beyond, negative, zero and destabilising; Juror ranges widened to
absurd values; answers that miss keys, carry NaN or are no JSON at all. Every shipped plant
runs every family on every rung, and so do a ``tf:`` plant and a module plant on a ladder
built from a spec. Each run must exit 0 (never 2: nothing the endpoint says is the user's
mistake; nor 1: the scripted endpoint answers every request), write a complete, readable
summary and MCAP log, give every scenario of every family tried a verdict, and report only
finite metrics, or times and margins flagged as never reached (+inf, null in JSON).

CI runs two explicit examples a case: half the answers broken and 90 % of the values wild
(the ladder continued), and a milder model whose runs stop at a scenario not met.
``ACJAX_FUZZ_EXAMPLES=N`` adds N examples a case drawn by hypothesis."""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import random
import re

import pytest
from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st

from acjax.cli import main
from orchestrator import read_log
from orchestrator.llm.scripted import ScriptedEndpoint, _ranges, models_file
from orchestrator.log.schema import VERDICTS as verdict_words
from orchestrator.log.schema import RunSummary

#: ACJAX_FUZZ_EXAMPLES=N: N drawn examples a case besides the two explicit ones (CI: none)
FUZZ_EXAMPLES = int(os.environ.get("ACJAX_FUZZ_EXAMPLES", "0"))
#: Every family on every rung: (plant, extra options)
CASES = [
    ("dc_motor", []),
    ("ball_beam", []),
    ("inverted_pendulum", []),
    ("double_pendulum", []),
    ("tf:[2]/[1,3,2]", ["--spec", "settling_time<=3, overshoot<=5, phase_margin>=50"]),
    ("tf:[1]/[1,-1]@0.2", ["--spec", "settling_time<=2, overshoot<=20"]),
    ("plants.examples.hanging:HANGING", ["--spec", "settling_time<=2, overshoot<=10, mse<=0.2"]),
]
VERDICTS = set(verdict_words)
#: Metrics that may be +inf, flagged so (null in JSON): a time that never comes (never
#: settled, never rose), a margin of a loop that never crosses over, a bandwidth that never
#: drops
TIMES = {"settling_time", "rise_time", "gain_margin", "phase_margin", "delay_margin",
         "bandwidth"}  # fmt: skip

#: What a proposal's value may be, relative to its range [lo, hi]
VALUE_KINDS = ("inside", "inside", "inside", "far_above", "far_below", "at_1e6", "beyond",
               "negative", "zero", "destabilising", "edge")  # fmt: skip
#: What a whole answer may be (most are the role's JSON, some broken)
ANSWER_KINDS = ("json",) * 6 + ("missing", "nan", "text", "strings", "extra", "empty")


def _value(kind: str, lo: float, hi: float, rng: random.Random) -> float:
    width = hi - lo
    return {
        "inside": lo + rng.random() * width,
        "far_above": hi + 100.0 * width * rng.random(),
        "far_below": lo - 100.0 * width * rng.random(),
        "at_1e6": rng.choice((1e6, -1e6)),
        "beyond": rng.choice((1e9, -1e12, 1e300)),
        "negative": -(lo + rng.random() * width) - 1.0,
        "zero": 0.0,
        "destabilising": -hi,
        "edge": rng.choice((lo, hi)),
    }[kind]


def _names_of(body: dict, key: str) -> list[str]:
    """The parameter names the Juror's schema lists under ``key``."""
    schema = ((body.get("response_format") or {}).get("json_schema") or {}).get("schema") or {}
    prop = schema.get("properties", {}).get(key, {})
    for option in prop.get("anyOf", [prop]):
        if option.get("type") == "object":
            return list(option.get("properties", {}))
    return []


class Model:
    """A scripted model's answers, drawn from ``rng`` with the weights of one example."""

    def __init__(self, seed: int, broken: float, wild: float) -> None:
        self.rng = random.Random(seed)
        self.broken, self.wild = broken, wild

    def kind(self) -> str:
        if self.rng.random() < self.broken:
            return self.rng.choice(ANSWER_KINDS[6:])
        return "json"

    def actor(self, body: dict) -> dict:
        ranges = _ranges(body, body["messages"][1]["content"])
        out = {}
        for name, (lo, hi) in ranges.items():
            kind = self.rng.choice(VALUE_KINDS) if self.rng.random() < self.wild else "inside"
            out[name] = _value(kind, lo, hi, self.rng)
        return out | {"reasoning": "fuzzed proposal"}

    def juror(self, body: dict) -> dict:
        names = _names_of(body, "new_range")
        decision = self.rng.choice(("RECONSIDER_RANGE", "RECONSIDER_RANGE", "EXPLORE_FURTHER"))
        new_range = {}
        for name in names:
            new_range[name] = self.rng.choice((
                [0.0, 1e300], [-1e9, 1e9], [5.0, 1.0], [1e-12, 2e-12], [-50.0, -1.0],
                [0.0, 10.0 ** self.rng.uniform(-3, 7)], [1e5, 1e7],
            ))  # fmt: skip
        if self.rng.random() < 0.2:
            new_range["unknown_gain"] = [0.0, 1.0]
        return {"decision": decision, "new_range": new_range or None, "reasoning": "fuzzed"}

    def __call__(self, role: str, body: dict, answer: dict) -> dict | str:
        if role == "actor":
            answer = self.actor(body)
        elif role == "juror":
            answer = self.juror(body)
        elif role == "terminator":
            answer = {**answer, "decision": self.rng.choice(
                ("CONTINUE", "CONTINUE", "TERMINATE_SUCCESS", "TERMINATE_REDESIGN"))}
        elif role == "critic":
            answer = {**answer, "strategy": self.rng.choice(("EXPLORE", "EXPLOIT"))}
        elif role == "selector":
            text = body["messages"][1]["content"]
            offered = re.findall(r"^- (\w+):", text.split("AVAILABLE CONTROLLER TYPES:")[-1],
                                 flags=re.M)  # fmt: skip
            answer = {**answer, "controller_type": self.rng.choice([*offered, "LQG", "pid"])}
        return self.broken_answer(answer)

    def broken_answer(self, answer: dict) -> dict | str:
        kind = self.kind()
        keys = [k for k in answer if k != "reasoning"]
        if kind == "missing" and keys:
            return json.dumps({k: v for k, v in answer.items() if k != self.rng.choice(keys)})
        if kind == "nan":
            return "{" + ", ".join(f'"{k}": NaN' for k in keys) + ', "reasoning": "nan"}'
        if kind == "text":
            return "I would raise the gain a little, maybe to twenty."
        if kind == "strings":
            return json.dumps({k: str(v) for k, v in answer.items()})
        if kind == "extra":
            return json.dumps(answer | {"confidence": "high", "units": None})
        if kind == "empty":
            return ""
        return json.dumps(answer, allow_nan=True)


def _flagged_or_finite(name: str, value) -> bool:
    if value is None:  # JSON's null: a time that never comes
        return name in TIMES
    return math.isfinite(value) or (name in TIMES and value == math.inf)


def check_run(code: int, stdout: str, out, on_unreachable: str = "continue") -> dict:
    """A run's whole contract; returns its summary (``--json``'s object)."""
    assert code in (0, 1), f"exit {code}: the run blamed the user for the endpoint's answers"
    assert code == 0, "a scripted endpoint that answers every request ends no run"
    summary = json.loads(stdout)
    messages, complete = read_log(out)
    assert complete, "the MCAP log is not complete"
    logged = [m.data for m in messages if m.topic == "/run/summary"]
    assert len(logged) == 1 and logged[0]["plant"] == summary["plant"]
    RunSummary.model_validate(logged[0])
    verdicts, designs = summary["verdicts"], summary["designs"]
    assert verdicts, "no family was tried"
    rungs = {d["id"] for d in designs}
    for family, by_rung in verdicts.items():  # every rung of every family tried
        if set(by_rung) != rungs:  # only --on-unreachable stop ends a family's ladder early
            assert on_unreachable == "stop", (family, by_rung)
        assert set(by_rung.values()) <= VERDICTS, by_rung
    for design in designs:
        where = (design["id"], design["controller"])
        for name, value in (design["best_metrics"] or {}).items():
            assert _flagged_or_finite(name, value), (*where, name, value)
        limit = design["limit"]
        if limit is not None:
            assert "not_computed" not in limit, limit.get("traceback") or limit
            for name, value in limit["metrics"].items():
                assert _flagged_or_finite(name, value), (*where, "limit", name, value)
        for name, value in ((design["reference"] or {}).get("metrics") or {}).items():
            assert _flagged_or_finite(name, value), (*where, "LQR", name, value)
    return summary


def fuzzed_run(tmp_path, plant: str, extra: list[str], model: Model, *,
               on_unreachable: str) -> dict:  # fmt: skip
    out = tmp_path / "fuzz.mcap"
    out.unlink(missing_ok=True)
    with ScriptedEndpoint(respond=model) as server:
        models = models_file(tmp_path, server.base_url, "fuzzed", max_retries=1)
        argv = ["run", "--plant", plant, "--controllers", "P,PI,PD,PID,FSF",
                "--models-file", models, "--model", "fuzzed",
                "--max-iterations", "3", "--min-iterations", "1", "--max-reconsiderations",
                "2", "--samples", "4", "--on-unreachable", on_unreachable, "--out", str(out),
                "--json", "--quiet", *extra]  # fmt: skip
        stdout = io.StringIO()
        with contextlib.redirect_stdout(stdout):
            code = main(argv)
    return check_run(code, stdout.getvalue(), out, on_unreachable)


@pytest.mark.parametrize(("plant", "extra"), CASES, ids=[c[0] for c in CASES])
@settings(
    max_examples=FUZZ_EXAMPLES or 1, deadline=None, database=None,
    phases=(Phase.explicit, Phase.generate) if FUZZ_EXAMPLES else (Phase.explicit,),
    suppress_health_check=list(HealthCheck),
)  # fmt: skip
@example(seed=7, broken=0.5, wild=0.9, on_unreachable="continue")
@example(seed=11, broken=0.15, wild=0.3, on_unreachable="stop")
@given(
    seed=st.integers(0, 2**32 - 1),
    broken=st.sampled_from((0.0, 0.15, 0.5)),
    wild=st.sampled_from((0.0, 0.3, 0.9)),
    on_unreachable=st.sampled_from(("continue", "stop")),
)
def test_every_run_ends_with_its_verdicts(tmp_path, plant, extra, seed, broken, wild,
                                          on_unreachable):  # fmt: skip
    fuzzed_run(tmp_path, plant, extra, Model(seed, broken, wild), on_unreachable=on_unreachable)
