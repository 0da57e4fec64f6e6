"""One ControlEval task designed by the design loop: controller families in order, each a
round of Actor -> batched loop metrics -> Critic -> Terminator that stops as soon as the
spec is met; the best design re-judged by the independent python-control judge."""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from acjax import Spec
from acjax.errors import ConfigError
from acjax.internal import loop_controller_named
from acjax.linear import LoopEvaluator, LoopTask, certify_family, judge
from acjax.loops import LOOP_CONTROLLERS, LoopController
from orchestrator import timing
from orchestrator.agents.analysis import Attempt, best_k, loop_scores
from orchestrator.agents.loop import SearchProblem, StopPolicy, search
from orchestrator.agents.offload import simulate_off_loop
from orchestrator.agents.runner import AgentBackend, AgentRunner
from orchestrator.linear.actor import LoopActor
from orchestrator.linear.context import LoopContext, params_text
from orchestrator.linear.critic import LoopCritic
from orchestrator.linear.outcome import ControllerReport, TaskOutcome
from orchestrator.linear.terminator import LoopTerminator
from orchestrator.log.mcap import RunLog
from orchestrator.log.schema import AgentCall, RunConfigRecord, WorkflowEvent

#: How a family's round ended, as a task's ``families`` reports it
FAMILY_ENDINGS = {
    "MET": "met",
    "TERMINATE_REDESIGN": "stalled",
    "CONVERGED": "stalled",
    "TERMINATE_SUCCESS": "stalled",
    "MAX_ITERATIONS": "not converged",
}


#: A design the judge rejects is searched for again with each missed bound moved inward by
#: the judge's miss and this fraction of the limit ...
TIGHTEN_MARGIN = 0.01
#: ... at most this many times
MAX_TIGHTENINGS = 4


#: Controller families tried in this order until one meets the spec (ControlEval's)
DEFAULT_CONTROLLERS = ("PI", "LEADLAG", "PID")
DEFAULT_MAX_ITERATIONS = 10  #: per controller family
DEFAULT_MIN_ITERATIONS = 2  #: before the Terminator may give a family up


def family_names(names) -> list[str]:
    """The loop controller families ``names`` as the registry names them; a ConfigError for
    an unknown one or none at all."""
    families = [loop_controller_named(n).name for n in names]
    if not families:
        raise ConfigError("at least one controller family is needed")
    return families


@dataclass(frozen=True)
class TaskOptions:
    """The loop's options for every task of a study."""

    controllers: tuple[str, ...]
    max_iterations: int
    min_iterations: int
    strict: bool = False


def plant_string(task: LoopTask) -> str:
    """The task's plant as ``acjax simulate --plant`` takes it."""
    text = f"tf:{json.dumps(task.num)}/{json.dumps(task.den)}".replace(" ", "")
    return text + (f"@{task.tau:g}" if task.tau > 0 else "")


def task_label(task: LoopTask) -> str:
    """How the task's records and progress lines name it (:attr:`LoopTask.label`)."""
    return task.label


def trial_seed(task: LoopTask, trial: int) -> int:
    """The sampling seed a trial's requests carry: the first 31 bits of the SHA-256 of
    ``FILE:ID:TRIAL`` (the task's file name, id and trial number), so that every trial of
    every task asks the model for its own sample and a rerun asks for the same one."""
    digest = hashlib.sha256(f"{task.file}:{task.id}:{trial}".encode()).digest()
    return int.from_bytes(digest[:4], "big") & 0x7FFFFFFF


def _finite(metrics: dict[str, float]) -> dict[str, float | None]:
    return {k: (float(v) if math.isfinite(v) else None) for k, v in metrics.items()}


def _finite_spread(spread: dict[str, dict]) -> dict[str, dict]:
    """Each metric's spread with its numbers as :func:`_finite` writes them."""
    return {name: {**_finite({k: s[k] for k in ("nominal", "worst", "p5")}), "at": s["at"]}
            for name, s in spread.items()}


