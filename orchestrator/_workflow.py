"""Algorithm 1 of the paper as an explicit async state machine: select a controller, walk the
scenario ladder, run the Actor -> simulate -> Critic -> Terminator loop, ask the Juror on
failure, switch controller after too many range reconsiderations."""

from __future__ import annotations

import asyncio
import enum
import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import acjax
from acjax import AcjaxError, Miss, Scenario, Spec, Targets, evaluate, load_ladder
from orchestrator._analysis import (
    ANALYSIS_WINDOW,
    Attempt,
    best_k,
    improvement_analysis,
    parameter_convergence,
    score,
)
from orchestrator._client import LLMClient
from orchestrator._mcaplog import RunLog, read_log, records
from orchestrator._models import get_model
from orchestrator._offload import simulate_off_loop
from orchestrator._prompts import PromptContext
from orchestrator._records import (
    AgentCall,
    Proposal,
    RunConfigRecord,
    RunSummary,
    Trajectory,
    WorkflowEvent,
)
from orchestrator._runner import (
    BUILTIN_NAME,
    AgentBackend,
    AgentRunner,
    BuiltinBackend,
    LLMBackend,
    ReplayBackend,
)
from orchestrator.agents import (
    Actor,
    Critic,
    Juror,
    Scenarist,
    Selector,
    Terminator,
    rung_fields,
)
from orchestrator.agents.juror import can_help as juror_can_help
from orchestrator.agents.terminator import STALLED_PERCENT
from plants import get_plant

DEFAULT_MAX_RECONSIDERATIONS = 10
TRAJECTORY_STRIDE = 10  #: keep every 10th step of the best proposal's trajectories


class Stage(enum.Enum):
    SELECT_CONTROLLER = "select_controller"
    DESIGN_SCENARIO = "design_scenario"
    OPTIMIZE = "optimize"
    JUDGE = "judge"
    JUROR = "juror"
    DONE = "done"


ON_UNREACHABLE = ("continue", "stop")


@dataclass
class RunConfig:
    plant: str
    model: str = "builtin"
    models_file: str | None = None
    controllers: list[str] | None = None
    scenarios: list[str] | None = None
    max_iterations: int | None = None
    min_iterations: int | None = None
    samples: int = 100
    seed: int = 0
    out: str | None = None
    max_reconsiderations: int = DEFAULT_MAX_RECONSIDERATIONS
    profile: str = "paper"
    scenario_source: str = "ladder"
    targets: dict[str, float] | None = None  #: overrides of mse / settling_time / overshoot
    #: a scenario whose spec the search cannot meet: "continue" the ladder with its best
    #: design, or "stop" (the Juror until max_reconsiderations, then the next controller)
    on_unreachable: str = "continue"

    def public(self) -> dict:
        return dict(self.__dict__)


@dataclass
class ScenarioResult:
    """How one scenario ended for one controller, judged by code (never by an agent's
    claim): ``verdict`` is ``met``, ``unreachable`` (the search converged, or every useful
    range was tried, and the best design misses ``misses``) or ``not converged``."""

    id: str
    controller: str
    best: Attempt | None
    targets_met: bool
    iterations: int
    success: bool  #: the spec is met by the best design
    verdict: str = "not converged"
    declared_success: bool = False  #: the Terminator declared success
    misses: list[Miss] = field(default_factory=list)
    reference: dict | None = None  #: LQR's design under the same Monte Carlo, for comparison

    def to_json(self) -> dict:
        return {
            "id": self.id,
            "controller": self.controller,
            "best_params": self.best.params if self.best else None,
            "best_metrics": self.best.metrics if self.best else None,
            "stable_fraction": self.best.stable_fraction if self.best else None,
            "targets_met": self.targets_met,
            "iterations": self.iterations,
            "success": self.success,
            "verdict": self.verdict,
            "declared_success": self.declared_success,
            "misses": [m.model_dump() for m in self.misses],
            "reference": self.reference,
        }


