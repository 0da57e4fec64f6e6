"""The Terminator of a loop design (a ControlEval task): after an iteration whose design
misses a requirement, continue with this controller or give it up for the next one."""

from __future__ import annotations

from typing import final

from orchestrator.agents.agent import critic_strategy
from orchestrator.agents.analysis import best_k
from orchestrator.agents.terminator import TerminatorBase
from orchestrator.linear.context import (
    LoopContext,
    history_text,
    messages,
    metric_lines,
    params_text,
    system_fields,
)

#: The search has stalled when the best score has not improved over this many iterations.
STALLED_ITERATIONS = 2


def stalled(ctx: LoopContext) -> bool:
    """The best design is as good as it was ``STALLED_ITERATIONS`` iterations ago."""
    if len(ctx.history) <= STALLED_ITERATIONS:
        return False
    before = best_k(ctx.history[:-STALLED_ITERATIONS], 1)[0].score
    return best_k(ctx.history, 1)[0].score >= before


@final
class LoopTerminator(TerminatorBase[LoopContext]):
    """The loop design's Terminator: gives a controller family up when its search stalls."""
    def messages(self, ctx: LoopContext) -> list[dict]:
        assert ctx.current is not None
        user = {
            "iteration": ctx.iteration,
            "max_iterations": ctx.max_iterations,
            "min_iterations": ctx.min_iterations,
            "current_parameters": params_text(ctx.current.params),
            "computed_metrics": metric_lines(ctx.current, ctx.spec),
            "critic_strategy": critic_strategy(ctx),
            "history_block": history_text(ctx),
        }
        return messages("terminator", system_fields(ctx), user)

    def policy(self, ctx: LoopContext) -> dict:
        """CONTINUE until ``min_iterations``; then TERMINATE_REDESIGN once the search has
        :func:`stalled`, else CONTINUE. (Success is never the Terminator's to declare here:
        the design loop stops when the code finds every requirement met.)"""
        if ctx.iteration < ctx.min_iterations:
            return self.answer("CONTINUE", f"iteration {ctx.iteration} < minimum "
                           f"{ctx.min_iterations}", "keep searching")  # fmt: skip
        if stalled(ctx):
            return self.answer(
                "TERMINATE_REDESIGN",
                f"the best design has not improved over {STALLED_ITERATIONS} iterations",
                "try the next controller structure",
            )
        return self.answer("CONTINUE", "the search is still improving", "refine around the best")