async def _evaluate(evaluator: LoopEvaluator, spec: Spec, params: dict[str, float]) -> Attempt:
    """One proposal's loop metrics on a simulation worker, as an attempt."""
    names = evaluator.controller.params
    with timing.phase("loop_metrics"):
        row = await simulate_off_loop(evaluator, np.array([[params[n] for n in names]]))
    metrics = {k: float(v[0]) for k, v in row.items()}
    return Attempt(
        iteration=0, params=dict(params), metrics=metrics,
        stable_fraction=1.0 if metrics["max_pole_real"] < 0 else 0.0,
        score=float(loop_scores(row, spec, window=evaluator.task.step_window)[0]),
    )  # fmt: skip


def proposal_line(attempt: Attempt, ctx: LoopContext) -> str:
    missed = ", ".join(map(str, ctx.spec.misses(attempt.metrics))) or "none"
    return (
        f"#{attempt.iteration}/{ctx.max_iterations} | Type:{ctx.controller.name} | "
        f"{params_text(attempt.params)} | missed: {missed}"
    )


@dataclass
class FamilyResult:
    ending: str
    best: Attempt
    evaluator: LoopEvaluator
    iterations: int
    declared: bool


async def design_family(
    task: LoopTask, controller: LoopController, spec: Spec, options: TaskOptions,
    runner: AgentRunner, log: RunLog, *, seed: int, earlier: list[str],
    progress: Callable[[str], None] | None = None,
) -> FamilyResult:  # fmt: skip
    """One controller family's round of the design loop, and its verdict event."""
    # python-control builds the plant (and its Pade delay): off the event loop
    evaluator = await simulate_off_loop(LoopEvaluator, task, controller)
    ctx = LoopContext(
        task=task, controller=controller, ranges=evaluator.default_ranges(), spec=spec,
        max_iterations=options.max_iterations,
        min_iterations=min(options.min_iterations, options.max_iterations), seed=seed,
        earlier=list(earlier),
    )  # fmt: skip
    problem = SearchProblem(
        scenario=task_label(task), controller=controller.name, actor=LoopActor(evaluator),
        critic=LoopCritic(), terminator=LoopTerminator(),
        evaluate=lambda params: _evaluate(evaluator, spec, params), line=proposal_line,
        policy=StopPolicy(until_met=True), samples=1,
    )  # fmt: skip
    end = await search(problem, ctx, runner, log.write, progress=progress)
    top = best_k(ctx.history, 1)[0]
    ending = FAMILY_ENDINGS[end.ending]
    log.write(WorkflowEvent(
        event="scenario_verdict", scenario=task_label(task), controller=controller.name,
        iteration=ctx.iteration, verdict=ending, params=top.params,
        misses=[m.model_dump() for m in spec.misses(top.metrics)],
    ))  # fmt: skip
    return FamilyResult(ending, top, evaluator, len(ctx.history), end.declared_success)


def task_verdict(success: bool, best_met: bool, families: dict[str, str]) -> str:
    """met (the judge agrees), rejected (the loop metrics met the spec, the judge did not),
    infeasible (a certificate proves, for every family, that none of its designs can meet
    the spec), not met (every family's search stalled short of the spec, or was certified)
    or not converged."""
    if success:
        return "met"
    if best_met:
        return "rejected"
    if all(v == "infeasible" for v in families.values()):
        return "infeasible"
    if all(v in ("stalled", "infeasible") for v in families.values()):
        return "not met"
    return "not converged"


@dataclass
class TaskSearch:
    """A task's search so far, over its families and tightenings."""

    families: dict[str, str]
    earlier: list[str]
    best: FamilyResult | None = None
    iterations: int = 0
    evaluations: int = 0
    claimed: bool = False
    tightenings: int = 0
    #: the task's own spec, which certificates answer (never a tightened one: a bound the
    #: judge moved inward is not the task's)
    spec: Spec | None = None
    #: family -> why none of its designs can meet the spec (no search ran)
    certificates: dict[str, str] = field(default_factory=dict)
    #: the families checked and not certified
    uncertified: set[str] = field(default_factory=set)
    #: where each attempt's line goes as it is judged (None: nowhere)
    progress: Callable[[str], None] | None = None


