"""acjax: automated controller design (AgenticControl) checked by a JAX Monte Carlo simulator.

Importing acjax changes nothing else in the process and imports nothing heavy: each public
name is loaded on first use. Call :func:`acjax.configure` once at start-up for float64 and
one XLA host device per core (the ``acjax`` command does).
"""

from __future__ import annotations

from acjax._lazy import lazy_exports

#: The public submodules, one per area (each with its own ``__all__``)
SUBMODULES = ("baselines", "commandline", "controleval", "errors", "export", "io", "lazy",
              "limits", "loops", "metrics", "problem", "text")  # fmt: skip

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "AcjaxError": "acjax._errors",
        "BatchSimulator": "acjax._simulate",
        "Bound": "acjax._spec",
        "CONTROLLER_KINDS": "acjax._controllers",
        "ConfigError": "acjax._errors",
        "ControlEvalTask": "acjax._controleval:Task",
        "Controller": "acjax._controllers",
        "DEFAULT_SAMPLES": "acjax._names",
        "Euler": "acjax._solvers",
        "FSFController": "acjax._controllers",
        "Ladder": "acjax._scenario",
        "LoopController": "acjax._loopcontrollers",
        "LoopEvaluator": "acjax._controleval",
        "METRIC_NAMES": "acjax._names",
        "MetricProfile": "acjax._metrics",
        "Miss": "acjax._spec",
        "MonteCarloResult": "acjax._montecarlo",
        "PIDController": "acjax._controllers",
        "PaperProfile": "acjax._metrics",
        "RK4": "acjax._solvers",
        "Scenario": "acjax._scenario",
        "ScenarioArrays": "acjax._simulate",
        "ScenarioError": "acjax._errors",
        "Solver": "acjax._solvers",
        "SolverError": "acjax._errors",
        "Spec": "acjax._spec",
        "StandardProfile": "acjax._metrics",
        "Targets": "acjax._scenario",
        "Tsit5": "acjax._solvers",
        "batch_simulator": "acjax._simulate",
        "configure": "acjax._config",
        "evaluate": "acjax._montecarlo",
        "judge": "acjax._controleval",
        "load_ladder": "acjax._scenario",
        "load_scenario_file": "acjax._scenario",
        "load_tasks": "acjax._controleval",
        "loop_metrics": "acjax._loops",
        "lqr": "acjax._lqr",
        "make_controller": "acjax._controllers",
        "resolve_scenario": "acjax._scenario",
    },
    submodules=SUBMODULES,
)
