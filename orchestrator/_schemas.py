"""The agents' answers: pydantic models matching the paper's JSON exactly, the JSON schemas
sent with each request (parameter bounds from the current ranges), and tolerant parsing of
model text into JSON. Model output is data only: it is parsed, never evaluated."""

from __future__ import annotations

import functools
import json
import math
import re
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

Finite = Annotated[float, Field(allow_inf_nan=False)]
_FENCE = re.compile(r"```(?:json)?\s*(.*?)```", re.S | re.I)


class AnswerError(ValueError):
    """An answer that is not valid JSON or fails validation (message quoted on re-ask)."""


class CriticAnswer(BaseModel):
    model_config = ConfigDict(extra="ignore")
    strategy: Literal["EXPLORE", "EXPLOIT"]
    result_analysis: str
    suggested_improvements: list[str] = Field(default_factory=list)


class TerminatorAnswer(BaseModel):
    model_config = ConfigDict(extra="ignore")
    decision: Literal["TERMINATE_SUCCESS", "TERMINATE_REDESIGN", "CONTINUE"]
    reasoning: str
    recommendations: str = ""

    @field_validator("recommendations", mode="before")
    @classmethod
    def _join(cls, v: Any) -> Any:
        return "; ".join(map(str, v)) if isinstance(v, list) else v


class JurorAnswer(BaseModel):
    model_config = ConfigDict(extra="ignore")
    decision: Literal["RECONSIDER_RANGE", "EXPLORE_FURTHER"]
    new_range: dict[str, tuple[Finite, Finite]] | None = None
    reasoning: str

    @field_validator("new_range")
    @classmethod
    def _ordered(cls, v):
        for name, (lo, hi) in (v or {}).items():
            if not lo < hi:
                raise ValueError(f"new_range[{name}] must be [min, max] with min < max")
        return v


class SelectorAnswer(BaseModel):
    model_config = ConfigDict(extra="ignore")
    controller_type: Literal["P", "PI", "PD", "PID", "FSF"]
    parameters: dict[str, Finite] = Field(default_factory=dict)
    reasoning: str


class ScenaristAnswer(BaseModel):
    model_config = ConfigDict(extra="ignore")
    id: str
    randomness_level: Annotated[float, Field(ge=0, le=10, allow_inf_nan=False)]
    param_uncertainty: Annotated[float, Field(ge=0, lt=1, allow_inf_nan=False)]
    initial_condition_range: tuple[Finite, Finite]
    disturbance_level: Annotated[float, Field(ge=0, le=1e3, allow_inf_nan=False)]
    reasoning: str = ""


def actor_validate(data: Any, ranges: dict[str, tuple[float, float]]) -> dict[str, float]:
    """``{"Kp": 12.5, "reasoning": ...}`` -> the parameters, each finite and in its range."""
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


def actor_schema(ranges: dict[str, tuple[float, float]]) -> dict:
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


@functools.lru_cache(maxsize=16)
def _schema_text(model: type[BaseModel]) -> str:
    return json.dumps(model.model_json_schema())


def model_schema(model: type[BaseModel]) -> dict:
    return json.loads(_schema_text(model))  # a fresh copy: callers may not share it


def juror_schema(ranges: dict[str, tuple[float, float]]) -> dict:
    pair = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
    return {
        "type": "object",
        "properties": {
            "decision": {"type": "string", "enum": ["RECONSIDER_RANGE", "EXPLORE_FURTHER"]},
            "new_range": {
                "anyOf": [
                    {
                        "type": "object",
                        "properties": {n: pair for n in ranges},
                        "additionalProperties": False,
                    },
                    {"type": "null"},
                ]
            },
            "reasoning": {"type": "string"},
        },
        "required": ["decision", "new_range", "reasoning"],
        "additionalProperties": False,
    }


def _reject_constant(name: str) -> float:
    return float("nan")  # NaN / Infinity literals become NaN; validation rejects them


def extract_json(text: str) -> Any:
    """The JSON value in a model's text: the whole text, a fenced block, or the outermost
    ``{...}``. Raises AnswerError with a message the model can act on."""
    candidates = [text.strip()]
    candidates += [m.strip() for m in _FENCE.findall(text)]
    start, end = text.find("{"), text.rfind("}")
    if 0 <= start < end:
        candidates.append(text[start : end + 1])
    for candidate in candidates:
        if not candidate:
            continue
        try:
            return json.loads(candidate, parse_constant=_reject_constant)
        except ValueError:
            continue
    snippet = text.strip()[:120]
    raise AnswerError(f"the answer is not valid JSON (it starts {snippet!r})")


def validate_model(model: type[BaseModel], data: Any) -> BaseModel:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        parts = []
        for err in exc.errors():
            loc = ".".join(str(p) for p in err["loc"]) or "answer"
            parts.append(f"{loc}: {err['msg']}")
        raise AnswerError("; ".join(parts)) from None
