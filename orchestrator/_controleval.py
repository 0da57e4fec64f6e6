"""``acjax controleval``: every ControlEval task designed by the agent loop (Actor -> batched
loop metrics -> Critic -> Terminator, controller families in order), tasks concurrently,
each final design re-checked by the independent python-control judge; one MCAP per task and
trial, ``tasks.jsonl`` (resume), ``tasks.csv``, ``summary.md`` and the ASR/AgSR tables."""

from __future__ import annotations

import asyncio
import csv
import json
import math
import sys
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from acjax._controleval import LoopEvaluator, Task, judge, load_tasks
from acjax._errors import ConfigError
from acjax._loopcontrollers import LOOP_CONTROLLERS, loop_controller_named
from orchestrator._analysis import Attempt, best_k, loop_scores
from orchestrator._executors import ExecutorOptions, make_executor
from orchestrator._loopprompts import LoopContext, params_text
from orchestrator._mcaplog import RunLog
from orchestrator._offload import simulate_off_loop
from orchestrator._records import AgentCall, Proposal, RunConfigRecord, WorkflowEvent
from orchestrator._runner import AgentBackend, AgentRunner
from orchestrator.agents import LoopActor, LoopCritic, LoopTerminator

#: Controller families tried in this order until one meets the task's spec.
DEFAULT_CONTROLLERS = ("PI", "LEADLAG", "PID")
DEFAULT_MAX_ITERATIONS = 10  #: per controller family
DEFAULT_MIN_ITERATIONS = 2  #: before the Terminator may give a family up
DEFAULT_CONCURRENCY = 8  #: tasks of one model at a time (an LLM's own limits apply too)
RESULTS = "tasks.jsonl"  #: one finished task and trial a line: what a rerun skips
PROGRESS_INTERVAL_S = 2.0


@dataclass
class ControlEvalConfig:
    """A ControlEval study: the task files, which tasks, the models and trials, the loop's
    options, and where everything is written."""

    paths: list[str]
    categories: list[str] | None = None
    ids: list[int] | None = None
    models: list[str] = field(default_factory=lambda: ["builtin"])
    models_file: str | None = None
    trials: int = 1
    max_iterations: int = DEFAULT_MAX_ITERATIONS
    min_iterations: int = DEFAULT_MIN_ITERATIONS
    controllers: list[str] = field(default_factory=lambda: list(DEFAULT_CONTROLLERS))
    strict: bool = False
    out: str = "controleval/run"
    concurrency: int = DEFAULT_CONCURRENCY
    executor: ExecutorOptions | None = None  #: None: local

    def __post_init__(self) -> None:
        self.controllers = [loop_controller_named(c).name for c in self.controllers]
        if not self.controllers:
            raise ConfigError("at least one controller family is needed")
        for name, value in (("trials", self.trials), ("max_iterations", self.max_iterations),
                            ("concurrency", self.concurrency)):  # fmt: skip
            if value < 1:
                raise ConfigError(f"{name} must be at least 1, got {value}")


class ControllerReport(BaseModel):
    kind: str
    params: dict[str, float]
    num: list[float]
    den: list[float]


class TaskOutcome(BaseModel):
    """One task and trial as ``--json`` and ``tasks.jsonl`` give it; ``success`` is the
    python-control judge's verdict on the final design, ``metrics`` and ``misses`` its."""

    model_config = ConfigDict(ser_json_inf_nan="null")
    model: str
    file: str
    id: int
    trial: int
    category: str
    controller: ControllerReport | None
    success: bool
    #: met (the judge agrees), unreachable (every family's search stalled short of the
    #: spec), not converged (an iteration limit ended a search), or rejected (the loop metrics
    #: met the spec, the judge did not)
    verdict: str
    metrics: dict[str, float | None]
    misses: list[dict[str, Any]] = Field(default_factory=list)
    iterations: int
    families: dict[str, str] = Field(default_factory=dict)  #: family -> how its search ended
    claimed_success: bool = False  #: a Terminator declared success the code did not find
    llm_calls: int = 0
    agent_calls: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    cost_usd: float = 0.0
    repairs: int = 0
    retries: int = 0
    errors: int = 0
    evaluations: int = 0
    wall_s: float = 0.0
    mcap: str = ""

    @property
    def key(self) -> tuple[str, str, int, int]:
        return (self.model, self.file, self.id, self.trial)