def metric_line(attempt: Attempt, max_iterations: int, controller: str) -> str:
    """The paper's ``#i/N | Type:P | Kp:... | MSE:... | Ts:...`` line."""
    m = attempt.metrics

    def f(v: float, d: int = 2) -> str:
        return "inf" if not math.isfinite(v) else f"{v:.{d}f}"

    params = " | ".join(f"{k}:{v:.3f}" for k, v in attempt.params.items())
    return (
        f"#{attempt.iteration}/{max_iterations} | Type:{controller} | {params} | "
        f"MSE:{f(m['mse'], 4)} | Ts:{f(m['settling_time'])} | Tr:{f(m['rise_time'])} | "
        f"%OS:{f(m['overshoot'])} | ZC:{m['zero_crossings']:.0f} | "
        f"CZC:{m['control_zero_crossings']:.0f} | CE:{f(m['control_effort'])} | "
        f"e_ss:{f(m['steady_state_error'])} | isStb:{attempt.stable}"
    )


class DesignRun:
    """One run of the workflow for one plant and one agent backend."""

    def __init__(
        self,
        config: RunConfig,
        backend: AgentBackend,
        log: RunLog,
        *,
        progress: Callable[[str], None] | None = None,
    ) -> None:
        self.config = config
        self.plant = get_plant(config.plant)
        self.backend = backend
        self.log = log
        self.progress = progress or (lambda line: None)
        self.runner = AgentRunner(backend, self._log_call)
        self.ladder = self._ladder()
        self.controllers = [c.upper() for c in (config.controllers or self.plant.controllers())]
        for c in self.controllers:
            self.plant.default_ranges(c)  # raises KeyError listing the valid ones
        self.results: list[ScenarioResult] = []  #: the last result of each scenario
        self.designs: list[ScenarioResult] = []  #: every (controller, scenario) result
        self.evaluations = 0
        self._stage: tuple[str | None, str | None] = (None, None)  #: (scenario, controller)
        if config.on_unreachable not in ON_UNREACHABLE:
            raise acjax.ConfigError(
                f"on_unreachable must be one of {', '.join(ON_UNREACHABLE)}, "
                f"got {config.on_unreachable!r}"
            )
        #: every decision is judged with the noise band (see acjax.MetricProfile)
        self.profile = acjax.profile_named(config.profile).noise_robust()
        self._references: dict[str, dict | None] = {}
        self._lqr_gains: dict[str, float] | None = None  # {} where LQR does not apply
        self.selector, self.scenarist = Selector(), Scenarist()
        self.critic, self.terminator, self.juror = Critic(), Terminator(), Juror()

    # ---- helpers -----------------------------------------------------------------------
    def _ladder(self) -> list[Scenario]:
        ladder = load_ladder(self.plant.name)
        if self.config.scenarios:
            by_id = {s.id: s for s in ladder}
            unknown = [s for s in self.config.scenarios if s not in by_id]
            if unknown:
                raise acjax.ConfigError(
                    f"unknown scenario {unknown[0]!r}; valid: {', '.join(by_id)}"
                )
            ladder = [by_id[s] for s in self.config.scenarios]
        return ladder

    def _log_call(self, record: AgentCall) -> None:
        record.scenario, record.controller = self._stage
        self.log.write(record)

    def event(self, kind: str, **data) -> None:
        self.log.write(WorkflowEvent(event=kind, **data))

    def _limits(self, scenario: Scenario) -> tuple[int, int, Spec]:
        """The scenario's iteration limits and spec (after the run's overrides)."""
        max_it = self.config.max_iterations or scenario.max_iterations
        min_it = self.config.min_iterations
        if min_it is None:
            min_it = min(scenario.min_iterations, max_it)
        targets = scenario.targets or Targets(
            mse=math.inf, settling_time=math.inf, overshoot=math.inf
        )
        if self.config.targets:
            targets = targets.model_copy(update=self.config.targets)
        return max_it, min_it, Spec.from_targets(targets)

    def _attempts(self, result, spec: Spec, iteration: int = 0) -> list[Attempt]:
        out = []
        for i in range(result.population):
            means = result.means(i)
            sf = result.stable_fraction(i)
            out.append(Attempt(iteration, result.params_dict(i), means, sf, score(means, sf, spec)))
        return out

    def _evaluate(
        self,
        controller: str,
        params: list[dict],
        scenario: Scenario,
        spec: Spec,
        *,
        record: bool = False,
    ) -> list[Attempt]:
        """Evaluate proposals; with ``record`` each attempt keeps its trajectory summary, so
        logging the best one later needs no second simulation (in a sweep those arrive in a
        burst as the runs finish and queue on the simulation worker)."""
        result = self._monte_carlo(controller, params, scenario, record=record)
        self.evaluations += len(params)
        attempts = self._attempts(result, spec)
        if record:
            for i, attempt in enumerate(attempts):
                attempt.trajectory = self._trajectory_summary(result, i)
        return attempts

    def _monte_carlo(self, controller: str, params, scenario: Scenario, *, record: bool):
        """The run's Monte Carlo of ``params`` (its samples, seed and profile)."""
        return evaluate(
            self.plant,
            controller,
            params,
            scenario,
            samples=self.config.samples,
            seed=self.config.seed,
            profile=self.profile,
            record=record,
        )

    def _trajectory_summary(self, result, index: int) -> dict:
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

    # ---- agents ------------------------------------------------------------------------
    async def select_controller(self, remaining: list[str], spec: Spec, max_it: int) -> str:
        ctx = PromptContext(
            self.plant,
            remaining[0],
            {},
            spec,
            max_iterations=max_it,
            available_controllers={c: self.plant.default_ranges(c) for c in remaining},
            seed=self.config.seed,
        )
        answer, _ = await self.runner.ask(self.selector, ctx)
        return answer.controller_type

    async def design_scenario(
        self, level: int, rung: Scenario, controller: str, ranges
    ) -> Scenario:
        if self.config.scenario_source != "agent":
            return rung
        ctx = PromptContext(
            self.plant,
            controller,
            ranges,
            rung.spec(),
            scenario_level=level,
            n_levels=len(self.ladder),
            ladder_rung=rung_fields(rung),
        )
        answer, _ = await self.runner.ask(self.scenarist, ctx)
        return answer.apply(rung)

    async def optimize(self, ctx: PromptContext, scenario: Scenario) -> tuple[bool, str]:
        """The inner loop; returns (whether the Terminator declared success, how it ended).
        Whether the spec is met is judged afterwards, by code."""
        actor = Actor(
            functools.partial(self._evaluate, ctx.controller, scenario=scenario, spec=ctx.spec)
        )
        for iteration in range(1, ctx.max_iterations + 1):
            ctx.iteration = iteration
            ctx.current = None
            ranges = dict(ctx.ranges)

            params, _ = await self.runner.ask(actor, ctx)
            attempt = (
                await simulate_off_loop(
                    self._evaluate, ctx.controller, [params], scenario, ctx.spec, record=True
                )
            )[0]
            attempt.iteration = iteration
            ctx.history.append(attempt)
            ctx.current = attempt

            critic, _ = await self.runner.ask(self.critic, ctx)
            attempt.strategy = critic.strategy
            ctx.feedback = critic
            line = metric_line(attempt, ctx.max_iterations, ctx.controller)
            self.progress(f"[{scenario.id} {ctx.controller}] {line}")
            self.log.write(
                Proposal(
                    scenario=scenario.id,
                    controller=ctx.controller,
                    iteration=iteration,
                    round=ctx.reconsiderations,
                    params=attempt.params,
                    metrics=attempt.metrics,
                    stable_fraction=attempt.stable_fraction,
                    score=attempt.score,
                    strategy=attempt.strategy,
                    ranges={k: list(v) for k, v in ranges.items()},
                    line=line,
                    samples=self.config.samples,
                )
            )

            decision, _ = await self.runner.ask(self.terminator, ctx)
            verdict = decision.decision
            if verdict != "CONTINUE" and iteration < ctx.min_iterations:
                self.event(
                    "terminator_overridden",
                    scenario=scenario.id,
                    iteration=iteration,
                    decision=verdict,
                    reason="below the minimum iterations",
                )
                verdict = "CONTINUE"
            if verdict in ("TERMINATE_SUCCESS", "TERMINATE_REDESIGN"):
                self.event(
                    "termination",
                    scenario=scenario.id,
                    decision=verdict,
                    iteration=iteration,
                    reasoning=decision.reasoning,
                )
                return verdict == "TERMINATE_SUCCESS", verdict
            if iteration >= ctx.min_iterations and proposals_converged(ctx.history):
                best = best_k(ctx.history, 1)[0]
                if not ctx.spec.met(best.metrics):
                    # the proposals stopped moving and still miss the spec: more iterations
                    # of the same round would propose the same design (the Critic keeps an
                    # unstable search exploring, so the Terminator alone would not stop it)
                    self.event(
                        "termination",
                        scenario=scenario.id,
                        decision="CONVERGED",
                        iteration=iteration,
                        reasoning="the proposals converged and the best design misses the spec",
                    )
                    return False, "CONVERGED"
        self.event(
            "termination",
            scenario=scenario.id,
            decision="MAX_ITERATIONS",
            iteration=ctx.max_iterations,
        )
        return False, "MAX_ITERATIONS"

    async def consult_juror(self, ctx: PromptContext) -> None:
        answer, _ = await self.runner.ask(self.juror, ctx)
        old = dict(ctx.ranges)
        if answer.decision == "RECONSIDER_RANGE" and answer.new_range:
            ctx.ranges = {
                **ctx.ranges,
                **{k: (float(lo), float(hi)) for k, (lo, hi) in answer.new_range.items()},
            }
        self.event(
            "juror_decision",
            decision=answer.decision,
            old_range={k: list(v) for k, v in old.items()},
            new_range={k: list(v) for k, v in ctx.ranges.items()},
            reasoning=answer.reasoning,
            reconsiderations=ctx.reconsiderations + 1,
        )
        self.progress(
            f"juror: {answer.decision} -> "
            + ", ".join(f"{k} [{lo:g}, {hi:g}]" for k, (lo, hi) in ctx.ranges.items())
        )

    async def log_best_trajectory(self, controller: str, scenario: Scenario, best: Attempt) -> None:
        trajectory = best.trajectory
        if trajectory is None:  # e.g. a resumed run's attempt: simulate it again
            result = await simulate_off_loop(
                self._monte_carlo, controller, best.params, scenario, record=True
            )
            trajectory = self._trajectory_summary(result, 0)
        self.log.write(
            Trajectory(
                scenario=scenario.id, controller=controller, params=best.params, **trajectory
            )
        )

    def _lqr_reference(self, scenario: Scenario, spec: Spec) -> dict | None:
        """LQR's design under the same Monte Carlo (a reference for what full-state feedback
        reaches here), or None where LQR does not apply. Blocking: run off the event loop."""
        if self._lqr_gains is None:
            from acjax._lqr import lqr

            try:
                self._lqr_gains = lqr(self.plant).gains
            except AcjaxError:
                self._lqr_gains = {}
        if not self._lqr_gains:
            return None
        means = self._monte_carlo("FSF", self._lqr_gains, scenario, record=False).means()
        return {
            "design": "LQR",
            "params": self._lqr_gains,
            "metrics": means,
            "misses": [m.model_dump() for m in spec.misses(means)],
        }

    async def reference(self, scenario: Scenario, spec: Spec) -> dict | None:
        """:meth:`_lqr_reference`, once per scenario, computed on a simulation worker."""
        if scenario.id not in self._references:
            self._references[scenario.id] = await simulate_off_loop(
                self._lqr_reference, scenario, spec
            )
        return self._references[scenario.id]

    # ---- the state machine -------------------------------------------------------------
    async def run(self) -> dict:
        stage = Stage.SELECT_CONTROLLER
        remaining = list(self.controllers)
        controller = ""
        level = 0
        ctx: PromptContext | None = None
        scenario: Scenario | None = None
        iterations_used = 0
        start: dict[str, float] | None = None  # where the next scenario's search starts
        start_ranges: dict[str, tuple[float, float]] | None = None  # and within which ranges
        tried: list[Attempt] = []  # every attempt at the current scenario, over all rounds
        best_before_round = math.inf  # the best score before the Juror's last move
        ended = ""  # how the last optimisation round ended
        declared = False
        verdicts: list[str] = []  # this controller's, scenario by scenario
        success_all = False
        started = time.monotonic()
        while stage is not Stage.DONE:
            if stage is Stage.SELECT_CONTROLLER:
                if not remaining:
                    stage = Stage.DONE
                    continue
                max_it, _, spec = self._limits(self.ladder[0])
                self._stage = (None, None)
                controller = await self.select_controller(remaining, spec, max_it)
                remaining.remove(controller)
                self.event("controller_selected", controller=controller, remaining=remaining)
                self.progress(
                    f"controller {controller} "
                    f"({self.backend.name if self.backend.is_llm else BUILTIN_NAME})"
                )
                level, start, start_ranges, verdicts = 0, None, None, []
                stage = Stage.DESIGN_SCENARIO
            elif stage is Stage.DESIGN_SCENARIO:
                if level >= len(self.ladder):
                    success_all = all(v == "met" for v in verdicts)
                    stage = Stage.DONE if success_all else Stage.SELECT_CONTROLLER
                    continue
                rung = self.ladder[level]
                # the next scenario continues the design: its start and the ranges it was found in
                ranges = start_ranges or self.plant.default_ranges(controller)
                tried, best_before_round = [], math.inf
                self._stage = (rung.id, controller)
                scenario = await self.design_scenario(level + 1, rung, controller, ranges)
                max_it, min_it, spec = self._limits(scenario)
                ctx = PromptContext(
                    self.plant,
                    controller,
                    ranges,
                    spec,
                    max_iterations=max_it,
                    min_iterations=min_it,
                    samples=self.config.samples,
                    seed=self.config.seed,
                    scenario_level=level + 1,
                    n_levels=len(self.ladder),
                    start=start,
                )
                iterations_used, declared = 0, False
                self.event(
                    "scenario_start",
                    scenario=scenario.model_dump(),
                    controller=controller,
                    level=level + 1,
                )
                self.progress(
                    f"scenario {scenario.id} ({level + 1}/{len(self.ladder)}): "
                    f"{scenario.description}"
                )
                stage = Stage.OPTIMIZE
            elif stage is Stage.OPTIMIZE:
                assert ctx is not None and scenario is not None
                ctx.history = []
                ctx.feedback = None
                declared_now, ended = await self.optimize(ctx, scenario)
                declared = declared or declared_now
                iterations_used += len(ctx.history)
                stage = Stage.JUDGE
            elif stage is Stage.JUDGE:
                assert ctx is not None and scenario is not None
                tried.extend(ctx.history)
                best = best_k(tried, 1)[0] if tried else None
                rounds_left = ctx.reconsiderations < self.config.max_reconsiderations
                converged = search_converged(tried)
                if best is not None and ctx.spec.met(best.metrics):
                    verdict = "met"
                elif (  # a range move that brought no better design is not made again
                    best is not None
                    and rounds_left
                    and (
                        self.config.on_unreachable == "stop"
                        or (juror_can_help(ctx) and best.score < best_before_round)
                    )
                ):
                    best_before_round = best.score
                    stage = Stage.JUROR
                    continue
                elif best is not None and rounds_left and not converged:
                    # the search was still moving: another round from the best design
                    ctx.reconsiderations += 1
                    ctx.start = dict(best.params)
                    self.event(
                        "search_continued",
                        scenario=scenario.id,
                        controller=controller,
                        reconsiderations=ctx.reconsiderations,
                        reason=f"the search had not converged ({ended})",
                    )
                    stage = Stage.OPTIMIZE
                    continue
                else:
                    verdict = "unreachable" if converged else "not converged"
                result = await self._record(
                    scenario, controller, best, iterations_used, verdict, declared, ctx.spec
                )
                if best is not None:
                    await self.log_best_trajectory(controller, scenario, best)
                self.event(
                    "scenario_verdict",
                    scenario=scenario.id,
                    controller=controller,
                    verdict=verdict,
                    declared_success=declared,
                    params=best.params if best else None,
                    misses=[m.model_dump() for m in result.misses],
                    reference=result.reference,
                )
                self.progress(self._verdict_line(result))
                verdicts.append(verdict)
                if verdict == "met" or self.config.on_unreachable == "continue":
                    if best is not None:  # the next scenario starts from this design
                        start, start_ranges = dict(best.params), dict(ctx.ranges)
                    level += 1
                    stage = Stage.DESIGN_SCENARIO
                else:
                    self.event(
                        "controller_switch",
                        controller=controller,
                        scenario=scenario.id,
                        reconsiderations=ctx.reconsiderations,
                        next=remaining[0] if remaining else None,
                    )
                    stage = Stage.SELECT_CONTROLLER
            elif stage is Stage.JUROR:
                assert ctx is not None
                await self.consult_juror(ctx)
                ctx.reconsiderations += 1
                stage = Stage.OPTIMIZE
        summary = self.summary(success_all, time.monotonic() - started)
        self.log.write(RunSummary.model_validate(summary))
        return summary

    def _verdict_line(self, r: ScenarioResult) -> str:
        line = f"scenario {r.id} [{r.controller}]: {r.verdict}"
        if r.misses:
            line += " (" + "; ".join(map(str, r.misses)) + ")"
        if r.reference is not None and r.verdict != "met":
            ref = r.reference
            missed = [m["metric"] for m in ref["misses"]]
            line += f"; LQR here: MSE {ref['metrics']['mse']:.4f}" + (
                f", misses {', '.join(missed)}" if missed else ", meets the spec"
            )
        return line

    async def _record(
        self,
        scenario: Scenario,
        controller: str,
        best: Attempt | None,
        iterations: int,
        verdict: str,
        declared: bool,
        spec: Spec,
    ) -> ScenarioResult:
        misses = spec.misses(best.metrics) if best is not None else []
        met = best is not None and not misses
        reference = None if met else await self.reference(scenario, spec)
        result = ScenarioResult(
            scenario.id, controller, best, met, iterations, met, verdict, declared, misses,
            reference,
        )  # fmt: skip
        self.results = [r for r in self.results if r.id != scenario.id]
        self.results.append(result)
        self.designs.append(result)
        return result

    def summary(self, success: bool, wall_s: float) -> dict:
        return {
            "plant": self.plant.name,
            "model": self.config.model if self.backend.is_llm else f"builtin ({BUILTIN_NAME})",
            "success": success,
            "scenarios": [s.to_json() for s in self.results],
            "verdicts": {
                c: {r.id: r.verdict for r in self.designs if r.controller == c}
                for c in dict.fromkeys(r.controller for r in self.designs)
            },
            **self.runner.usage(),
            "evaluations": self.evaluations,
            "wall_s": round(wall_s, 2),
            "mcap": str(self.log.path),
        }


