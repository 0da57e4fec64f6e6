"""The acjax exception hierarchy: every error the library raises derives from AcjaxError."""

from __future__ import annotations


class AcjaxError(Exception):
    """Base class of every acjax error; its message says what to do."""


class ScenarioError(AcjaxError, ValueError):
    """A scenario file or name is invalid (the message names the file, field and choices)."""


class ConfigError(AcjaxError, ValueError):
    """Bad user input: unknown plant, controller or parameter, or a value out of range."""


class SolverError(AcjaxError, RuntimeError):
    """The ODE solver reported failure inside the compiled simulation."""


def validation_text(error, word: str = "field") -> str:
    """A pydantic ``ValidationError`` in one line: ``field a.b: message; field c: ...`` (the
    whole input where the location is empty), with the allowed values where known."""
    parts = []
    for item in error.errors():
        loc = ".".join(str(p) for p in item["loc"])
        msg = item["msg"]
        expected = (item.get("ctx") or {}).get("expected")
        if expected:
            msg += f" (allowed: {expected})"
        parts.append(f"{word} {loc}: {msg}" if loc else f"the whole file: {msg}")
    return "; ".join(parts)
