"""``acjax design``: one linear loop of the user's plant and spec, designed as a ControlEval
task is (the same agents and families, batched loop metrics, the judge and the tightening
rule); its MCAP is what ``acjax plot`` and ``acjax export`` read."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from acjax import Miss, Spec
from acjax.errors import ConfigError
from acjax.internal import fmt
from acjax.linear import SpecTask, plant_task
from orchestrator.agents.offload import simulate_off_loop
from orchestrator.agents.runner import backend_for
from orchestrator.linear.context import METRIC_LABELS, value_text
from orchestrator.linear.outcome import TaskOutcome
from orchestrator.linear.task import (
    DEFAULT_CONTROLLERS,
    DEFAULT_MAX_ITERATIONS,
    DEFAULT_MIN_ITERATIONS,
    TaskOptions,
    family_names,
    run_loop_task,
)

#: The log and the outcome in ``out``
MCAP_NAME, OUTCOME_NAME = "design.mcap", "design.json"
#: The judge's metrics the outcome prints, in this order
OUTCOME_METRICS = ("phase_margin", "gain_margin", "settling_time", "overshoot",
                   "steady_state_error", "max_pole_real")  # fmt: skip


@dataclass(kw_only=True)
class LoopDesignConfig:
    """One loop design: the plant (``tf:`` text, a registered or ``module:PLANT`` name, or a
    :class:`plants.Plant`, linearised), the spec (text or a Spec), the families in order, the
    model and where the MCAP and the outcome are written (``out``, a folder)."""

    plant: object
    spec: str | Spec
    controllers: list[str] = field(default_factory=lambda: list(DEFAULT_CONTROLLERS))
    model: str = "builtin"
    models_file: str | None = None
    max_iterations: int = DEFAULT_MAX_ITERATIONS
    min_iterations: int = DEFAULT_MIN_ITERATIONS
    #: the trial number: the seed rule of a ControlEval trial applies to it
    trial: int = 0
    out: str = "design"

    def __post_init__(self) -> None:
        self.controllers = family_names(self.controllers)
        if self.max_iterations < 1:
            raise ConfigError(f"max_iterations must be at least 1, got {self.max_iterations}")

    def options(self) -> TaskOptions:
        return TaskOptions(controllers=tuple(self.controllers), max_iterations=self.max_iterations,
                           min_iterations=self.min_iterations)  # fmt: skip


async def design_loop(
    config: LoopDesignConfig, task: SpecTask | None = None, *,
    progress: Callable[[str], None] | None = None,
) -> TaskOutcome:  # fmt: skip
    """Design ``config``'s loop (``task``: its :func:`acjax.linear.plant_task`, if
    already built), each attempt's line to ``progress``; writes ``out/design.mcap`` and
    ``out/design.json``."""
    if task is None:  # a module plant is linearised by jax: off the event loop
        task = await simulate_off_loop(plant_task, config.plant, config.spec)
    backend, secrets = backend_for(config.model, models_file=config.models_file)
    out = Path(config.out)
    try:
        outcome = await run_loop_task(task, trial=config.trial, model=config.model,
                                      backend=backend, options=config.options(),
                                      path=out / MCAP_NAME, secrets=secrets,
                                      progress=progress)  # fmt: skip
    finally:
        await backend.aclose()
    (out / OUTCOME_NAME).write_text(json.dumps(outcome.model_dump(mode="json"), indent=2))
    return outcome


def outcome_lines(outcome: TaskOutcome, task: SpecTask) -> list[str]:
    """The verdict, the spec, the judge's metrics and each miss with its amount."""
    judged = {"met": "met (the python-control judge agrees)",
              "rejected": "rejected (the loop metrics met the spec, the judge does not)"}
    n = outcome.iterations
    lines = [
        f"{task.file}: {judged.get(outcome.verdict, outcome.verdict)} with "
        f"{outcome.controller.kind if outcome.controller else 'no design'} after {n} "
        f"iteration{'s' * (n != 1)} ({outcome.llm_calls} LLM calls, "
        f"{outcome.evaluations} batched evaluations, {outcome.wall_s:.1f} s)",
        f"  spec: {task.spec().describe()}",
        "  metrics: " + ", ".join(
            f"{METRIC_LABELS[name][0].lower()} {value_text(name, outcome.metrics.get(name))}"
            for name in OUTCOME_METRICS
        ),
    ]  # fmt: skip
    for miss in map(Miss.model_validate, outcome.misses):
        lines.append(f"  missed: {miss} by {fmt(miss.by, 4, style='g')}")
    if outcome.families:
        lines.append("  families: " + ", ".join(f"{k} {v}" for k, v in outcome.families.items()))
    if outcome.claimed_success and not outcome.success:
        lines.append("  the Terminator declared success; the judge does not find the spec met")
    return lines
