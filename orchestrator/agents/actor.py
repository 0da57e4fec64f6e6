"""The Actor: proposes the controller parameters of the next iteration."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Protocol, final

import numpy as np

from orchestrator._analysis import Attempt, best_k
from orchestrator._offload import simulate_off_loop
from orchestrator._prompts import (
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
from orchestrator._schemas import AnswerError
from orchestrator.agents._base import Agent

Params = dict[str, float]
Ranges = Mapping[str, tuple[float, float]]

#: candidates the builtin Actor screens per iteration, in one Monte Carlo call
SCREEN_POPULATION = 24
EXPLOIT_SIGMA_START = 0.15
EXPLOIT_SIGMA_MIN = 0.02


class Evaluator(Protocol):
    """Judges candidate parameter sets by the run's Monte Carlo (one call for all)."""

    def __call__(self, candidates: Sequence[Params]) -> list[Attempt]: ...


def in_ranges(params: Mapping[str, float], ranges: Ranges) -> bool:
    return all(lo <= params[n] <= hi for n, (lo, hi) in ranges.items())


def clip_params(data: Any, ranges: Ranges) -> Params | None:
    """Numeric, finite values clipped into their ranges (None if unusable)."""
    if not isinstance(data, dict):
        return None
    out = {}
    for name, (lo, hi) in ranges.items():
        try:
            value = float(data[name])
        except (KeyError, TypeError, ValueError):
            return None
        if not math.isfinite(value):
            return None
        out[name] = min(max(value, lo), hi)
    return out


def _to_unit(params: Mapping[str, float], ranges: Ranges) -> np.ndarray:
    return np.array([(params[n] - lo) / (hi - lo) for n, (lo, hi) in ranges.items()])


def _from_unit(u: np.ndarray, ranges: Ranges) -> Params:
    return {
        n: float(lo + ui * (hi - lo)) for ui, (n, (lo, hi)) in zip(u, ranges.items(), strict=True)
    }


@final
class Actor(Agent[Params]):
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
        fb = ctx.feedback
        if fb is not None:
            suggestions = "\n".join(f"  * {s}" for s in fb.suggested_improvements)
            feedback_block = (
                f"LATEST FEEDBACK:\n- Strategy: {fb.strategy}\n- Analysis: "
                f"{fb.result_analysis}\n- Suggestions:\n{suggestions}\n"
            )
        else:
            feedback_block = ""
        json_format = "{\n" + "".join(f'    "{n}": value,\n' for n in ctx.ranges)
        json_format += '    "reasoning": "Detailed explanation of parameter choices"\n}'
        user = {
            "controller_details": controller_details(ctx.plant, ctx.controller),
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
        props: dict[str, Any] = {
            name: {"type": "number", "minimum": lo, "maximum": hi}
            for name, (lo, hi) in ctx.ranges.items()
        }
        props["reasoning"] = {"type": "string"}
        return {
            "type": "object",
            "properties": props,
            "required": [*ctx.ranges, "reasoning"],
            "additionalProperties": False,
        }

    def validate(self, data: Any, ctx: PromptContext) -> Params:
        """``{"Kp": 12.5, "reasoning": ...}`` -> the parameters, each finite and in range."""
        if not isinstance(data, dict):
            raise AnswerError("the answer must be a JSON object")
        problems, out = [], {}
        for name, (lo, hi) in ctx.ranges.items():
            if name not in data:
                problems.append(f"missing key {name!r}")
                continue
            value = data[name]
            if isinstance(value, bool) or not isinstance(value, int | float | str):
                problems.append(f"{name} must be a number, got {value!r}")
                continue
            try:
                value = float(value)
            except ValueError:
                problems.append(f"{name} must be a number, got {value!r}")
                continue
            if not math.isfinite(value):
                problems.append(f"{name} must be finite, got {value!r}")
            elif not lo <= value <= hi:
                problems.append(f"{name}={value:g} is outside its range [{lo:g}, {hi:g}]")
            out[name] = value
        if problems:
            raise AnswerError("; ".join(problems))
        return out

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
        """Population screening that follows the Critic: EXPLORE samples the whole ranges,
        EXPLOIT samples around the best attempt with a step that shrinks with the
        iterations. All candidates are judged in one Monte Carlo call; the best is proposed."""
        ranges = ctx.ranges
        d = len(ranges)
        rng = np.random.default_rng([ctx.seed, ctx.iteration, ctx.reconsiderations, 17])
        strategy = ctx.feedback.strategy if ctx.feedback is not None else "EXPLORE"
        inside = [a for a in ctx.history if in_ranges(a.params, ranges)]
        best = best_k(inside, 1)[0] if inside else None
        if strategy == "EXPLOIT" and best is not None:
            progress = ctx.iteration / max(ctx.max_iterations, 1)
            sigma = max(EXPLOIT_SIGMA_MIN, EXPLOIT_SIGMA_START * (1.0 - progress))
            centre = _to_unit(best.params, ranges)
            units = np.clip(centre + sigma * rng.standard_normal((SCREEN_POPULATION - 1, d)), 0, 1)
            units = np.vstack([centre, units])
            how = f"EXPLOIT around iteration {best.iteration} (step {sigma:.3f} of each range)"
        else:
            units = rng.uniform(0, 1, (SCREEN_POPULATION, d))
            units[0] = 0.5
            if best is not None:
                units[1] = _to_unit(best.params, ranges)
            how = "EXPLORE over the full ranges"
        candidates = [_from_unit(u, ranges) for u in units]
        results = self.evaluator(candidates)
        pick = min(range(len(results)), key=lambda i: results[i].score)
        chosen = candidates[pick]
        reasoning = (
            f"Builtin actor: {how}; screened {len(candidates)} candidates with the Monte Carlo "
            f"simulator and propose the best (score {results[pick].score:.4f}, MSE "
            f"{results[pick].metrics['mse']:.4f})."
        )
        return {**{k: round(v, 6) for k, v in chosen.items()}, "reasoning": reasoning}
