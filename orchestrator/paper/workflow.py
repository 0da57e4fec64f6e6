"""Algorithm 1 of the paper: select a controller, walk the scenario ladder, design each
scenario with the design loop (Actor -> Monte Carlo -> Critic -> Terminator), ask the Juror
when a round fails, switch controller after too many range reconsiderations. Each step is
one method of :class:`LadderRun`."""

from __future__ import annotations

import asyncio
import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import orchestrator.timing as timing
from acjax import Scenario, Spec
from acjax.internal import fmt
from acjax.limits import Certificate, certify
from orchestrator.agents.analysis import (
    ANALYSIS_WINDOW,
    Attempt,
    best_k,
    improvement_analysis,
)
from orchestrator.agents.loop import SearchProblem, StopPolicy, proposals_converged, search
from orchestrator.agents.offload import simulate_off_loop
from orchestrator.agents.runner import (
    BUILTIN_NAME,
    AgentBackend,
    AgentRunner,
    LLMBackend,
    ReplayBackend,
    backend_for,
)
from orchestrator.log.mcap import RunLog
from orchestrator.log.schema import RunConfigRecord, RunSummary
from orchestrator.options import RunConfig
from orchestrator.paper.actor import Actor
from orchestrator.paper.context import PromptContext
from orchestrator.paper.critic import Critic
from orchestrator.paper.evaluation import RunEvaluator
from orchestrator.paper.juror import Juror
from orchestrator.paper.juror import can_help as juror_can_help
from orchestrator.paper.references import ScenarioReferences, shared_references
from orchestrator.paper.reporter import RunReporter
from orchestrator.paper.results import RunResults
from orchestrator.paper.resume import default_out, recorded_calls, resumable_calls
from orchestrator.paper.scenarist import Scenarist, rung_fields
from orchestrator.paper.selector import Selector
from orchestrator.paper.setup import LadderSetup
from orchestrator.paper.terminator import STALLED_PERCENT, Terminator


def metric_line(attempt: Attempt, max_iterations: int, controller: str) -> str:
    """The paper's ``#i/N | Type:P | Kp:... | MSE:... | Ts:...`` line."""
    m = attempt.metrics
    f = functools.partial(fmt, digits=2, style="f")

    params = " | ".join(f"{k}:{v:.3f}" for k, v in attempt.params.items())
    return (
        f"#{attempt.iteration}/{max_iterations} | Type:{controller} | {params} | "
        f"MSE:{f(m['mse'], digits=4)} | Ts:{f(m['settling_time'])} | Tr:{f(m['rise_time'])} | "
        f"%OS:{f(m['overshoot'])} | ZC:{m['zero_crossings']:.0f} | "
        f"CZC:{m['control_zero_crossings']:.0f} | CE:{f(m['control_effort'])} | "
        f"e_ss:{f(m['steady_state_error'])} | isStb:{attempt.stable}"
    )


@dataclass
class ScenarioSearch:
    """One scenario's search for one controller, over its rounds: the run state the agents
    see, every attempt of every round, and how the last round ended."""

    scenario: Scenario
    ctx: PromptContext
    tried: list[Attempt] = field(default_factory=list)
    best_before_round: float = math.inf  #: the best score before the Juror's last move
    iterations: int = 0
    declared: bool = False  #: a Terminator declared success in some round
    ended: str = ""


