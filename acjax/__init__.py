"""acjax: automated controller design (AgenticControl) checked by a JAX Monte Carlo simulator.

Importing acjax enables float64 in JAX: the paper's numbers need it. Imported before JAX, it
also splits the CPU into one XLA host device per core (``ACJAX_HOST_DEVICES``, default the
core count; 1 disables) so that a Monte Carlo call's samples run on every core: XLA runs a
``lax.scan`` on one thread per device.
"""

from __future__ import annotations

import os
import sys


def _host_devices() -> None:
    flags = os.environ.get("XLA_FLAGS", "")
    if "jax" in sys.modules or "xla_force_host_platform_device_count" in flags:
        return
    count = os.environ.get("ACJAX_HOST_DEVICES") or str(os.cpu_count() or 1)
    if count.isdigit() and int(count) > 1:
        os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={count}".strip()


_host_devices()

import jax  # noqa: E402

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
from acjax._simulate import (  # noqa: E402
    BatchSimulator,
    ScenarioArrays,
    batch_simulator,
    clear_draw_cache,
    make_step,
    to_state,
    trace_count,
)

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
    "BatchSimulator",
    "clear_draw_cache",
    "to_state",
    "resolve_scenario",
    "summarize",
    "trace_count",
]
