"""An Actor's answer, for every agent family: the parameters' JSON schema and prompt format,
their validation and clipping into the ranges, and the Critic's feedback block."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from orchestrator.agents.answers import CriticAnswer
from orchestrator.agents.schemas import AnswerError

Params = dict[str, float]
Ranges = Mapping[str, tuple[float, float]]


def in_ranges(params: Mapping[str, float], ranges: Ranges) -> bool:
    return all(lo <= params[n] <= hi for n, (lo, hi) in ranges.items())


def clip_params(data: Any, ranges: Ranges) -> Params | None:
    """Numeric, finite values clipped into their ranges (None if unusable)."""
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


def params_schema(ranges: Ranges) -> dict:
    """The JSON schema of an Actor's answer: each parameter a number in its range, and the
    reasoning."""
    props: dict[str, Any] = {
        name: {"type": "number", "minimum": lo, "maximum": hi} for name, (lo, hi) in ranges.items()
    }
    props["reasoning"] = {"type": "string"}
    return {
        "type": "object",
        "properties": props,
        "required": [*ranges, "reasoning"],
        "additionalProperties": False,
    }


def answer_format(ranges: Ranges) -> str:
    """The JSON an Actor's prompt asks for."""
    text = "{\n" + "".join(f'    "{n}": value,\n' for n in ranges)
    return text + '    "reasoning": "Detailed explanation of parameter choices"\n}'


def feedback_text(feedback: CriticAnswer | None) -> str:
    """The Critic's latest answer as the Actor's prompt quotes it."""
    if feedback is None:
        return ""
    suggestions = "\n".join(f"  * {s}" for s in feedback.suggested_improvements)
    return (
        f"LATEST FEEDBACK:\n- Strategy: {feedback.strategy}\n- Analysis: "
        f"{feedback.result_analysis}\n- Suggestions:\n{suggestions}\n"
    )


def check_params(data: Any, ranges: Ranges) -> Params:
    """An Actor's answer ``{"Kp": 12.5, "reasoning": ...}`` -> the parameters, each present,
    numeric, finite and in its range, or :class:`AnswerError` naming every problem."""
    if not isinstance(data, dict):
        raise AnswerError("the answer must be a JSON object")
    problems, out = [], {}
    for name, (lo, hi) in ranges.items():
        if name not in data:
            problems.append(f"missing key {name!r}")
            continue
        value = data[name]
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            problems.append(f"{name} must be a number, got {value!r}")
            continue
        try:
            value = float(value)
        except ValueError:
            problems.append(f"{name} must be a number, got {value!r}")
            continue
        if not math.isfinite(value):
            problems.append(f"{name} must be finite, got {value!r}")
        elif not lo <= value <= hi:
            problems.append(f"{name}={value:g} is outside its range [{lo:g}, {hi:g}]")
        out[name] = value
    if problems:
        raise AnswerError("; ".join(problems))
    return out