def plant_string(task: Task) -> str:
    """The task's plant as ``acjax simulate --plant`` takes it."""
    text = f"tf:{json.dumps(task.num)}/{json.dumps(task.den)}".replace(" ", "")
    return text + (f"@{task.tau:g}" if task.tau > 0 else "")


def task_path(out: str | Path, model: str, task: Task, trial: int) -> Path:
    return Path(out) / model / task.category / f"{task.id}-trial{trial}.mcap"


def _finite(metrics: dict[str, float]) -> dict[str, float | None]:
    return {k: (float(v) if math.isfinite(v) else None) for k, v in metrics.items()}


async def design_task(
    task: Task,
    *,
    trial: int,
    model: str,
    backend: AgentBackend,
    config: ControlEvalConfig,
    secrets: list[str] | None = None,
    path: str | Path | None = None,
) -> TaskOutcome:
    """Design ``task`` with the agent loop and judge the final design; the MCAP goes to
    ``path`` (default :func:`task_path`)."""
    started = time.monotonic()
    path = Path(path) if path is not None else task_path(config.out, model, task, trial)
    log = RunLog(path, secrets=secrets)
    stage: dict[str, str | None] = {"controller": None}
    scenario = f"{task.category}#{task.id}"

    def on_record(record: AgentCall) -> None:
        record.scenario, record.controller = scenario, stage["controller"]
        log.write(record)

    runner = AgentRunner(backend, on_record)
    spec = task.spec(strict=config.strict)
    critic, terminator = LoopCritic(), LoopTerminator()
    families: dict[str, str] = {}
    best: tuple[Attempt, LoopEvaluator] | None = None
    earlier: list[str] = []
    iterations = evaluations = 0
    claimed = False
    try:
        log.write(RunConfigRecord(plant=plant_string(task), model=model, seed=trial,
                                  controllers=config.controllers, samples=1,
                                  max_iterations=config.max_iterations,
                                  min_iterations=config.min_iterations, out=str(path),
                                  backend=backend.name))  # fmt: skip
        for name in config.controllers:
            controller = LOOP_CONTROLLERS[name]
            stage["controller"] = name
            # python-control builds the plant (and its Pade delay): off the event loop
            evaluator = await simulate_off_loop(LoopEvaluator, task, controller)
            ranges = evaluator.default_ranges()
            ctx = LoopContext(
                task=task, controller=controller, ranges=ranges,
                spec=spec, max_iterations=config.max_iterations,
                min_iterations=min(config.min_iterations, config.max_iterations), seed=trial,
                earlier=list(earlier),
            )  # fmt: skip
            actor = LoopActor(evaluator)
            ended = "not converged"
            for iteration in range(1, config.max_iterations + 1):
                ctx.iteration = iteration
                params, _ = await runner.ask(actor, ctx)
                values = np.array([[params[n] for n in controller.params]])
                row = await simulate_off_loop(evaluator, values)
                metrics = {k: float(v[0]) for k, v in row.items()}
                attempt = Attempt(
                    iteration=iteration, params=dict(params), metrics=metrics,
                    stable_fraction=1.0 if metrics["max_pole_real"] < 0 else 0.0,
                    score=float(loop_scores(row, spec)[0]),
                    strategy=ctx.feedback.strategy if ctx.feedback else "EXPLORE",
                )  # fmt: skip
                iterations += 1
                ctx.history.append(attempt)
                ctx.current = attempt
                log.write(Proposal(
                    scenario=scenario, controller=name, iteration=iteration,
                    params=attempt.params, metrics=metrics, stable_fraction=attempt.stable_fraction,
                    score=attempt.score, strategy=attempt.strategy, samples=1,
                    ranges={k: list(v) for k, v in ctx.ranges.items()},
                    line=f"#{iteration}/{config.max_iterations} | Type:{name} | "
                         f"{params_text(attempt.params)} | missed: "
                         + (", ".join(map(str, spec.misses(metrics))) or "none"),
                ))  # fmt: skip
                if spec.met(metrics):
                    ended = "met"
                    break
                feedback, _ = await runner.ask(critic, ctx)
                ctx.feedback = feedback
                decision, _ = await runner.ask(terminator, ctx)
                if decision.decision == "TERMINATE_SUCCESS":
                    claimed = True  # a claim the code has just refuted: go on
                    log.write(WorkflowEvent(event="terminator_overridden", scenario=scenario,
                                            controller=name, iteration=iteration,
                                            decision=decision.decision,
                                            reasoning=decision.reasoning))  # fmt: skip
                elif decision.decision == "TERMINATE_REDESIGN":
                    ended = "stalled"
                    break
            evaluations += evaluator.calls
            families[name] = ended
            top = best_k(ctx.history, 1)[0]
            if best is None or top.score < best[0].score:
                best = (top, evaluator)
            log.write(
                WorkflowEvent(
                    event="scenario_verdict",
                    scenario=scenario,
                    controller=name,
                    iteration=ctx.iteration,
                    verdict=ended,
                    params=top.params,
                    misses=[m.model_dump() for m in spec.misses(top.metrics)],
                )
            )
            if ended == "met":
                break
            missed = ", ".join(map(str, spec.misses(top.metrics)))
            earlier.append(f"{name}: best {params_text(top.params)}; missed {missed}")
        assert best is not None
        attempt, evaluator = best
        num, den = await simulate_off_loop(evaluator.transfer_function, attempt.params)
        judgement = await simulate_off_loop(judge, task, num, den, strict=config.strict)
        if judgement.success:
            verdict = "met"
        elif spec.met(attempt.metrics):
            verdict = "rejected"
        elif all(v == "stalled" for v in families.values()):
            verdict = "unreachable"
        else:
            verdict = "not converged"
        outcome = TaskOutcome(
            model=model, file=task.file, id=task.id, trial=trial, category=task.category,
            controller=ControllerReport(kind=evaluator.controller.name, params=attempt.params,
                                        num=num, den=den),
            success=judgement.success, verdict=verdict, metrics=_finite(judgement.metrics),
            misses=[m.model_dump() for m in judgement.misses], iterations=iterations,
            families=families, claimed_success=claimed,
            **runner.usage(), evaluations=evaluations,
            wall_s=round(time.monotonic() - started, 3), mcap=str(path),
        )  # fmt: skip
        log.write(WorkflowEvent(event="termination", scenario=scenario,
                                controller=evaluator.controller.name, verdict=verdict,
                                params=attempt.params, misses=outcome.misses,
                                declared_success=claimed))  # fmt: skip
        return outcome
    finally:
        log.close()


