"""The acjax exception hierarchy: every error the library raises for bad input derives from
:class:`AcjaxError`, whose message names the input and says what to do; a failed invariant of
acjax itself (a bug) is an :class:`InternalError`, which is not an ``AcjaxError``."""

from acjax._errors import (
    AcjaxError,
    ConfigError,
    InternalError,
    ScenarioError,
    SolverError,
)

__all__ = [
    "AcjaxError",
    "ConfigError",
    "InternalError",
    "ScenarioError",
    "SolverError",
]