def proposals_converged(attempts: list[Attempt]) -> bool:
    """Whether the proposals of a full analysis window stopped moving (mean parameter change
    within the Terminator's 5 %)."""
    return len(attempts) >= ANALYSIS_WINDOW and bool(
        parameter_convergence(attempts[-ANALYSIS_WINDOW:])["converged"]
    )


def search_converged(attempts: list[Attempt]) -> bool:
    """Whether a search has converged: over its last full analysis window the parameters
    stopped moving, or the MSE stopped improving (the Terminator's two criteria)."""
    if len(attempts) < ANALYSIS_WINDOW:
        return False
    window = attempts[-ANALYSIS_WINDOW:]
    return proposals_converged(attempts) or bool(
        improvement_analysis(window)["mse_change"] < STALLED_PERCENT
    )


def default_out(config: RunConfig) -> str:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return str(Path("runs") / f"{config.plant}-{config.model}-seed{config.seed}-{stamp}.mcap")


def recorded_calls(path: str | Path) -> list[AgentCall]:
    """The agent calls of a (possibly unfinished) run log."""
    messages, _ = read_log(path)
    return records(messages, AgentCall)


def make_backend(config: RunConfig, *, transport=None) -> tuple[AgentBackend, list[str]]:
    """The live backend of ``config.model`` and the secrets its log must never contain."""
    return backend_for(
        config.model, models_file=config.models_file, seed=config.seed, transport=transport
    )


