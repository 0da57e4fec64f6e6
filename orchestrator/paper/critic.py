"""The Critic: analyses the latest Monte Carlo result and chooses EXPLORE or EXPLOIT."""

from __future__ import annotations

from typing import Any, ClassVar, final

from acjax import Miss
from orchestrator.agents.agent import Agent, recommended_strategy
from orchestrator.agents.analysis import best_k
from orchestrator.agents.answers import CriticAnswer
from orchestrator.paper.context import (
    PromptContext,
    messages,
    metric_lines,
    params_inline,
    trend,
    window,
)

#: how the analysis names a missed bound of the paper's three targets: label, format, unit
_LABELS = {
    "mse": ("MSE", ".4f", ""),
    "settling_time": ("settling time", ".2f", "s"),
    "overshoot": ("overshoot", ".2f", "%"),
}


def _describe(miss: Miss) -> str:
    if miss.metric not in _LABELS or miss.relation != "<=":
        return str(miss)
    label, fmt, unit = _LABELS[miss.metric]
    return f"{label} {miss.value:{fmt}}{unit} > {miss.limit:g}{unit}"


@final
class Critic(Agent[PromptContext, CriticAnswer]):
    """The paper's Critic: analyses the last proposal and says EXPLORE or EXPLOIT."""
    role: ClassVar[str] = "critic"
    answer_model = CriticAnswer

    def messages(self, ctx: PromptContext) -> list[dict]:
        assert ctx.current is not None
        previous = [a for a in window(ctx) if a is not ctx.current]
        best = best_k([a for a in ctx.history if a is not ctx.current], 1)
        if best:
            b = best[0]
            best_block = (
                "BEST PERFORMANCE SO FAR:\nParameters:\n"
                f"{params_inline(b.params)}\n\nMetrics:\n{metric_lines(b, ctx, False)}\n"
            )
        else:
            best_block = "No best performance yet.\n"
        user = {
            "iteration": ctx.iteration,
            "max_iterations": ctx.max_iterations,
            "parameter_ranges": "\n".join(
                f"- {n}: [{lo:.2f}, {hi:.2f}]" for n, (lo, hi) in ctx.ranges.items()
            ),
            "current_parameters": params_inline(ctx.current.params),
            # empty for the paper's regulation and law, so its prompt is the paper's
            "problem_block": problem_block(ctx),
            "trend_block": trend(previous, "TREND FROM PREVIOUS"),
            "best_block": best_block,
            "samples": ctx.samples,
            "computed_metrics": metric_lines(ctx.current, ctx, True),
            "recommended_strategy": recommended_strategy(ctx),
        }
        return messages(self.role, {}, user)

    def fallback(self, ctx: PromptContext, error: str, data: Any) -> CriticAnswer:
        """The prompt's own schedule: EXPLORE early or when unstable, else EXPLOIT."""
        return CriticAnswer(
            strategy=recommended_strategy(ctx),
            result_analysis="(fallback: critic answer unusable)",
        )

    def policy(self, ctx: PromptContext) -> dict:
        """The prompt's schedule, with the spec's misses as the analysis."""
        a = ctx.current
        assert a is not None
        misses = [m for m in ctx.spec.misses(a.metrics) if m.metric != "stable"]
        stable = (
            "stable in every sample"
            if a.stable
            else f"unstable in {1 - a.stable_fraction:.0%} of samples"
        )
        verdict = (
            "not met: " + ", ".join(map(_describe, misses)) + "."
            if misses
            else ("all targets met.")
        )
        analysis = f"Iteration {ctx.iteration}: {stable}; {verdict}"
        strategy = recommended_strategy(ctx)
        if strategy == "EXPLORE":
            suggestions = [
                "Sample the full permissible ranges, including values near the boundaries."
            ]
        else:
            suggestions = ["Make small adjustments around the best parameters so far."]
        if any(m.metric == "overshoot" for m in misses):
            suggestions.append("Reduce overshoot: more damping (derivative / velocity gains).")
        return {
            "strategy": strategy,
            "result_analysis": analysis,
            "suggested_improvements": suggestions,
        }


def problem_block(ctx: PromptContext) -> str:
    """What the Critic is told of the problem and the law beyond the paper's: the set-point
    step, the controller's sample time, its computation delay and its anti-windup (empty for
    the paper's regulation at every integration step without anti-windup)."""
    lines = [f"PROBLEM: {ctx.problem}."] if ctx.problem else []
    if ctx.sample_time:
        read = "state" if ctx.controller == "FSF" else "output"
        lines.append(f"SAMPLE TIME: the controller reads the {read} every {ctx.sample_time:g} "
                     "s and holds its command between samples.")  # fmt: skip
    if ctx.compute_delay:
        lines.append("COMPUTATION DELAY: each command is applied one sample late.")
    if ctx.anti_windup != "none" and "I" in ctx.controller[1:]:
        lines.append(f"ANTI-WINDUP: {ctx.anti_windup} (the integral stops winding up while "
                     "the command is clipped at the actuator limit).")  # fmt: skip
    return "\n".join(lines) + "\n\n" if lines else ""
