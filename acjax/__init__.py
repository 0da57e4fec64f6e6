"""acjax: automated controller design (AgenticControl) checked by a JAX Monte Carlo simulator.

Importing acjax changes nothing else in the process: call :func:`acjax.configure` once at
start-up for float64 and one XLA host device per core (the ``acjax`` command does).
"""

from __future__ import annotations

from acjax._config import configure, require_x64
from acjax._controleval import LoopEvaluator, judge, load_tasks
from acjax._controleval import Task as ControlEvalTask
from acjax._controllers import (
    CONTROLLER_KINDS,
    Controller,
    FSFController,
    PIDController,
    make_controller,
)
from acjax._errors import AcjaxError, ConfigError, ScenarioError, SolverError
from acjax._loopcontrollers import LOOP_CONTROLLERS, LoopController, loop_controller_named
from acjax._loops import loop_metrics, margins
from acjax._metrics import (
    METRIC_NAMES,
    PROFILES,
    MetricProfile,
    PaperProfile,
    StandardProfile,
    profile_named,
)
from acjax._montecarlo import (
    DEFAULT_SAMPLES,
    MonteCarloResult,
    evaluate,
    json_number,
    summarize,
)
from acjax._scenario import (
    Ladder,
    Scenario,
    Targets,
    load_ladder,
    load_scenario_file,
    resolve_scenario,
)
from acjax._simulate import (
    BatchSimulator,
    ScenarioArrays,
    batch_simulator,
    clear_draw_cache,
    trace_count,
)
from acjax._solvers import (
    RK4,
    SOLVERS,
    Euler,
    Solver,
    Tsit5,
    make_step,
    solver_named,
    to_state,
)
from acjax._spec import ALL_SAMPLES_STABLE, Bound, Miss, Spec

__all__ = [
    "LOOP_CONTROLLERS",
    "ControlEvalTask",
    "LoopController",
    "LoopEvaluator",
    "judge",
    "load_tasks",
    "loop_controller_named",
    "loop_metrics",
    "margins",
    "Euler",
    "MetricProfile",
    "PaperProfile",
    "RK4",
    "Solver",
    "StandardProfile",
    "Tsit5",
    "profile_named",
    "solver_named",
    "ALL_SAMPLES_STABLE",
    "Bound",
    "Miss",
    "Spec",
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
    "BatchSimulator",
    "clear_draw_cache",
    "configure",
    "require_x64",
    "to_state",
    "resolve_scenario",
    "summarize",
    "trace_count",
]
