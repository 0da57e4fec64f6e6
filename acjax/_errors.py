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
