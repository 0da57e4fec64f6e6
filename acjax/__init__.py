"""acjax: automated controller design (AgenticControl) checked by a JAX Monte Carlo simulator.

Importing acjax changes nothing else in the process and imports nothing heavy: each public
name is loaded on first use. Call :func:`acjax.configure` once at start-up for float64 and
one XLA host device per core (the ``acjax`` command does).
"""

from __future__ import annotations

from acjax._lazy import lazy_exports

#: The public submodules, one per area (each with its own ``__all__``)
SUBMODULES = ("baselines", "controleval", "errors", "export", "limits", "linear", "loops",
              "metrics", "problem")  # fmt: skip

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "AcjaxError": "acjax._errors",
        "Bound": "acjax._spec",
        "CHANCE_CONFIDENCE": "acjax._spec",
        "CONTROLLER_KINDS": "acjax._controllers",
        "ConfigError": "acjax._errors",
        "Controller": "acjax._controllers",
        "DEFAULT_SAMPLES": "acjax._names",
        "Euler": "acjax._solvers",
        "FSFController": "acjax._controllers",
        "LoopController": "acjax._loopcontrollers",
        "LoopEvaluator": "acjax._linear",
        "METRIC_NAMES": "acjax._names",
        "MetricProfile": "acjax._metrics",
        "Miss": "acjax._spec",
        "MonteCarloOptions": "acjax._montecarlo",
        "MonteCarloResult": "acjax._montecarlo",
        "PIDController": "acjax._controllers",
        "PaperProfile": "acjax._metrics",
        "RK4": "acjax._solvers",
        "SampledController": "acjax._controllers",
        "Scenario": "acjax._scenario",
        "ScenarioArrays": "acjax._simulate",
        "ScenarioError": "acjax._errors",
        "SolverError": "acjax._errors",
        "Spec": "acjax._spec",
        "StandardProfile": "acjax._metrics",
        "Targets": "acjax._scenario",
        "Tsit5": "acjax._solvers",
        "batch_simulator": "acjax._simulate",
        "configure": "acjax._config",
        "evaluate": "acjax._montecarlo",
        "judge": "acjax._linear",
        "load_ladder": "acjax._scenario",
        "load_scenario_file": "acjax._scenario",
        "load_tasks": "acjax._controleval",
        "loop_metrics": "acjax._loops",
        "lqr": "acjax._lqr",
        "make_controller": "acjax._controllers",
        "resolve_plant": "acjax._plants",
        "resolve_scenario": "acjax._scenario",
    },
    submodules=SUBMODULES,
)