def read_results(out: str | Path) -> dict[tuple, TaskOutcome]:
    """The finished tasks recorded under ``out`` (a line cut off by a crash is skipped)."""
    path = Path(out) / RESULTS
    done: dict[tuple, TaskOutcome] = {}
    if not path.exists():
        return done
    for line in path.read_text().splitlines():
        try:
            outcome = TaskOutcome.model_validate_json(line)
        except ValueError:
            continue
        done[outcome.key] = outcome
    return done


def summarize(outcomes: list[TaskOutcome]) -> dict[str, dict]:
    """Per model: per category and overall, ControlAgent's ASR (the mean over trials of the
    fraction of tasks solved) and AgSR (the fraction solved in at least one trial), with the
    mean iterations, LLM calls, tokens and wall time per task and trial, and the total cost."""
    by_model: dict[str, list[TaskOutcome]] = defaultdict(list)
    for o in outcomes:
        by_model[o.model].append(o)
    out = {}
    for model, rows in by_model.items():
        groups: dict[str, list[TaskOutcome]] = defaultdict(list)
        for o in rows:
            groups[o.category].append(o)
        out[model] = {
            "categories": {c: _stats(g) for c, g in sorted(groups.items())},
            "overall": _stats(rows),
        }
    return out


def _stats(rows: list[TaskOutcome]) -> dict:
    trials = sorted({o.trial for o in rows})
    tasks = sorted({(o.file, o.id) for o in rows})
    per_trial = [np.mean([o.success for o in rows if o.trial == t]) for t in trials]
    solved = {(o.file, o.id) for o in rows if o.success}
    verdicts: dict[str, int] = defaultdict(int)
    for o in rows:
        verdicts[o.verdict] += 1
    return {
        "tasks": len(tasks),
        "trials": len(trials),
        "asr": round(float(np.mean(per_trial)), 4),
        "agsr": round(len(solved) / len(tasks), 4),
        "iterations": round(float(np.mean([o.iterations for o in rows])), 3),
        "llm_calls": round(float(np.mean([o.llm_calls for o in rows])), 3),
        "tokens": round(float(np.mean([o.prompt_tokens + o.completion_tokens for o in rows])), 1),
        "cost_usd": round(float(sum(o.cost_usd for o in rows)), 6),
        "wall_s": round(float(np.mean([o.wall_s for o in rows])), 3),
        "verdicts": dict(verdicts),
    }


