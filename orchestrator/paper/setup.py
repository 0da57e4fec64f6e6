"""What a ladder run designs, fixed before it starts: the plant, its scenario ladder with the
run's spec and scenario choice applied, the controller families and their search ranges, and
the Monte Carlo every proposal is judged by."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

from acjax import (
    CONTROLLER_KINDS,
    METRIC_NAMES,
    ConfigError,
    MonteCarloOptions,
    Scenario,
    Spec,
    load_ladder,
    load_scenario_file,
)
from acjax.internal import has_shipped_ladder, sample_steps
from acjax.problem import MARGIN_METRICS, search_ranges, spec_ladder
from orchestrator.options import RunConfig

#: A scenario without targets: stable in every sample, the paper's three metrics unbounded
NO_TARGETS = functools.reduce(lambda spec, metric: spec.with_upper(metric, math.inf),
                              ("mse", "settling_time", "overshoot"), Spec.from_targets(None))


@dataclass(frozen=True)
class LadderSetup:
    """One run's problem (see the module): built from its options by :meth:`from_config`,
    where a bad plant, ladder or spec is refused before anything is logged."""

    config: RunConfig
    plant: Any
    ladder: tuple[Scenario, ...]
    controllers: tuple[str, ...]
    ranges: dict[str, dict[str, tuple[float, float]]]
    monte_carlo: MonteCarloOptions
    #: why a spec-built ladder left a rung out (a rung that would perturb nothing new)
    notes: tuple[str, ...] = ()

    @classmethod
    def from_config(cls, config: RunConfig) -> LadderSetup:
        """The set-up of ``config`` (blocking: derived ranges linearise the plant)."""
        plant = config.plant_object()
        notes: list[str] = []
        ladder = tuple(build_ladder(config, plant, notes))
        declared = plant.controllers() or CONTROLLER_KINDS  # else every family, derived
        controllers = tuple(c.upper() for c in (config.controllers or declared))
        for rung in ladder:  # the controller's sample time fits every rung's step
            sample_steps(config.controller_dt, rung.dt or plant.dt)
        horizon = ladder[0].horizon  # derived ranges suit the first scenario's horizon
        ranges = {c: search_ranges(plant, c, horizon=horizon) for c in controllers}
        return cls(config, plant, ladder, controllers, ranges, config.monte_carlo(),
                   tuple(notes))

    def limits(self, scenario: Scenario) -> tuple[int, int, Spec]:
        """The scenario's iteration limits and spec (after the run's overrides)."""
        config = self.config
        max_it = config.max_iterations or scenario.max_iterations
        min_it = config.min_iterations
        if min_it is None:
            min_it = min(scenario.min_iterations, max_it)
        spec = scenario.spec() if scenario.targets is not None else NO_TARGETS
        for metric, upper in (config.targets or {}).items():  # the run's overrides
            spec = spec.with_upper(metric, upper)
        return max_it, min_it, spec


def build_ladder(config: RunConfig, plant, notes: list[str] | None = None) -> list[Scenario]:
    """The run's scenarios: its ladder file, the plant's shipped ladder or one built from its
    spec (why it left a rung out appended to ``notes``), each with the run's spec as its
    targets, and only the scenarios it names."""
    known = (*METRIC_NAMES, *MARGIN_METRICS)
    spec = Spec.parse(config.spec, known=known) if config.spec else None
    names = {plant.name, config.public()["plant"]}
    if config.ladder:
        ladder = load_scenario_file(config.ladder, plant=names)
    elif has_shipped_ladder(plant.name):
        ladder = load_ladder(plant.name)
    elif spec is not None:
        ladder = spec_ladder(plant, spec, noise=config.noise, disturbance=config.disturbance,
                             uncertainty=config.uncertainty, step=config.step,
                             notes=notes)  # fmt: skip
    else:
        raise ConfigError(
            f"no scenario ladder is shipped for plant {plant.name!r}: give --ladder "
            "FILE.yaml (one scenario or a ladder) or --spec (e.g. 'mse<=0.1, "
            "settling_time<=2') for a ladder built from the plant"
        )
    if spec is not None:
        ladder = [s.model_copy(update={"targets": spec}) for s in ladder]
    if config.scenarios:
        by_id = {s.id: s for s in ladder}
        unknown = [s for s in config.scenarios if s not in by_id]
        if unknown:
            raise ConfigError(f"unknown scenario {unknown[0]!r}; valid: {', '.join(by_id)}")
        ladder = [by_id[s] for s in config.scenarios]
    return ladder
