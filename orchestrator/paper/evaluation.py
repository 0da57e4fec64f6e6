"""How a ladder run judges proposals: the run's Monte Carlo (its options: samples, seed,
noise-robust profile) as attempts with their scores (with the chance bounds' fractions, and
where the spec bounds them the margins of the loop linearised over the rung's uncertainty
set, each its worst case), and the trajectory summary the MCAP log keeps of a scenario's
best design."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

import orchestrator.timing as timing
from acjax import (
    Controller,
    MonteCarloOptions,
    MonteCarloResult,
    Scenario,
    Spec,
    evaluate,
    make_controller,
)
from acjax.internal import sample_steps
from acjax.problem import MARGIN_METRICS, RobustLoops, uncertainty_loops
from orchestrator.agents.analysis import Attempt, score
from orchestrator.agents.offload import simulate_off_loop

TRAJECTORY_STRIDE = 10  #: keep every 10th step of the best proposal's trajectories


@dataclass
class RunEvaluator:
    """The Monte Carlo every proposal of one run is judged by; counts its evaluations."""

    plant: Any
    options: MonteCarloOptions
    #: the anti-windup law of the families with an integral (acjax.PIDController)
    anti_windup: str = "none"
    #: the controller's sample time [s] (None: every integration step)
    controller_dt: float | None = None
    #: one sample of computation delay
    compute_delay: bool = False
    evaluations: int = field(default=0)
    #: each scenario's linearised loops over its uncertainty set, by the scenario's JSON
    _loops: dict[str, RobustLoops] = field(default_factory=dict, repr=False)

    def loops(self, scenario: Scenario) -> RobustLoops:
        """The plant linearised over ``scenario``'s uncertainty set (built once a rung):
        nominal, the vertices of its box and every parameter vector its Monte Carlo
        samples."""
        key = scenario.model_dump_json()
        if key not in self._loops:
            self._loops[key] = uncertainty_loops(self.plant, scenario, self.options)
        return self._loops[key]

    def loop_spread(self, controller: str, params, scenario: Scenario,
                    spec: Spec | None = None) -> list[dict[str, dict]]:  # fmt: skip
        """Each design's loop metrics over the scenario's uncertainty set (blocking):
        ``{metric: {nominal, worst, p5, at}}``, the worst as ``spec``'s bounds pick it."""
        spreads = self.loops(scenario).spread(controller, np.atleast_2d(params), spec)
        n = len(np.atleast_2d(params))
        return [{name: s.of(i) for name, s in spreads.items()} for i in range(n)]

    def sample_time(self, scenario: Scenario) -> float:
        """The law's sample time in ``scenario``: whole integration steps, the very number
        the simulator's law runs with (so the exported law computes the same numbers)."""
        dt = scenario.dt or self.plant.dt
        return dt * sample_steps(self.controller_dt, dt) if self.controller_dt else dt

    def law(self, controller: str, scenario: Scenario) -> Controller:
        """The law the run judges ``controller``'s proposals with in ``scenario``."""
        every = sample_steps(self.controller_dt, scenario.dt or self.plant.dt)
        return make_controller(controller, self.plant, anti_windup=self.anti_windup,
                               every=every, compute_delay=self.compute_delay)  # fmt: skip

    def monte_carlo(self, controller: str, params, scenario: Scenario, *,
                    record: bool) -> MonteCarloResult:  # fmt: skip
        """The run's Monte Carlo of ``params`` (blocking)."""
        with timing.phase("monte_carlo"):
            return evaluate(self.plant, self.law(controller, scenario), params, scenario,
                            self.options, record=record, internal=True)  # fmt: skip

    def attempts(self, controller: str, params: list[dict], scenario: Scenario, spec: Spec,
                 *, record: bool = False) -> list[Attempt]:  # fmt: skip
        """Evaluate proposals (blocking); with ``record`` each attempt keeps its trajectory
        summary, so logging the best one later needs no second simulation (in a sweep those
        arrive in a burst as the runs finish and queue on the simulation worker)."""
        result = self.monte_carlo(controller, params, scenario, record=record)
        self.evaluations += len(params)
        spreads = None
        if any(m in spec.metrics() for m in MARGIN_METRICS):  # the spec bounds the margins
            spreads = self.loop_spread(controller, result.params, scenario, spec)
        # the chance bounds' fractions, and the samples inside every per-sample bound at once
        fractions = spec.fractions(result.per_sample, result.per_sample["stable"] > 0.5)
        out = []
        for i in range(result.population):
            means, sf = result.means(i), result.stable_fraction(i)
            means |= {name: float(v[i]) for name, v in fractions.items()}
            if spreads is not None:  # a bound on a loop metric holds for its worst case
                means |= {name: s["worst"] for name, s in spreads[i].items()}
            attempt = Attempt(0, result.params_dict(i), means, sf, score(means, sf, spec))
            if spreads is not None:
                attempt.loop_metrics = spreads[i]
            if record:
                attempt.trajectory = self.trajectory_summary(result, i)
            out.append(attempt)
        return out

    async def attempt(self, scenario: Scenario, spec: Spec, controller: str,
                      params: dict[str, float]) -> Attempt:  # fmt: skip
        """One proposal's Monte Carlo on a simulation worker, its trajectory kept."""
        found = await simulate_off_loop(
            self.attempts, controller, [params], scenario, spec, record=True
        )
        return found[0]

    async def recorded(self, controller: str, params, scenario: Scenario) -> MonteCarloResult:
        """The Monte Carlo of one design with its trajectories, on a simulation worker."""
        return await simulate_off_loop(self.monte_carlo, controller, params, scenario,
                                       record=True)  # fmt: skip

    async def trajectory(self, controller: str, scenario: Scenario, best: Attempt) -> dict:
        """``best``'s trajectory summary (simulated again if it kept none: a resumed run's)."""
        if best.trajectory is not None:
            return best.trajectory
        result = await self.recorded(controller, best.params, scenario)
        return self.trajectory_summary(result, 0)

    def trajectory_summary(self, result: MonteCarloResult, index: int) -> dict:
        """The mean and 5-95 % band of output and command over the samples, every
        ``TRAJECTORY_STRIDE``-th step."""
        assert result.y is not None and result.u is not None
        y = result.y[index][:, ::TRAJECTORY_STRIDE]
        u = result.u[index][:, ::TRAJECTORY_STRIDE]
        y_p05, y_p95 = np.percentile(y, (5, 95), axis=0)
        u_p05, u_p95 = np.percentile(u, (5, 95), axis=0)
        return {
            "dt": result.dt * TRAJECTORY_STRIDE,
            "output": self.plant.output_name,
            "y_mean": y.mean(0).tolist(),
            "y_p05": y_p05.tolist(),
            "y_p95": y_p95.tolist(),
            "u_mean": u.mean(0).tolist(),
            "u_p05": u_p05.tolist(),
            "u_p95": u_p95.tolist(),
        }
