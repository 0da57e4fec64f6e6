"""Model text into validated answers: tolerant JSON extraction, pydantic validation with
messages a model can act on, and the JSON schemas sent with requests. Model output is data
only: it is parsed, never evaluated."""

from __future__ import annotations

import functools
import json
import re
from typing import Any

from pydantic import BaseModel, ValidationError

_FENCE = re.compile(r"```(?:json)?\s*(.*?)```", re.S | re.I)


class AnswerError(ValueError):
    """An answer that is not valid JSON or fails validation (message quoted on re-ask)."""


@functools.lru_cache(maxsize=16)
def _schema_text(model: type[BaseModel]) -> str:
    return json.dumps(model.model_json_schema())


def model_schema(model: type[BaseModel]) -> dict:
    return json.loads(_schema_text(model))  # a fresh copy: callers may not share it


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