class LadderRun:
    """The state machine of one run (Algorithm 1), one step a method: ``setup``'s problem
    designed by ``backend``'s agents, its record kept by ``reporter``."""

    def __init__(self, setup: LadderSetup, backend: AgentBackend, reporter: RunReporter) -> None:
        self.setup, self.config, self.plant = setup, setup.config, setup.plant
        self.ladder, self.controllers, self.ranges = setup.ladder, setup.controllers, setup.ranges
        self.monte_carlo = setup.monte_carlo
        self.backend, self.report = backend, reporter
        self.runner = AgentRunner(backend, reporter.call, seed=self.config.seed)
        self.evaluator = RunEvaluator(self.plant, self.monte_carlo, self.config.anti_windup,
                                      self.config.controller_dt, self.config.compute_delay)
        references = ScenarioReferences(shared_references(self.config.shared_dir),
                                        self.monte_carlo, self.plant)  # fmt: skip
        self.results = RunResults(references, self.evaluator, self.config.limit)
        self.selector, self.scenarist = Selector(), Scenarist()
        self.critic, self.terminator, self.juror = Critic(), Terminator(), Juror()

    # ---- agents ------------------------------------------------------------------------
    async def select_controller(self, remaining: list[str], spec: Spec, max_it: int) -> str:
        ctx = PromptContext(
            plant=self.plant,
            controller=remaining[0],
            ranges={},
            spec=spec,
            max_iterations=max_it,
            available_controllers={c: self.ranges[c] for c in remaining},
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
            plant=self.plant,
            controller=controller,
            ranges=ranges,
            spec=rung.spec(),
            scenario_level=level,
            n_levels=len(self.ladder),
            ladder_rung=rung_fields(rung),
        )
        answer, _ = await self.runner.ask(self.scenarist, ctx)
        return answer.apply(rung)

    async def optimize(self, s: ScenarioSearch) -> None:
        """One round of the design loop on ``s`` from a fresh history; whether the spec is
        met is judged afterwards, by code."""
        ctx, scenario = s.ctx, s.scenario
        ctx.history, ctx.feedback = [], None
        problem = SearchProblem(
            scenario=scenario.id,
            controller=ctx.controller,
            actor=Actor(functools.partial(self.evaluator.attempts, ctx.controller,
                                          scenario=scenario, spec=ctx.spec)),  # fmt: skip
            critic=self.critic,
            terminator=self.terminator,
            evaluate=functools.partial(self.evaluator.attempt, scenario, ctx.spec, ctx.controller),
            line=lambda a, c: metric_line(a, c.max_iterations, c.controller),
            policy=StopPolicy(until_met=False),
            samples=self.monte_carlo.samples,
            round=ctx.reconsiderations,
        )
        end = await search(problem, ctx, self.runner, self.report.log.write,
                           progress=self.report.show)  # fmt: skip
        s.declared = s.declared or end.declared_success
        s.iterations += len(ctx.history)
        s.ended = end.ending

    async def consult_juror(self, ctx: PromptContext) -> None:
        answer, _ = await self.runner.ask(self.juror, ctx)
        old = dict(ctx.ranges)
        if answer.decision == "RECONSIDER_RANGE" and answer.new_range:
            ctx.ranges = {
                **ctx.ranges,
                **{k: (float(lo), float(hi)) for k, (lo, hi) in answer.new_range.items()},
            }
        self.report.event(
            "juror_decision",
            decision=answer.decision,
            old_range={k: list(v) for k, v in old.items()},
            new_range={k: list(v) for k, v in ctx.ranges.items()},
            reasoning=answer.reasoning,
            reconsiderations=ctx.reconsiderations + 1,
        )
        self.report.show(
            f"juror: {answer.decision} -> "
            + ", ".join(f"{k} [{lo:g}, {hi:g}]" for k, (lo, hi) in ctx.ranges.items())
        )

    async def log_best_trajectory(self, controller: str, scenario: Scenario, best: Attempt) -> None:
        trajectory = await self.evaluator.trajectory(controller, scenario, best)
        self.report.trajectory(scenario.id, controller, best.params, trajectory)

    # ---- the state machine, one step a method -------------------------------------------
    async def run(self, profile: timing.TimeProfile) -> RunSummary:
        """Controllers in the Selector's order until one meets every scenario; ``profile``:
        the run's time profile (:mod:`orchestrator.timing`), started with its setup and
        stopped here, before the summary that carries it."""
        started = time.monotonic()
        try:
            for note in self.setup.notes:
                self.report.event("rung_left_out", reason=note)
                self.report.show(note)
            remaining = list(self.controllers)
            success = False
            while remaining and not success:
                controller = await self.next_controller(remaining)
                success = await self.walk_ladder(controller, remaining)
        finally:
            report = timing.stop(profile)
        summary = self.summary(success, time.monotonic() - started)
        summary.time_profile = report
        self.report.summary(summary)
        return summary

    async def next_controller(self, remaining: list[str]) -> str:
        """The Selector's pick among ``remaining`` (removed from it)."""
        max_it, _, spec = self.setup.limits(self.ladder[0])
        self.report.stage = (None, None)
        controller = await self.select_controller(remaining, spec, max_it)
        remaining.remove(controller)
        self.report.event("controller_selected", controller=controller, remaining=remaining)
        self.report.show(
            f"controller {controller} "
            f"({self.backend.name if self.backend.is_llm else BUILTIN_NAME})"
        )
        return controller

    async def walk_ladder(self, controller: str, remaining: list[str]) -> bool:
        """Design every rung for ``controller``, each starting from the last one's design;
        True when every scenario is met."""
        start: dict[str, float] | None = None  # where the next scenario's search starts
        start_ranges: dict[str, tuple[float, float]] | None = None  # and within which ranges
        verdicts: list[str] = []
        with timing.phase("certificates"):
            certificate = await simulate_off_loop(certify, self.plant, controller)
        if certificate is not None:
            await self.certified(controller, certificate)
            return False
        for level, rung in enumerate(self.ladder):
            s = await self.start_scenario(level, rung, controller, start, start_ranges)
            verdict, best = await self.design(s)
            await self.conclude(s, verdict, best)
            verdicts.append(verdict)
            if verdict != "met" and self.config.on_unreachable != "continue":
                self.report.event(
                    "controller_switch",
                    controller=controller,
                    scenario=s.scenario.id,
                    reconsiderations=s.ctx.reconsiderations,
                    next=remaining[0] if remaining else None,
                )
                return False
            if best is not None:  # the next scenario starts from this design
                start, start_ranges = dict(best.params), dict(s.ctx.ranges)
        return all(v == "met" for v in verdicts)

    async def certified(self, controller: str, certificate: Certificate) -> None:
        """Every rung ``infeasible`` for ``controller`` at once, with the certificate that no
        gains of it make the linearised loop Hurwitz: nothing is searched."""
        self.report.show(f"{controller}: not stabilizable: {certificate.reason}")
        for level, rung in enumerate(self.ladder):
            self.report.stage = (rung.id, controller)
            _, _, spec = self.setup.limits(rung)
            result = await self.results.record(
                rung, controller, None, 0, "infeasible", False, spec,
                certificate=certificate.to_json(),
            )  # fmt: skip
            self.report.event(
                "scenario_verdict", scenario=rung.id, controller=controller, level=level + 1,
                verdict="infeasible", iterations=0, certificate=result.certificate,
            )  # fmt: skip
            self.report.verdict(result, self.plant.u_max)

    async def start_scenario(
        self,
        level: int,
        rung: Scenario,
        controller: str,
        start: dict[str, float] | None,
        start_ranges: dict[str, tuple[float, float]] | None,
    ) -> ScenarioSearch:
        """The scenario of ``rung`` (the Scenarist's, if asked) and its search state: the
        design continues from ``start`` within ``start_ranges`` (else the shipped ranges)."""
        ranges = start_ranges or self.ranges[controller]
        self.report.stage = (rung.id, controller)
        scenario = await self.design_scenario(level + 1, rung, controller, ranges)
        max_it, min_it, spec = self.setup.limits(scenario)
        ctx = PromptContext(
            plant=self.plant,
            controller=controller,
            ranges=ranges,
            spec=spec,
            max_iterations=max_it,
            min_iterations=min_it,
            samples=self.monte_carlo.samples,
            seed=self.config.seed,
            scenario_level=level + 1,
            n_levels=len(self.ladder),
            start=start,
            problem=(scenario.problem(self.plant.output_name)
                     if scenario.reference or scenario.load_step else ""),
            anti_windup=self.config.anti_windup,
            sample_time=self.config.controller_dt or 0.0,
            compute_delay=self.config.compute_delay,
        )
        self.report.event(
            "scenario_start", scenario=scenario.model_dump(), controller=controller,
            level=level + 1,
        )  # fmt: skip
        self.report.show(
            f"scenario {scenario.id} ({level + 1}/{len(self.ladder)}): {scenario.description}"
        )
        return ScenarioSearch(scenario, ctx)

    async def design(self, s: ScenarioSearch) -> tuple[str, Attempt | None]:
        """Rounds of the design loop until the code reaches a verdict; between rounds the
        Juror moves the ranges or the search continues from its best design."""
        while True:
            await self.optimize(s)
            s.tried.extend(s.ctx.history)
            best = best_k(s.tried, 1)[0] if s.tried else None
            step = self.judge(s, best)
            if step == "juror":
                assert best is not None
                s.best_before_round = best.score
                await self.consult_juror(s.ctx)
                s.ctx.reconsiderations += 1
            elif step == "again":
                assert best is not None
                s.ctx.reconsiderations += 1
                s.ctx.start = dict(best.params)
                self.report.event(
                    "search_continued",
                    scenario=s.scenario.id,
                    controller=s.ctx.controller,
                    reconsiderations=s.ctx.reconsiderations,
                    reason=f"the search had not converged ({s.ended})",
                )
            else:
                return step, best

    def judge(self, s: ScenarioSearch, best: Attempt | None) -> str:
        """What follows a round, judged by code: ``met``; ``juror`` (a range move may help:
        the best design sits on a boundary that can move and the last move helped, or
        ``on_unreachable`` is stop); ``again`` (the search was still moving); else the verdict
        ``not met`` (converged) or ``not converged``."""
        ctx = s.ctx
        if best is not None and ctx.spec.met(best.metrics):
            return "met"
        rounds_left = ctx.reconsiderations < self.config.max_reconsiderations
        if best is None or not rounds_left:
            return "not met" if search_converged(s.tried) else "not converged"
        # a range move that brought no better design is not made again
        if self.config.on_unreachable == "stop" or (
            juror_can_help(ctx) and best.score < s.best_before_round
        ):
            return "juror"
        if not search_converged(s.tried):
            return "again"
        return "not met"

    async def conclude(self, s: ScenarioSearch, verdict: str, best: Attempt | None) -> None:
        """Record the scenario's verdict: the summary's result, the best design's trajectory,
        the event and the progress line."""
        controller = s.ctx.controller
        result = await self.results.record(
            s.scenario, controller, best, s.iterations, verdict, s.declared, s.ctx.spec
        )
        if best is not None:
            await self.log_best_trajectory(controller, s.scenario, best)
        self.report.event(
            "scenario_verdict",
            scenario=s.scenario.id,
            controller=controller,
            verdict=result.verdict,  # a bound's proof makes a miss infeasible
            declared_success=s.declared,
            params=best.params if best else None,
            misses=[m.model_dump() for m in result.misses],
            reference=result.reference,
            limit=result.limit,
        )
        self.report.verdict(result, self.plant.u_max)

    def summary(self, success: bool, wall_s: float) -> RunSummary:
        results = self.results
        return RunSummary(
            plant=self.plant.name,
            model=self.config.model if self.backend.is_llm else f"builtin ({BUILTIN_NAME})",
            success=success,
            scenarios=[r.summary() for r in results.results],
            designs=[r.summary() for r in results.designs],
            verdicts=results.verdicts(),
            iterations=sum(r.iterations for r in results.results),
            **self.runner.usage().model_dump(),
            evaluations=self.evaluator.evaluations,
            wall_s=round(wall_s, 2),
            mcap=str(self.report.log.path),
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


def make_backend(config: RunConfig, *, transport=None) -> tuple[AgentBackend, list[str]]:
    """The live backend of ``config.model`` and the secrets its log must never contain."""
    return backend_for(config.model, models_file=config.models_file, transport=transport)


async def run_ladder(
    config: RunConfig,
    *,
    backend: AgentBackend | None = None,
    secrets: list[str] | None = None,
    transport=None,
    progress: Callable[[str], None] | None = None,
    replay: str | Path | None = None,
    resume: bool = False,
) -> RunSummary:
    """Run the workflow; writes the MCAP log and returns its summary.

    ``backend``: share one (the caller closes it; ``secrets``: what its log must never
    contain). ``replay``: answer every agent request
    from that recorded run (no network; a request not in the recording is a ReplayError).
    ``resume``: if ``config.out`` holds an unfinished run, replay its recorded answers and
    continue live from where it stopped.
    """
    profile = timing.start()  # the run's setup included
    try:
        return await _run_ladder(config, backend=backend, secrets=secrets, transport=transport,
                                 progress=progress, replay=replay, resume=resume,
                                 profile=profile)  # fmt: skip
    finally:
        timing.stop(profile)  # a no-op where run() stopped it; else the run failed before


async def _run_ladder(config: RunConfig, *, backend, secrets, transport, progress, replay,
                      resume, profile: timing.TimeProfile) -> RunSummary:  # fmt: skip
    owned = backend is None
    secrets = list(secrets or [])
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
        calls = await asyncio.to_thread(resumable_calls, out)
        if calls:
            backend = ReplayBackend(
                calls, source=out, name=live.name, is_llm=live.is_llm, fallback=live
            )
    try:  # a bad plant, ladder or spec is refused before the log is created; building
        # the ladder and ranges may linearise the plant: off the event loop
        setup = await simulate_off_loop(LadderSetup.from_config, config)
    except BaseException:
        if owned:
            await live.aclose()
        raise
    log = RunLog(out, secrets=secrets)
    run = LadderRun(setup, backend, RunReporter(log, progress))
    try:
        public = config.public() | {
            "out": out,
            "backend": backend.name,
            "replay": str(replay) if replay else None,
        }
        if isinstance(live, LLMBackend):
            public["endpoint"] = live.client.spec.public()
        public["ladder"] = [s.model_dump(mode="json") for s in run.ladder]
        log.write(RunConfigRecord.model_validate(public))
        summary = await run.run(profile)
        if isinstance(backend, ReplayBackend):
            summary.replayed_answers = backend.replayed
        return summary
    finally:
        if owned:
            await live.aclose()
        log.close()
