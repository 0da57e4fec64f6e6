"""Algorithm 1 of the paper: select a controller, walk the scenario ladder, design each
scenario with the design loop (Actor -> Monte Carlo -> Critic -> Terminator), ask the Juror
when a round fails, switch controller after too many range reconsiderations. Each step is
one method of :class:`LadderRun`."""

from __future__ import annotations

import asyncio
import functools
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import acjax
from acjax import (
    CONTROLLER_KINDS,
    METRIC_NAMES,
    Scenario,
    Spec,
    load_ladder,
    load_scenario_file,
)
from acjax._internal import fmt, has_shipped_ladder, profile_named
from acjax.limits import Certificate, certify
from acjax.problem import MARGIN_METRICS, search_ranges, spec_ladder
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
from orchestrator.log.mcap import MAGIC as MCAP_MAGIC
from orchestrator.log.mcap import LogError, RunLog, read_log, records
from orchestrator.log.schema import (
    AgentCall,
    RunConfigRecord,
    RunSummary,
    Trajectory,
    WorkflowEvent,
)
from orchestrator.options import RunConfig
from orchestrator.paper.actor import Actor
from orchestrator.paper.context import PromptContext
from orchestrator.paper.critic import Critic
from orchestrator.paper.evaluation import RunEvaluator
from orchestrator.paper.juror import Juror
from orchestrator.paper.juror import can_help as juror_can_help
from orchestrator.paper.references import ScenarioReferences, shared_references
from orchestrator.paper.results import RunResults, ScenarioResult, verdict_line
from orchestrator.paper.scenarist import Scenarist, rung_fields
from orchestrator.paper.selector import Selector
from orchestrator.paper.terminator import STALLED_PERCENT, Terminator

