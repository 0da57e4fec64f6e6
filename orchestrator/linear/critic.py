"""The Critic of a loop design (a ControlEval task): analyses the latest design's loop
metrics against the task's requirements and chooses EXPLORE or EXPLOIT."""

from __future__ import annotations

from typing import Any, ClassVar, final

from acjax import Miss
from orchestrator.agents.agent import Agent, recommended_strategy
from orchestrator.agents.answers import CriticAnswer
from orchestrator.linear.context import (
    LoopContext,
    history_text,
    messages,
    metric_lines,
    params_text,
    ranges_text,
    system_fields,
)

#: What to change for each missed requirement, per controller family: (too low, too high)
_ADVICE = {
    "settling_time": {
        "LEADLAG": ("Slow the loop down: lower omega_L.", "Speed the loop up: raise omega_L."),
        "P": ("Slow the loop down: lower Kp.", "Speed the loop up: raise Kp."),
        "PD": ("Slow the loop down: lower Kp.", "Speed the loop up: raise Kp."),
        "default": ("Slow the loop down: lower Kp and Ki.", "Speed the loop up: raise Kp."),
    },
    "phase_margin": {
        "LEADLAG": ("Add phase lead: raise beta_l, or lower omega_L.", ""),
        "PID": ("Add damping: raise Kd, or lower Ki relative to Kp.", ""),
        "PD": ("Add damping: raise Kd, or lower Kp.", ""),
        "P": ("Lower Kp.", ""),
        "default": ("Lower Ki relative to Kp (the integral zero further below the crossover), "
                    "or lower Kp.", ""),
    },
    "max_pole_real": {
        "LEADLAG": ("", "Unstable or too slow a closed-loop pole: move omega_L and raise "
                        "beta_b (the integral boost further below the crossover)."),
        "P": ("", "Unstable or too slow a closed-loop pole: change Kp."),
        "PD": ("", "Unstable or too slow a closed-loop pole: change Kp first, then Kd."),
        "default": ("", "Unstable or too slow a closed-loop pole: change Kp first, then Ki."),
    },
    "steady_state_error": {
        "P": ("", "More low-frequency gain: raise Kp (with no integral, an offset stays unless "
                  "the plant has a pole at the origin)."),
        "PD": ("", "More low-frequency gain: raise Kp (with no integral, an offset stays "
                   "unless the plant has a pole at the origin)."),
        "default": ("", "More low-frequency gain: raise the integral action."),
    },
    "gain_margin": {
        "default": ("Lower the loop gain at the phase crossover.", ""),
    },
    "overshoot": {
        "default": ("", "Less overshoot: more phase margin (see above)."),
    },
}  # fmt: skip


def advice(miss: Miss, controller: str) -> str:
    by_family = _ADVICE.get(miss.metric, {})
    low, high = by_family.get(controller, by_family.get("default", ("", "")))
    return low if miss.relation == ">=" else high


@final
class LoopCritic(Agent[LoopContext, CriticAnswer]):
    """The loop design's Critic: EXPLORE or EXPLOIT from the attempt's misses against the spec."""
    role: ClassVar[str] = "critic"
    answer_model = CriticAnswer

    def messages(self, ctx: LoopContext) -> list[dict]:
        assert ctx.current is not None
        user = {
            "iteration": ctx.iteration,
            "max_iterations": ctx.max_iterations,
            "parameter_ranges": ranges_text(ctx.ranges),
            "current_parameters": params_text(ctx.current.params),
            "computed_metrics": metric_lines(ctx.current, ctx.spec),
            "history_block": history_text(ctx),
            "recommended_strategy": recommended_strategy(ctx),
        }
        return messages("critic", system_fields(ctx), user)

    def fallback(self, ctx: LoopContext, error: str, data: Any) -> CriticAnswer:
        """The prompt's schedule: EXPLORE early or when unstable, else EXPLOIT."""
        return CriticAnswer(
            strategy=recommended_strategy(ctx),
            result_analysis="(fallback: critic answer unusable)",
        )

    def policy(self, ctx: LoopContext) -> dict:
        """The prompt's schedule, the missed requirements as the analysis, and for each the
        parameter move that usually helps it."""
        a = ctx.current
        assert a is not None
        misses = ctx.spec.misses(a.metrics)
        verdict = (
            "missed: " + "; ".join(map(str, misses)) + "." if misses else "every requirement met."
        )
        suggestions = [s for s in (advice(m, ctx.controller.name) for m in misses) if s]
        return {
            "strategy": recommended_strategy(ctx),
            "result_analysis": f"Iteration {ctx.iteration}: {verdict}",
            "suggested_improvements": list(dict.fromkeys(suggestions)),
        }
