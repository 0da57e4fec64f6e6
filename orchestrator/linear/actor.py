"""The Actor of a loop design (a ControlEval task): proposes the parameters of a PI, PID or
lead-lag controller for a transfer-function plant."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import Any, ClassVar, final

import numpy as np

from orchestrator import timing
from orchestrator.agents.agent import Agent, critic_strategy
from orchestrator.agents.analysis import Attempt, best_k, loop_scores
from orchestrator.agents.cma import cma_refine, proposal_in_ranges, strategy_sigma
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
from orchestrator.linear.context import (
    LoopContext,
    history_text,
    messages,
    ranges_text,
    system_fields,
)

#: The builtin Actor's first screen: this many log-spaced values per parameter (the first
#: parameter, the one that sets the crossover, most finely), all combinations in one call
SCREEN_POINTS = {1: (64,), 2: (24, 16), 3: (24, 4, 6)}
#: After the screen, CMA-ES refines around the best candidate from this step (unit-cube
#: coordinates of the log ranges) ...
REFINE_SIGMA = 0.1
#: ... and later iterations exploit with a step shrinking from this one
EXPLOIT_SIGMA_START = 0.08

BatchEvaluator = Callable[[np.ndarray], dict[str, np.ndarray]]


def to_unit(params: dict[str, float], ranges: Ranges) -> np.ndarray:
    """Parameters -> the unit cube of their log ranges (every loop parameter is positive)."""
    return np.array(
        [math.log(params[n] / lo) / math.log(hi / lo) if hi > lo else 0.5
         for n, (lo, hi) in ranges.items()]
    )  # fmt: skip


def from_unit(units: np.ndarray, ranges: Ranges) -> np.ndarray:
    """[P, n] unit-cube points -> parameter values [P, n] (log-spaced in each range)."""
    lo = np.array([r[0] for r in ranges.values()])
    hi = np.array([r[1] for r in ranges.values()])
    return lo * (hi / lo) ** np.clip(units, 0.0, 1.0)


def screen(n: int) -> np.ndarray:
    """The first screen's unit-cube points: a full grid, cell-centred."""
    counts = SCREEN_POINTS.get(n, (4,) * n)
    axes = [(np.arange(c) + 0.5) / c for c in counts]
    return np.array(list(itertools.product(*axes)))


@final
class LoopActor(Agent[LoopContext, Params]):
    """``evaluator``: the builtin policy screens its candidates with it (batched metrics of
    ``[P, n]`` parameter values); an LLM Actor's proposals are judged by the design loop."""

    role: ClassVar[str] = "actor"

    def __init__(self, evaluator: BatchEvaluator) -> None:
        self.evaluator = evaluator

    def messages(self, ctx: LoopContext) -> list[dict]:
        earlier = (
            "Controllers tried before this one, without meeting every requirement:\n"
            + "\n".join(f"- {line}" for line in ctx.earlier)
            + "\n"
            if ctx.earlier
            else ""
        )
        user = {
            "earlier_block": earlier,
            "parameter_constraints": ranges_text(ctx.ranges),
            "history_block": history_text(ctx),
            "feedback_block": feedback_text(ctx.feedback),
            "json_format": answer_format(ctx.ranges),
        }
        return messages("actor", system_fields(ctx), user)

    def schema(self, ctx: LoopContext) -> dict:
        return params_schema(ctx.ranges)

    def validate(self, data: Any, ctx: LoopContext) -> Params:
        return check_params(data, ctx.ranges)

    def fallback(self, ctx: LoopContext, error: str, data: Any) -> Params:
        """The last answer clipped into the ranges if it was numeric, else the best design so
        far, else the ranges' geometric midpoints."""
        clipped = clip_params(data, ctx.ranges)
        if clipped is not None:
            return clipped
        inside = [a for a in ctx.history if in_ranges(a.params, ctx.ranges)]
        if inside:
            return dict(best_k(inside, 1)[0].params)
        return {n: math.sqrt(lo * hi) for n, (lo, hi) in ctx.ranges.items()}

    async def builtin_answer(self, ctx: LoopContext) -> dict:
        return await simulate_off_loop(self.policy, ctx)

    def scores(self, units: np.ndarray, ctx: LoopContext) -> np.ndarray:
        """:func:`loop_scores` of the unit-cube points ``units`` in ``ctx``'s ranges, against
        its spec."""
        with timing.phase("loop_metrics"):
            metrics = self.evaluator(from_unit(units, ctx.ranges))
        return loop_scores(metrics, ctx.spec, window=ctx.task.step_window)

    def policy(self, ctx: LoopContext) -> dict:
        """With no history: a log-spaced grid over the whole ranges in one batched call,
        then CMA-ES from its best candidate (step ``REFINE_SIGMA``); after that, CMA-ES
        around the best design so far, wide on EXPLORE, shrinking on EXPLOIT. Every batch is
        one call of the JAX loop metrics, scored by :func:`loop_scores` (a met design
        farthest inside its bounds wins). Seeded by the run's seed and the iteration."""
        ranges = ctx.ranges
        strategy = critic_strategy(ctx)
        inside = [a for a in ctx.history if in_ranges(a.params, ranges)]
        best: Attempt | None = best_k(inside, 1)[0] if inside else None
        evaluations = 0
        if best is None:
            grid = screen(len(ranges))
            grid_scores = self.scores(grid, ctx)
            evaluations += len(grid)
            i = int(np.argmin(grid_scores))
            centre, centre_score, sigma = grid[i], float(grid_scores[i]), REFINE_SIGMA
        else:
            centre, centre_score = to_unit(best.params, ranges), best.score
            sigma = strategy_sigma(strategy, EXPLOIT_SIGMA_START, ctx.iteration,
                                   ctx.max_iterations)  # fmt: skip
        found, chosen_score, n = cma_refine(
            centre, centre_score, sigma, lambda units: self.scores(units, ctx),
            seed=(ctx.seed, ctx.iteration, 29),
        )  # fmt: skip
        evaluations += n
        chosen = centre if found is None else found
        values = from_unit(np.asarray(chosen)[None, :], ranges)[0]
        proposal = proposal_in_ranges(dict(zip(ranges, values, strict=True)), ranges)
        reasoning = (
            f"Builtin actor: {evaluations} candidates judged by the batched loop metrics "
            f"({'grid screen, then ' if best is None else ''}CMA-ES, {strategy}, step "
            f"{sigma:.3f} of each log range); propose the best (score {chosen_score:.4f})."
        )
        return {**proposal, "reasoning": reasoning}
