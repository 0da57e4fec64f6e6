"""The Actor: proposes the controller parameters of the next iteration."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Protocol, final

import numpy as np

from orchestrator.agents.agent import Agent, critic_strategy
from orchestrator.agents.analysis import Attempt, best_k
from orchestrator.agents.cma import (
    EXPLORE_SIGMA,
    LADDER_GENERATIONS,
    cma_refine,
    population_for,
    proposal_in_ranges,
    strategy_sigma,
)
from orchestrator.agents.offload import simulate_off_loop
from orchestrator.agents.params import (
    Params,
    Ranges,
    answer_format,
    check_params,
    clip_params,
    feedback_text,
    in_ranges,
    params_schema,
)
from orchestrator.paper.context import (
    TREND_METRICS,
    PromptContext,
    arrow,
    best_block,
    controller_details,
    messages,
    num,
    stable_text,
    system_fields,
    window,
)

#: The first step of an EXPLOIT iteration (of each range; it shrinks with the iterations)
EXPLOIT_SIGMA_START = 0.15


class Evaluator(Protocol):
    """Judges candidate parameter sets by the run's Monte Carlo (one call for all)."""

    def __call__(self, candidates: Sequence[Params]) -> list[Attempt]: ...


def _to_unit(params: Mapping[str, float], ranges: Ranges) -> np.ndarray:
    return np.array([(params[n] - lo) / (hi - lo) for n, (lo, hi) in ranges.items()])


def _from_unit(u: np.ndarray, ranges: Ranges) -> Params:
    return {
        n: float(lo + ui * (hi - lo)) for ui, (n, (lo, hi)) in zip(u, ranges.items(), strict=True)
    }


@final
class Actor(Agent[PromptContext, Params]):
    """``evaluator``: the builtin policy screens its candidates with it (an LLM Actor's
    proposals are judged by the workflow)."""

    role: ClassVar[str] = "actor"

    def __init__(self, evaluator: Evaluator) -> None:
        self.evaluator = evaluator

    def messages(self, ctx: PromptContext) -> list[dict]:
        hist = window(ctx)
        if hist:
            lines = [f"RECENT PERFORMANCE HISTORY ({len(hist)} attempts):", "Parameter Trends:"]
            for name in hist[-1].params:
                lines.append(f"- {name}: " + arrow([num(a.params[name]) for a in hist]))
            lines += ["", "Performance Trends:"]
            for name in TREND_METRICS:
                label = name.replace("_", " ").title()
                if name == "stable":
                    values = [stable_text(a.stable_fraction, ctx.samples) for a in hist]
                elif "crossings" in name:
                    values = [f"{a.metrics[name]:.0f}" for a in hist]
                else:
                    digits = 2 if name == "settling_time" else 4
                    values = [num(a.metrics[name], digits) for a in hist]
                lines.append(f"- {label}: " + arrow(values))
            history_block = "\n".join(lines) + "\n"
        else:
            history_block = ""
        feedback_block = feedback_text(ctx.feedback)
        json_format = answer_format(ctx.ranges)
        user = {
            "controller_details": controller_details(ctx.plant, ctx.controller, ctx.problem,
                                                     ctx.anti_windup, ctx.sample_time,
                                                     ctx.compute_delay),
            "parameter_constraints": "\n".join(
                f"- {n}: [{lo:.4f}, {hi:.4f}]" for n, (lo, hi) in ctx.ranges.items()
            ),
            "history_block": history_block,
            "feedback_block": feedback_block,
            "best_block": best_block(ctx) if ctx.history else "",
            "juror_block": f"JUROR'S NOTE:\n{ctx.juror_note}\n" if ctx.juror_note else "",
            "json_format": json_format,
        }
        return messages(self.role, system_fields(ctx), user)

    def schema(self, ctx: PromptContext) -> dict:
        return params_schema(ctx.ranges)

    def validate(self, data: Any, ctx: PromptContext) -> Params:
        """``{"Kp": 12.5, "reasoning": ...}`` -> the parameters, each finite and in range."""
        return check_params(data, ctx.ranges)

    def fallback(self, ctx: PromptContext, error: str, data: Any) -> Params:
        """The last answer clipped into the ranges if it was numeric, else the last proposal
        that lies in the ranges, else the ranges' midpoints."""
        clipped = clip_params(data, ctx.ranges)
        if clipped is not None:
            return clipped
        for previous in reversed(ctx.history):
            if in_ranges(previous.params, ctx.ranges):
                return dict(previous.params)
        return {n: (lo + hi) / 2 for n, (lo, hi) in ctx.ranges.items()}

    async def builtin_answer(self, ctx: PromptContext) -> dict:
        return await simulate_off_loop(self.policy, ctx)

    def policy(self, ctx: PromptContext) -> dict:
        """CMA-ES (``cma``) on the Monte Carlo score, warm-started from the best design so far
        (or ``ctx.start``, else the middle of the ranges), that follows the Critic: EXPLORE
        starts with a step of 0.3 of each range, EXPLOIT with one that shrinks with the
        iterations. Each of its ``LADDER_GENERATIONS`` generations, as many candidates as
        CMA-ES's default for the number of parameters
        (:func:`~orchestrator.agents.cma.population_for`), is judged in one Monte Carlo
        call; the best candidate seen is proposed. A pure function of the run state
        (seeded by the run's seed, the iteration and the round), so a resumed run proposes
        what an uninterrupted one would."""
        ranges = ctx.ranges
        strategy = critic_strategy(ctx)
        inside = [a for a in ctx.history if in_ranges(a.params, ranges)]
        best = best_k(inside, 1)[0] if inside else None
        if best is not None:
            centre = _to_unit(best.params, ranges)
        elif ctx.start is not None and in_ranges(ctx.start, ranges):
            centre = _to_unit(ctx.start, ranges)
        else:
            centre = np.full(len(ranges), 0.5)
        sigma = EXPLORE_SIGMA
        if best is not None:
            sigma = strategy_sigma(strategy, EXPLOIT_SIGMA_START, ctx.iteration,
                                   ctx.max_iterations)  # fmt: skip

        def scores_of(units: np.ndarray) -> list[float]:
            return [r.score for r in self.evaluator([_from_unit(u, ranges) for u in units])]

        # the best so far stays the proposal unless something beats it
        found, chosen_score, evaluations = cma_refine(
            centre, best.score if best is not None else math.inf, sigma, scores_of,
            seed=(ctx.seed, ctx.iteration, ctx.reconsiderations, 17),
            population=population_for(len(ranges)), generations=LADDER_GENERATIONS,
        )  # fmt: skip
        reasoning = (
            f"Builtin actor: CMA-ES ({strategy}, initial step {sigma:.3f} of each range), "
            f"{evaluations} candidates judged by the Monte Carlo simulator; propose the best "
            f"(score {chosen_score:.4f})."
        )
        if found is not None:
            chosen = _from_unit(found, ranges)
        else:
            chosen = dict(best.params) if best is not None else _from_unit(centre, ranges)
        proposal = proposal_in_ranges(chosen, ranges)
        return {**proposal, "reasoning": reasoning}