def backend_for(
    model: str,
    *,
    models_file: str | None = None,
    seed: int = 0,
    transport=None,
    gate=None,
    spec=None,
) -> tuple[AgentBackend, list[str]]:
    """The live backend of ``model`` (``builtin`` or a models-file name) and the secrets its
    logs must never contain; ``gate``: the endpoint limits to share (see
    :class:`~orchestrator._client.EndpointGate`), else the client's own; ``spec``: the
    model's :class:`~orchestrator.ModelSpec` already read (else from the models file)."""
    if model == "builtin":
        return BuiltinBackend(), []
    spec = spec or get_model(model, models_file)
    key = spec.api_key()
    if spec.api_key_env and not key:
        raise acjax.ConfigError(f"model {model} needs an API key: set ${spec.api_key_env}")
    client = LLMClient(spec, name=model, transport=transport, seed=seed, gate=gate)
    return LLMBackend(model, client), [key or ""]


async def run_design(
    config: RunConfig,
    *,
    backend: AgentBackend | None = None,
    transport=None,
    progress: Callable[[str], None] | None = None,
    replay: str | Path | None = None,
    resume: bool = False,
) -> dict:
    """Run the workflow; writes the MCAP log and returns the summary dict.

    ``backend``: share one (the caller closes it). ``replay``: answer every agent request
    from that recorded run (no network; a request not in the recording is a ReplayError).
    ``resume``: if ``config.out`` holds an unfinished run, replay its recorded answers and
    continue live from where it stopped.
    """
    owned = backend is None
    secrets: list[str] = []
    is_llm = config.model != "builtin"
    if replay is not None:
        calls = await asyncio.to_thread(recorded_calls, replay)
        backend = ReplayBackend(calls, source=str(replay), name=config.model, is_llm=is_llm)
        owned = False
    elif backend is None:
        backend, secrets = make_backend(config, transport=transport)
    live = backend
    out = config.out or default_out(config)
    if resume and Path(out).exists():
        calls = await asyncio.to_thread(recorded_calls, out)
        if calls:
            backend = ReplayBackend(
                calls, source=out, name=live.name, is_llm=live.is_llm, fallback=live
            )
    log = RunLog(out, secrets=secrets)
    try:
        public = config.public() | {
            "out": out,
            "backend": backend.name,
            "replay": str(replay) if replay else None,
        }
        if isinstance(live, LLMBackend):
            public["endpoint"] = live.client.spec.public()
        log.write(RunConfigRecord.model_validate(public))
        run = DesignRun(config, backend, log, progress=progress)
        summary = await run.run()
        if isinstance(backend, ReplayBackend):
            summary["replayed_answers"] = backend.replayed
        return summary
    finally:
        if owned:
            await live.aclose()
        log.close()
