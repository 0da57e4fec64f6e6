"""acjax: automated controller design (AgenticControl) checked by a JAX Monte Carlo simulator.

Importing acjax enables float64 in JAX: the paper's numbers need it.
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)

from acjax._controllers import (  # noqa: E402
    CONTROLLER_KINDS,
    Controller,
    FSFController,
    PIDController,
    make_controller,
)
from acjax._errors import AcjaxError, ConfigError, ScenarioError, SolverError  # noqa: E402
from acjax._metrics import METRIC_NAMES, PROFILES  # noqa: E402
from acjax._montecarlo import (  # noqa: E402
    DEFAULT_SAMPLES,
    MonteCarloResult,
    evaluate,
    json_number,
    summarize,
)
from acjax._scenario import (  # noqa: E402
    SOLVERS,
    Ladder,
    Scenario,
    Targets,
    load_ladder,
    load_scenario_file,
    resolve_scenario,
)
from acjax._simulate import ScenarioArrays, batch_simulator, make_step, trace_count  # noqa: E402

__all__ = [
    "AcjaxError",
    "CONTROLLER_KINDS",
    "ConfigError",
    "Controller",
    "DEFAULT_SAMPLES",
    "FSFController",
    "Ladder",
    "METRIC_NAMES",
    "MonteCarloResult",
    "PIDController",
    "PROFILES",
    "SOLVERS",
    "Scenario",
    "ScenarioArrays",
    "ScenarioError",
    "SolverError",
    "Targets",
    "batch_simulator",
    "evaluate",
    "json_number",
    "load_ladder",
    "load_scenario_file",
    "make_controller",
    "make_step",
    "resolve_scenario",
    "summarize",
    "trace_count",
]