def summary_table(summary: dict[str, dict]) -> str:
    """The per-category table of every model (Markdown)."""
    lines = []
    for model, s in summary.items():
        lines += [
            f"### {model}",
            "",
            "| category | tasks | trials | ASR | AgSR | iterations | LLM calls | tokens | "
            "cost $ | wall s/task |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for name, c in [*s["categories"].items(), ("**overall**", s["overall"])]:
            lines.append(
                f"| {name} | {c['tasks']} | {c['trials']} | {c['asr']:.1%} | {c['agsr']:.1%} | "
                f"{c['iterations']:.2f} | {c['llm_calls']:.1f} | {c['tokens']:.0f} | "
                f"{c['cost_usd']:.4f} | {c['wall_s']:.2f} |"
            )
        lines.append("")
    return "\n".join(lines)


def write_outputs(out: str | Path, outcomes: list[TaskOutcome], summary: dict, wall_s: float):
    """``tasks.csv`` (one row per task and trial) and ``summary.md``."""
    out = Path(out)
    metric_names = sorted({k for o in outcomes for k in o.metrics})
    with open(out / "tasks.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["model", "file", "id", "trial", "category", "success", "verdict",
                    "controller", "params", "num", "den", "iterations", "llm_calls", "tokens",
                    "cost_usd", "wall_s", "misses", *metric_names, "mcap"])  # fmt: skip
        for o in sorted(outcomes, key=lambda o: o.key):
            c = o.controller
            w.writerow([
                o.model, o.file, o.id, o.trial, o.category, o.success, o.verdict,
                c.kind if c else "", json.dumps(c.params) if c else "",
                json.dumps(c.num) if c else "", json.dumps(c.den) if c else "",
                o.iterations, o.llm_calls, o.prompt_tokens + o.completion_tokens,
                o.cost_usd, o.wall_s,
                "; ".join(f"{m['metric']} {m['relation']} {m['limit']:g}" for m in o.misses),
                *[o.metrics.get(k) for k in metric_names], o.mcap,
            ])  # fmt: skip
    failed = [o for o in outcomes if not o.success]
    text = [
        "# ControlEval",
        "",
        f"{len(outcomes)} task runs, {wall_s:.1f} s of wall time for this invocation. "
        "Success is the python-control judge's verdict on each final design.",
        "",
        summary_table(summary),
    ]
    if failed:
        text += ["## Not solved", "", "| model | task | trial | verdict | missed |",
                 "|---|---|---:|---|---|"]  # fmt: skip
        for o in sorted(failed, key=lambda o: o.key):
            missed = "; ".join(f"{m['metric']} {m['value']:.4g} (needs {m['relation']} "
                               f"{m['limit']:.4g})" for m in o.misses)  # fmt: skip
            text.append(f"| {o.model} | {o.category}#{o.id} | {o.trial} | {o.verdict} | "
                        f"{missed} |")  # fmt: skip
    (out / "summary.md").write_text("\n".join(text) + "\n")


