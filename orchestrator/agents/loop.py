"""The one design loop: Actor -> evaluate -> Critic -> Terminator, for every agent family.
A paper scenario and a ControlEval task differ only in the :class:`SearchProblem` they give
it (the agents, the evaluator, the stopping policy and the text of a proposal)."""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any, Generic, Literal

from orchestrator.agents.agent import Agent, Context, critic_strategy
from orchestrator.agents.analysis import ANALYSIS_WINDOW, Attempt, best_k, parameter_convergence
from orchestrator.agents.answers import CriticAnswer, TerminatorAnswer
from orchestrator.agents.params import Params
from orchestrator.agents.runner import AgentRunner
from orchestrator.log.schema import Proposal, WorkflowEvent

#: How a search round ends: the spec met (a problem that stops there), the Terminator's
#: decision, the proposals converged on a design that misses the spec, or the iteration limit
Ending = Literal["MET", "TERMINATE_SUCCESS", "TERMINATE_REDESIGN", "CONVERGED", "MAX_ITERATIONS"]


@dataclass(frozen=True)
class StopPolicy:
    """When a round stops besides its iteration limit and converged proposals.

    ``until_met``: the code checks the spec after each evaluation and stops as soon as it is
    met; a Terminator's TERMINATE_SUCCESS on a design that misses it is a claim the code has
    refuted, logged as overridden, and the search goes on (ControlEval). Otherwise the
    Terminator ends the round (success or redesign) once ``min_iterations`` have run and the
    code judges the result afterwards (the paper's Algorithm 1). Either way a Terminator that
    stops before ``min_iterations`` is overridden."""

    until_met: bool = False


@dataclass
class SearchProblem(Generic[Context]):
    """One round of a search: who answers, how a proposal is judged, when to stop.

    ``evaluate``: a proposal -> its :class:`Attempt` (awaited: it runs off the event loop);
    ``line``: the one-line text of an attempt (the Proposal record's ``line``, and the
    progress line); ``scenario`` and ``controller`` label the records."""

    scenario: str
    controller: str
    actor: Agent[Context, Params]
    critic: Agent[Context, CriticAnswer]
    terminator: Agent[Context, TerminatorAnswer]
    evaluate: Callable[[Params], Awaitable[Attempt]]
    line: Callable[[Attempt, Context], str]
    policy: StopPolicy = StopPolicy()
    samples: int = 1
    round: int = 0


@dataclass
class SearchEnd:
    """How a round ended and whether a Terminator declared success (a claim: the spec is
    judged by code)."""

    ending: Ending
    declared_success: bool = False


def proposals_converged(attempts: list[Attempt]) -> bool:
    """Whether the proposals of a full analysis window stopped moving (mean parameter change
    within the Terminator's 5 %)."""
    return len(attempts) >= ANALYSIS_WINDOW and bool(
        parameter_convergence(attempts[-ANALYSIS_WINDOW:])["converged"]
    )


async def search(
    problem: SearchProblem[Context],
    ctx: Context,
    runner: AgentRunner,
    write: Callable[[Any], None],
    *,
    progress: Callable[[str], None] | None = None,
) -> SearchEnd:
    """Run one round on ``ctx`` (its history grows by one attempt an iteration); every
    proposal and decision is written through ``write`` as Proposal and WorkflowEvent
    records."""
    declared = False

    def event(kind: str, **data) -> None:
        write(WorkflowEvent(event=kind, scenario=problem.scenario,
                            controller=problem.controller, **data))  # fmt: skip

    for iteration in range(1, ctx.max_iterations + 1):
        ctx.iteration = iteration
        ctx.current = None
        ranges = {k: list(v) for k, v in ctx.ranges.items()}
        params, _ = await runner.ask(problem.actor, ctx)
        attempt = await problem.evaluate(params)
        attempt.iteration = iteration
        attempt.strategy = critic_strategy(ctx)  # proposed under; the Critic's replaces it
        ctx.history.append(attempt)
        ctx.current = attempt
        met = ctx.spec.met(attempt.metrics)
        if not (met and problem.policy.until_met):
            feedback, _ = await runner.ask(problem.critic, ctx)
            attempt.strategy = feedback.strategy
            ctx.feedback = feedback
        line = problem.line(attempt, ctx)
        if progress is not None:
            progress(f"[{problem.scenario} {problem.controller}] {line}")
        write(Proposal(
            scenario=problem.scenario, controller=problem.controller, iteration=iteration,
            round=problem.round, params=attempt.params, metrics=attempt.metrics,
            stable_fraction=attempt.stable_fraction, score=attempt.score,
            strategy=attempt.strategy, ranges=ranges, line=line, samples=problem.samples,
        ))  # fmt: skip
        if met and problem.policy.until_met:
            event("termination", decision="MET", iteration=iteration,
                  reasoning="the spec is met")  # fmt: skip
            return SearchEnd("MET", declared)
        answer, _ = await runner.ask(problem.terminator, ctx)
        decision = answer.decision
        if decision != "CONTINUE" and iteration < ctx.min_iterations:
            event("terminator_overridden", iteration=iteration, decision=decision,
                  reason="below the minimum iterations", reasoning=answer.reasoning)  # fmt: skip
            decision = "CONTINUE"
        elif decision == "TERMINATE_SUCCESS" and problem.policy.until_met:
            declared = True  # a claim the code has just refuted: go on
            event("terminator_overridden", iteration=iteration, decision=decision,
                  reason="the spec is not met", reasoning=answer.reasoning)  # fmt: skip
            decision = "CONTINUE"
        if decision in ("TERMINATE_SUCCESS", "TERMINATE_REDESIGN"):
            event("termination", decision=decision, iteration=iteration,
                  reasoning=answer.reasoning)  # fmt: skip
            return SearchEnd(decision, declared or decision == "TERMINATE_SUCCESS")
        if iteration >= ctx.min_iterations and proposals_converged(ctx.history):
            if not ctx.spec.met(best_k(ctx.history, 1)[0].metrics):
                # the proposals stopped moving and still miss the spec: more iterations of
                # the same round would propose the same design (the Critic keeps an unstable
                # search exploring, so the Terminator alone would not stop it)
                event("termination", decision="CONVERGED", iteration=iteration,
                      reasoning="the proposals converged and the best design misses the spec")
                return SearchEnd("CONVERGED", declared)
    event("termination", decision="MAX_ITERATIONS", iteration=ctx.max_iterations)
    return SearchEnd("MAX_ITERATIONS", declared)
