"""The Terminator: decides after each iteration whether to continue, stop with success or
stop for a redesign, by the paper's DECISION CRITERIA."""

from __future__ import annotations

import json
from typing import final

from orchestrator.agents.agent import critic_strategy
from orchestrator.agents.analysis import (
    improvement_analysis,
    parameter_convergence,
    success_spec,
)
from orchestrator.agents.terminator import TerminatorBase
from orchestrator.paper.context import (
    PromptContext,
    messages,
    num,
    spec_metric_lines,
    stable_text,
    trend,
    window,
)

#: "MSE improvement < 5 %" over the window: the search has stalled
STALLED_PERCENT = 5.0
#: a parameter still moving by more than this (mean % per step) is not converged
MOVING_PERCENT = 20.0


def analyses(ctx: PromptContext) -> tuple[dict, dict]:
    """The IMPROVEMENT and PARAMETER CONVERGENCE analyses over the prompt's window."""
    win = window(ctx)
    return improvement_analysis(win), parameter_convergence(win)


@final
class Terminator(TerminatorBase[PromptContext]):
    """The paper's Terminator: applies its DECISION CRITERIA to end or continue a scenario's
    search."""
    def messages(self, ctx: PromptContext) -> list[dict]:
        assert ctx.current is not None
        m, spec = ctx.current.metrics, ctx.spec
        t_mse, t_ts, t_os = (spec.upper(n) for n in ("mse", "settling_time", "overshoot"))

        def met(value: float, target: float) -> str:
            return "SUCCESS" if value <= target else "NOT YET"

        current = "\n".join(
            [
                f"- MSE: {m['mse']:.6f} ({met(m['mse'], t_mse)})",
                f"- Settling time: {num(m['settling_time'], 2)}s ({met(m['settling_time'], t_ts)})",
                f"- Overshoot: {num(m['overshoot'])} ({met(m['overshoot'], t_os)})",
                f"- System stable: {stable_text(ctx.current.stable_fraction, ctx.samples)}",
                f"- Zero crossings: {m['zero_crossings']:.0f} (Lower is better - indicates "
                "fewer oscillations)",
                f"- Control effort: {num(m['control_effort'])} (Lower is better - indicates "
                "efficient control)",
                f"- Control zero crossings: {m['control_zero_crossings']:.0f} (Lower is better "
                "- indicates smoother control)",
                *spec_metric_lines(ctx.current, spec, True),
            ]
        )
        improvement, convergence = analyses(ctx)
        user = {
            "system_description": ctx.plant.description,
            "iteration": ctx.iteration,
            "max_iterations": ctx.max_iterations,
            "controller": ctx.controller,
            "min_iterations": ctx.min_iterations,
            "target_mse": f"{t_mse:.6f}",
            "target_ts": f"{t_ts:.2f}s",
            "target_os": f"{t_os:.4f}",
            "target_mse_short": f"{t_mse:g}",
            "target_ts_short": f"{t_ts:g}",
            "target_os_short": f"{t_os:g}",
            "samples": ctx.samples,
            "current_metrics": current,
            "critic_strategy": critic_strategy(ctx),
            "trend_block": trend(window(ctx), "TREND FROM PREVIOUS"),
            "improvement_analysis": json.dumps(improvement, indent=2),
            "convergence_analysis": json.dumps(convergence, indent=2),
        }
        return messages(self.role, {}, user)

    def policy(self, ctx: PromptContext) -> dict:
        """The paper's DECISION CRITERIA, applied literally."""
        a = ctx.current
        assert a is not None
        strategy = critic_strategy(ctx)
        improvement, convergence = analyses(ctx)
        misses = success_spec(ctx.spec).misses(a.metrics)
        # a redesign is for targets (and zero crossings) missed, not for instability: an
        # unstable design is still being explored
        unmet = [m for m in misses if m.metric != "stable"]
        if ctx.iteration < ctx.min_iterations:
            return self.answer("CONTINUE", f"iteration {ctx.iteration} < minimum "
                           f"{ctx.min_iterations}", "keep searching")  # fmt: skip
        if strategy != "EXPLOIT":
            return self.answer("CONTINUE", f"critic strategy is {strategy}", "keep exploring")
        if not misses and convergence["converged"]:
            return self.answer(
                "TERMINATE_SUCCESS",
                "all targets met, zero crossings <= 5, parameters converged (max change "
                f"{convergence['max_change_percent']:.2f}% <= 5%)",
                "",
            )
        stalled = improvement["mse_change"] < STALLED_PERCENT
        moving = convergence["max_change_percent"] > MOVING_PERCENT
        if (unmet or moving) and stalled and len(ctx.history) >= 2:
            targets_met = not [m for m in unmet if m.metric != "zero_crossings"]
            return self.answer(
                "TERMINATE_REDESIGN",
                f"targets met: {targets_met}, zero crossings {a.metrics['zero_crossings']:.0f}, "
                f"max parameter change {convergence['max_change_percent']:.2f}%, "
                f"MSE improvement {improvement['mse_change']:.2f}% < 5%",
                "reconsider the parameter ranges",
            )
        return self.answer("CONTINUE", "exploiting; not yet converged", "fine-tune around the best")