async def search_families(
    task: LoopTask, names: list[str], spec: Spec, options: TaskOptions, runner: AgentRunner,
    log: RunLog, stage: dict, state: TaskSearch, *, seed: int,
) -> FamilyResult | None:  # fmt: skip
    """Families ``names`` in order until one meets ``spec``, skipping each one a certificate
    proves unable to meet the task's own spec (recorded ``infeasible`` with it when first
    reached); the best design of them."""
    best: FamilyResult | None = None
    for name in names:
        stage["controller"] = name
        if await certified(task, name, log, state):
            continue
        family = await design_family(task, LOOP_CONTROLLERS[name], spec, options, runner, log,
                                     seed=seed, earlier=state.earlier,
                                     progress=state.progress)  # fmt: skip
        state.iterations += family.iterations
        state.evaluations += family.evaluator.calls
        state.claimed = state.claimed or family.declared
        state.families[name] = family.ending
        if best is None or family.best.score < best.best.score:
            best = family
        if family.ending == "met":
            break
        missed = ", ".join(map(str, spec.misses(family.best.metrics)))
        state.earlier.append(f"{name}: best {params_text(family.best.params)}; missed {missed}")
    return best


async def certified(task: LoopTask, name: str, log: RunLog, state: TaskSearch) -> bool:
    """Whether a certificate proves that no design of the family ``name`` meets the task's
    own spec; the first time, such a family is recorded ``infeasible`` with it (its verdict
    event, and a line for the next families' prompts)."""
    if name in state.certificates:
        return True
    if name in state.uncertified:
        return False
    with timing.phase("certificates"):
        certificate = await simulate_off_loop(certify_family, task, LOOP_CONTROLLERS[name],
                                              state.spec)  # fmt: skip
    if certificate is None:
        state.uncertified.add(name)
        return False
    state.families[name], state.certificates[name] = "infeasible", certificate.reason
    state.earlier.append(f"{name}: no design can meet the spec ({certificate.reason})")
    log.write(WorkflowEvent(
        event="scenario_verdict", scenario=task_label(task), controller=name,
        iteration=0, verdict="infeasible", certificate=certificate.to_json(),
        reason=certificate.reason,
    ))  # fmt: skip
    return True


async def judged_design(
    task: LoopTask, options: TaskOptions, runner: AgentRunner, log: RunLog, stage: dict,
    state: TaskSearch, *, seed: int,
):  # fmt: skip
    """The best design and the judge's verdict on it (None where a certificate rules out
    every family). A design that meets the loop metrics' spec and that the judge rejects is
    searched for again, from its family on, with each bound the judge found missed tightened
    (:meth:`acjax.Spec.tightened`), until the judge accepts or every family stalls."""
    spec = task.spec(strict=options.strict)
    names = list(options.controllers)
    state.spec = spec
    while True:
        state.best = await search_families(task, names, spec, options, runner, log, stage,
                                           state, seed=seed)  # fmt: skip
        if state.best is None:  # every family certified: nothing to judge
            return None
        attempt, evaluator = state.best.best, state.best.evaluator
        num, den = await simulate_off_loop(evaluator.transfer_function, attempt.params)
        with timing.phase("judge"):
            judgement = await simulate_off_loop(judge, task, num, den, strict=options.strict)
        rejected = not judgement.success and spec.met(attempt.metrics)
        if not rejected or state.tightenings >= MAX_TIGHTENINGS:
            return attempt, evaluator, num, den, judgement, spec
        spec = spec.tightened(judgement.misses, TIGHTEN_MARGIN)
        state.tightenings += 1
        names = names[names.index(evaluator.controller.name):]
        log.write(WorkflowEvent(
            event="spec_tightened", scenario=task_label(task),
            controller=evaluator.controller.name, verdict="rejected",
            misses=[m.model_dump() for m in judgement.misses],
            reason=f"the judge rejected the design; searching again for {spec.describe()}",
        ))  # fmt: skip