async def run_controleval(
    config: ControlEvalConfig, *, transport=None, show_progress: bool = True
) -> dict:
    """Design (or resume) every task, trial and model; returns ``{"tasks": [...],
    "summary": {model: {"categories", "overall"}}, "wall_s"}``."""
    from orchestrator._models import load_models

    known = {"builtin", *load_models(config.models_file)}
    unknown = [m for m in config.models if m not in known]
    if unknown:
        raise ConfigError(f"unknown model {unknown[0]!r}; valid: {', '.join(sorted(known))}")
    tasks = load_tasks(config.paths, categories=config.categories, ids=config.ids)
    if not tasks:
        raise ConfigError("no task matches the --categories / --ids given")
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    done = read_results(out)
    results_file = open(out / RESULTS, "a")  # noqa: SIM115
    jobs = [(m, t, k) for m in config.models for t in tasks for k in range(config.trials)]
    outcomes: dict[tuple, TaskOutcome] = {}
    executor = make_executor(config.executor, models_file=config.models_file,
                             transport=transport)  # fmt: skip
    semaphores = {m: asyncio.Semaphore(config.concurrency) for m in config.models}
    progress = {"done": 0, "solved": 0, "failed": 0, "shown": 0.0}
    started = time.monotonic()

    def show(final: bool = False) -> None:
        now = time.monotonic()
        if not show_progress or (not final and now - progress["shown"] < PROGRESS_INTERVAL_S):
            return
        progress["shown"] = now
        sys.stderr.write(
            f"controleval: {progress['done']}/{len(jobs)} task runs done, "
            f"{progress['solved']} solved, {progress['failed']} errors, "
            f"{now - started:.1f} s\n"
        )
        sys.stderr.flush()

    async def one(model: str, task: Task, trial: int) -> None:
        key = (model, task.file, task.id, trial)
        if key in done:
            outcomes[key] = done[key]
        else:
            async with semaphores[model]:
                try:
                    outcome = await executor.design_task(
                        task, trial=trial, model=model, config=config
                    )
                except Exception as exc:  # one failed task never stops the others
                    progress["failed"] += 1
                    sys.stderr.write(f"controleval: {model} {task.category}#{task.id} trial "
                                     f"{trial}: {type(exc).__name__}: {exc}\n")  # fmt: skip
                    return
                results_file.write(outcome.model_dump_json() + "\n")
                results_file.flush()
                outcomes[key] = outcome
        progress["done"] += 1
        progress["solved"] += outcomes[key].success
        show()

    try:
        await asyncio.gather(*(one(*job) for job in jobs))
    finally:
        results_file.close()
        await executor.aclose()
    wall = time.monotonic() - started
    show(final=True)
    ordered = [outcomes[k] for k in sorted(outcomes)]
    summary = summarize(ordered)
    write_outputs(out, ordered, summary, wall)
    return {"tasks": ordered, "summary": summary, "wall_s": round(wall, 3)}


def json_result(result: dict) -> dict:
    """The ``--json`` object: ``tasks``, and ``categories`` / ``overall`` (of the one model,
    or keyed by model when there are several)."""
    summary = result["summary"]
    tasks = [
        o.model_dump(
            mode="json",
            include={
                "model",
                "file",
                "id",
                "trial",
                "category",
                "controller",
                "success",
                "verdict",
                "metrics",
                "misses",
                "iterations",
                "llm_calls",
                "prompt_tokens",
                "completion_tokens",
                "cost_usd",
                "wall_s",
                "mcap",
            },
        )  # fmt: skip
        for o in result["tasks"]
    ]
    if len(summary) == 1:
        (only,) = summary.values()
        categories, overall = only["categories"], only["overall"]
    else:
        categories = {m: s["categories"] for m, s in summary.items()}
        overall = {m: s["overall"] for m, s in summary.items()}
    return {"tasks": tasks, "categories": categories, "overall": overall,
            "wall_s": result["wall_s"]}  # fmt: skip


def is_controleval_dir(source: str | Path) -> bool:
    return (Path(source) / RESULTS).is_file()


def write_controleval_report(source: str | Path, out: str | Path | None = None) -> dict:
    """Tables of a ControlEval study from its ``tasks.jsonl``: ``summary.md`` and
    ``tasks.csv`` under ``out`` (default SOURCE/report); every model's per-category ASR and
    AgSR side by side."""
    outcomes = sorted(read_results(source).values(), key=lambda o: o.key)
    if not outcomes:
        raise ConfigError(f"no finished ControlEval task in {Path(source) / RESULTS}")
    out = Path(out) if out else Path(source) / "report"
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(outcomes)
    write_outputs(out, outcomes, summary, wall_s=sum(o.wall_s for o in outcomes))
    return {"markdown": out / "summary.md", "csv": out / "tasks.csv"}
