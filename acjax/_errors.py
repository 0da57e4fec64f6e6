"""The acjax exception hierarchy: every error that blames the user's input derives from
AcjaxError (the CLI prints it in one line, exit 2); a failed invariant of acjax itself is an
InternalError (a bug: the CLI prints its traceback, exit 1)."""

from __future__ import annotations


class AcjaxError(Exception):
    """Base class of every acjax error; its message says what to do."""


class ScenarioError(AcjaxError, ValueError):
    """A scenario file or name is invalid (the message names the file, field and choices)."""


class ConfigError(AcjaxError, ValueError):
    """Bad user input: unknown plant, controller or parameter, or a value out of range."""


class SolverError(AcjaxError, RuntimeError):
    """The ODE solver reported failure inside the compiled simulation."""


class InternalError(RuntimeError):
    """An invariant of acjax itself failed: a bug in acjax, never the user's input (so not
    an :class:`AcjaxError`). Raised where acjax hands its own values to a checked function
    (for example proposals it validated to :func:`acjax.evaluate` with ``internal=True``)."""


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
