"""The acjax exception hierarchy: every error the library raises for bad input derives from
:class:`AcjaxError`, whose message names the input and says what to do."""

from acjax._errors import AcjaxError, ConfigError, ScenarioError, SolverError, validation_text

__all__ = ["AcjaxError", "ConfigError", "ScenarioError", "SolverError", "validation_text"]