#: A scenario without targets: stable in every sample, the paper's three metrics unbounded
NO_TARGETS = functools.reduce(lambda spec, metric: spec.with_upper(metric, math.inf),
                              ("mse", "settling_time", "overshoot"), Spec.from_targets(None))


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
    """One run of the workflow for one plant and one agent backend."""

    def __init__(
        self,
        config: RunConfig,
        backend: AgentBackend,
        log: RunLog | None,
        *,
        progress: Callable[[str], None] | None = None,
    ) -> None:
        self.config = config
        self.plant = config.plant_object()
        self.backend = backend
        self.log = log
        self.progress = progress or (lambda line: None)
        self.runner = AgentRunner(backend, self._log_call, seed=config.seed)
        self.ladder = self._ladder()
        declared = self.plant.controllers() or CONTROLLER_KINDS  # else every family, derived
        self.controllers = [c.upper() for c in (config.controllers or declared)]
        horizon = self.ladder[0].horizon  # derived ranges suit the first scenario's horizon
        self.ranges = {c: search_ranges(self.plant, c, horizon=horizon)
                       for c in self.controllers}  # fmt: skip
        self._stage: tuple[str | None, str | None] = (None, None)  #: (scenario, controller)
        #: every decision is judged with the noise band (see acjax.MetricProfile)
        self.profile = profile_named(config.profile).noise_robust()
        self.evaluator = RunEvaluator(self.plant, config.samples, config.seed, self.profile)
        references = ScenarioReferences(shared_references(config.shared_dir), config.samples,
                                        config.seed, self.profile, self.plant)  # fmt: skip
        self.results = RunResults(references, self.evaluator, config.limit)
        self.selector, self.scenarist = Selector(), Scenarist()
        self.critic, self.terminator, self.juror = Critic(), Terminator(), Juror()

    # ---- helpers -----------------------------------------------------------------------
    def _ladder(self) -> list[Scenario]:
        config, plant = self.config, self.plant
        known = (*METRIC_NAMES, *MARGIN_METRICS)
        spec = Spec.parse(config.spec, known=known) if config.spec else None
        names = {plant.name, config.public()["plant"]}
        if config.ladder:
            ladder = load_scenario_file(config.ladder, plant=names)
        elif has_shipped_ladder(plant.name):
            ladder = load_ladder(plant.name)
        elif spec is not None:
            ladder = spec_ladder(plant, spec, noise=config.noise,
                                 disturbance=config.disturbance,
                                 uncertainty=config.uncertainty)  # fmt: skip
        else:
            raise acjax.ConfigError(
                f"no scenario ladder is shipped for plant {plant.name!r}: give --ladder "
                "FILE.yaml (one scenario or a ladder) or --spec (e.g. 'mse<=0.1, "
                "settling_time<=2') for a ladder built from the plant"
            )
        if spec is not None:
            ladder = [s.model_copy(update={"targets": spec}) for s in ladder]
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
        spec = scenario.spec() if scenario.targets is not None else NO_TARGETS
        for metric, upper in (self.config.targets or {}).items():  # the run's overrides
            spec = spec.with_upper(metric, upper)
        return max_it, min_it, spec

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
            samples=self.config.samples,
            round=ctx.reconsiderations,
        )
        end = await search(problem, ctx, self.runner, self.log.write, progress=self.progress)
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
        trajectory = await self.evaluator.trajectory(controller, scenario, best)
        self.log.write(
            Trajectory(
                scenario=scenario.id, controller=controller, params=best.params, **trajectory
            )
        )

    # ---- the state machine, one step a method -------------------------------------------
    async def run(self) -> RunSummary:
        """Controllers in the Selector's order until one meets every scenario."""
        started = time.monotonic()
        remaining = list(self.controllers)
        success = False
        while remaining and not success:
            controller = await self.next_controller(remaining)
            success = await self.walk_ladder(controller, remaining)
        summary = self.summary(success, time.monotonic() - started)
        self.log.write(summary)
        return summary

    async def next_controller(self, remaining: list[str]) -> str:
        """The Selector's pick among ``remaining`` (removed from it)."""
        max_it, _, spec = self._limits(self.ladder[0])
        self._stage = (None, None)
        controller = await self.select_controller(remaining, spec, max_it)
        remaining.remove(controller)
        self.event("controller_selected", controller=controller, remaining=remaining)
        self.progress(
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
                self.event(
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
        """Every rung ``unreachable`` for ``controller`` at once, with the certificate that no
        gains of it make the linearised loop Hurwitz: nothing is searched."""
        self.progress(f"{controller}: not stabilizable: {certificate.reason}")
        for level, rung in enumerate(self.ladder):
            self._stage = (rung.id, controller)
            _, _, spec = self._limits(rung)
            result = await self.results.record(
                rung, controller, None, 0, "unreachable", False, spec,
                certificate=certificate.to_json(),
            )  # fmt: skip
            self.event(
                "scenario_verdict", scenario=rung.id, controller=controller, level=level + 1,
                verdict="unreachable", iterations=0, certificate=result.certificate,
            )  # fmt: skip
            self.progress(self._verdict_line(result))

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
        self._stage = (rung.id, controller)
        scenario = await self.design_scenario(level + 1, rung, controller, ranges)
        max_it, min_it, spec = self._limits(scenario)
        ctx = PromptContext(
            plant=self.plant,
            controller=controller,
            ranges=ranges,
            spec=spec,
            max_iterations=max_it,
            min_iterations=min_it,
            samples=self.config.samples,
            seed=self.config.seed,
            scenario_level=level + 1,
            n_levels=len(self.ladder),
            start=start,
        )
        self.event(
            "scenario_start", scenario=scenario.model_dump(), controller=controller,
            level=level + 1,
        )  # fmt: skip
        self.progress(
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
                self.event(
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
        ``unreachable`` (converged) or ``not converged``."""
        ctx = s.ctx
        if best is not None and ctx.spec.met(best.metrics):
            return "met"
        rounds_left = ctx.reconsiderations < self.config.max_reconsiderations
        if best is None or not rounds_left:
            return "unreachable" if search_converged(s.tried) else "not converged"
        # a range move that brought no better design is not made again
        if self.config.on_unreachable == "stop" or (
            juror_can_help(ctx) and best.score < s.best_before_round
        ):
            return "juror"
        if not search_converged(s.tried):
            return "again"
        return "unreachable"

    async def conclude(self, s: ScenarioSearch, verdict: str, best: Attempt | None) -> None:
        """Record the scenario's verdict: the summary's result, the best design's trajectory,
        the event and the progress line."""
        controller = s.ctx.controller
        result = await self.results.record(
            s.scenario, controller, best, s.iterations, verdict, s.declared, s.ctx.spec
        )
        if best is not None:
            await self.log_best_trajectory(controller, s.scenario, best)
        self.event(
            "scenario_verdict",
            scenario=s.scenario.id,
            controller=controller,
            verdict=verdict,
            declared_success=s.declared,
            params=best.params if best else None,
            misses=[m.model_dump() for m in result.misses],
            reference=result.reference,
            limit=result.limit,
        )
        self.progress(self._verdict_line(result))

    def _verdict_line(self, r: ScenarioResult) -> str:
        return verdict_line(r.summary(), self.plant.u_max)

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
            mcap=str(self.log.path),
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


def resumable_calls(path: str | Path) -> list[AgentCall]:
    """:func:`recorded_calls` of a run's own log to resume, none where a crash left it
    empty or cut inside its first bytes (the run then starts over and rewrites it)."""
    try:
        return recorded_calls(path)
    except LogError:
        return []


#: The options that say where a run is logged and how its model is reached, not what it
#: designs: a log of other values of these is still the same run
NOT_DEFINING = ("out", "models_file", "shared_dir")


def run_definition(config: RunConfig) -> dict:
    """What defines a run's result: every option but :data:`NOT_DEFINING`, as JSON."""
    public = {k: v for k, v in config.public().items() if k not in NOT_DEFINING}
    return json.loads(json.dumps(public, default=str))


def prepare_out(config: RunConfig, *, fresh: bool = False) -> bool:
    """Make ``config.out`` ready for the run; True where it holds an unfinished run of the
    same options, to resume (its recorded answers replayed, then live). Nothing is ever
    overwritten: with ``fresh`` a file already there is moved aside to
    ``NAME.old-TIME.mcap``; without it, a finished run, a run of other options or a file
    that is no run log is a ConfigError that names what is there. An empty log, or one cut
    inside its first bytes (a crash at the start), holds nothing and is started over."""
    out = Path(config.out or default_out(config))
    if not out.exists():
        return False
    if out.is_dir():
        raise acjax.ConfigError(f"--out {out} is a folder: give the path of a .mcap log")
    if fresh:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        aside, n = out.with_name(f"{out.stem}.old-{stamp}{out.suffix}"), 1
        while aside.exists():
            n += 1
            aside = out.with_name(f"{out.stem}.old-{stamp}-{n}{out.suffix}")
        out.rename(aside)
        return False
    again = "choose another --out, or pass --fresh to move it aside and start afresh"
    with open(out, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
    if len(head) < len(MCAP_MAGIC) and MCAP_MAGIC.startswith(head):
        return False  # empty, or cut inside its magic bytes
    try:
        messages, _ = read_log(out)
    except LogError:
        raise acjax.ConfigError(f"--out {out} is not a run log: {again}") from None
    if not messages:
        return False  # cut before its first record
    logged = [m.data for m in messages if m.topic == RunConfigRecord.topic]
    if not logged:
        raise acjax.ConfigError(f"--out {out} holds no acjax run: {again}")
    if any(m.topic == RunSummary.topic for m in messages):
        raise acjax.ConfigError(f"--out {out} holds a finished run: {again}")
    old, new = logged[0], run_definition(config)
    # a ladder file's path: the log keeps the scenarios it held, and an answer recorded for
    # a scenario since changed matches no request of the resumed run, which asks it live
    new.pop("ladder")
    changes = [f"{k}: {json.dumps(old.get(k))} -> {json.dumps(v)}"
               for k, v in new.items() if old.get(k, v) != v]  # fmt: skip
    if changes:
        raise acjax.ConfigError(
            f"--out {out} holds an unfinished run of other options ({'; '.join(changes)}): "
            f"{again}"
        )
    return True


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
        run = await simulate_off_loop(LadderRun, config, backend, None, progress=progress)
    except BaseException:
        if owned:
            await live.aclose()
        raise
    log = run.log = RunLog(out, secrets=secrets)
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
        summary = await run.run()
        if isinstance(backend, ReplayBackend):
            summary.replayed_answers = backend.replayed
        return summary
    finally:
        if owned:
            await live.aclose()
        log.close()