async def run_loop_task(
    task: LoopTask, *, trial: int, model: str, backend: AgentBackend, options: TaskOptions,
    path: str | Path, secrets: list[str] | None = None,
    progress: Callable[[str], None] | None = None,
) -> TaskOutcome:  # fmt: skip
    """Design ``task`` with the design loop, family by family until one meets the spec, and
    judge the best design (searching again for one the judge rejects); its MCAP goes to
    ``path``, each attempt's line to ``progress``."""
    started = time.monotonic()
    path = Path(path)
    log = RunLog(path, secrets=secrets)
    stage: dict[str, str | None] = {"controller": None}

    def on_record(record: AgentCall) -> None:
        record.scenario, record.controller = task_label(task), stage["controller"]
        log.write(record)

    seed = trial_seed(task, trial)
    runner = AgentRunner(backend, on_record, seed=seed)
    state = TaskSearch(families={}, earlier=[], progress=progress)
    try:
        log.write(RunConfigRecord(plant=plant_string(task), model=model, seed=seed, trial=trial,
                                  controllers=list(options.controllers), samples=1,
                                  max_iterations=options.max_iterations,
                                  min_iterations=options.min_iterations, out=str(path),
                                  backend=backend.name, u_max=task.u_max,
                                  controller_dt=task.controller_dt,
                                  uncertainty=task.uncertainty or None,
                                  step=task.step if task.step != 1.0 else None,
                                  anti_windup=(None if task.anti_windup == "none"
                                               else task.anti_windup),
                                  spec=[b.model_dump() for b in task.spec(
                                      strict=options.strict).bounds]))  # fmt: skip
        judged = await judged_design(task, options, runner, log, stage, state, seed=trial)
        if judged is None:
            return _infeasible(task, trial, model, runner, state, log, path, started)
        attempt, evaluator, num, den, judgement, spec = judged
        families = state.families
        verdict = task_verdict(judgement.success, spec.met(attempt.metrics), families)
        outcome = TaskOutcome(
            model=model, file=task.file, id=task.id, trial=trial, category=task.category,
            controller=ControllerReport(kind=evaluator.controller.name, params=attempt.params,
                                        num=num, den=den),
            success=judgement.success, verdict=verdict, metrics=_finite(judgement.metrics),
            misses=[m.model_dump() for m in judgement.misses], worst_at=judgement.worst_at,
            spread=_finite_spread(judgement.spread),
            conditions=task.conditions(), iterations=state.iterations,
            families=families, certificates=state.certificates, claimed_success=state.claimed,
            tightenings=state.tightenings,
            **runner.usage().model_dump(), evaluations=state.evaluations,
            wall_s=round(time.monotonic() - started, 3), mcap=str(path),
        )  # fmt: skip
        log.write(WorkflowEvent(event="termination", scenario=task_label(task),
                                controller=evaluator.controller.name, verdict=verdict,
                                params=attempt.params, misses=outcome.misses,
                                declared_success=state.claimed))  # fmt: skip
        return outcome
    finally:
        log.close()


def _infeasible(task: LoopTask, trial: int, model: str, runner: AgentRunner, state: TaskSearch,
                log: RunLog, path: Path, started: float) -> TaskOutcome:  # fmt: skip
    """The outcome of a task whose every family a certificate rules out: no design, the
    verdict ``infeasible`` and each family's certificate."""
    outcome = TaskOutcome(
        model=model, file=task.file, id=task.id, trial=trial, category=task.category,
        controller=None, success=False, verdict="infeasible", metrics={},
        conditions=task.conditions(), iterations=state.iterations, families=state.families,
        certificates=state.certificates, claimed_success=state.claimed,
        tightenings=state.tightenings, **runner.usage().model_dump(),
        evaluations=state.evaluations, wall_s=round(time.monotonic() - started, 3),
        mcap=str(path),
    )  # fmt: skip
    log.write(WorkflowEvent(event="termination", scenario=task_label(task), verdict="infeasible",
                            reason="; ".join(f"{k}: {v}" for k, v in state.certificates.items()),
                            declared_success=False))  # fmt: skip
    return outcome
