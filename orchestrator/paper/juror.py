"""The Juror: after a failed scenario, reconsiders the parameter ranges or says to explore
the same ranges further."""

from __future__ import annotations

import json
import math
from typing import Annotated, Any, ClassVar, Literal, final

from pydantic import BaseModel, ConfigDict, Field, field_validator

from acjax.problem import MAX_ABS_GAIN, search_ranges
from orchestrator.agents.agent import Agent
from orchestrator.agents.analysis import best_k, exploration_statistics
from orchestrator.agents.schemas import AnswerError, validate_model
from orchestrator.paper.context import PromptContext, messages

Finite = Annotated[float, Field(allow_inf_nan=False)]
#: A gain whose shipped range is positive stays at least this fraction of its shipped lower
#: limit: the sign of a gain is part of the controller's structure, not something to search.
POSITIVE_FLOOR_FRACTION = 0.01


def floors(ctx: PromptContext) -> dict[str, float]:
    """The lowest lower limit the Juror gives each parameter (-inf: none)."""
    shipped = search_ranges(ctx.plant, ctx.controller)
    return {
        n: shipped[n][0] * POSITIVE_FLOOR_FRACTION if n in shipped and shipped[n][0] > 0
        else -math.inf
        for n in ctx.ranges
    }  # fmt: skip


def can_help(ctx: PromptContext) -> bool:
    """Whether moving a range could help: the best design sits on a boundary of a range that
    can still move (an upper limit, or a lower one above its floor)."""
    stats = exploration_statistics(ctx.history, ctx.ranges)["parameters"]
    low = floors(ctx)
    for name, s in stats.items():
        side = s.get("best_at_boundary")
        if side == "upper" or (side == "lower" and ctx.ranges[name][0] > low[name]):
            return True
    return False


class JurorAnswer(BaseModel):
    """What the Juror answers: RECONSIDER_RANGE with the new ranges, or EXPLORE_FURTHER."""
    model_config = ConfigDict(extra="ignore")
    decision: Literal["RECONSIDER_RANGE", "EXPLORE_FURTHER"]
    new_range: dict[str, tuple[Finite, Finite]] | None = None
    reasoning: str

    @field_validator("new_range")
    @classmethod
    def _ordered(cls, v):
        for name, (lo, hi) in (v or {}).items():
            if not lo < hi:
                raise ValueError(f"new_range[{name}] must be [min, max] with min < max")
            if max(abs(lo), abs(hi)) > MAX_ABS_GAIN:
                raise ValueError(f"new_range[{name}] must lie within +-{MAX_ABS_GAIN:g} (the "
                                 "largest gain the simulator takes)")  # fmt: skip
        return v


@final
class Juror(Agent[PromptContext, JurorAnswer]):
    """The paper's Juror: after a failed scenario, reconsiders the parameter ranges or explores
    further."""
    role: ClassVar[str] = "juror"
    answer_model = JurorAnswer

    def messages(self, ctx: PromptContext) -> list[dict]:
        best = best_k(ctx.history, 1)
        best_perf = (
            {
                "params": best[0].params,
                "metrics": {
                    k: (round(best[0].metrics[k], 4) if math.isfinite(best[0].metrics[k]) else None)
                    for k in ("mse", "settling_time", "rise_time", "overshoot")
                }
                | {"stable": best[0].stable},
            }
            if best
            else None
        )
        user = {
            "controller": ctx.controller,
            "current_ranges": json.dumps({k: list(v) for k, v in ctx.ranges.items()}, indent=2),
            "statistics": json.dumps(exploration_statistics(ctx.history, ctx.ranges), indent=2),
            "best_performance": json.dumps(best_perf, indent=2),
            "iterations": len(ctx.history),
            "reconsiderations": ctx.reconsiderations,
        }
        return messages(self.role, {}, user)

    def schema(self, ctx: PromptContext) -> dict:
        pair = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
        return {
            "type": "object",
            "properties": {
                "decision": {"type": "string", "enum": ["RECONSIDER_RANGE", "EXPLORE_FURTHER"]},
                "new_range": {
                    "anyOf": [
                        {
                            "type": "object",
                            "properties": {n: pair for n in ctx.ranges},
                            "additionalProperties": False,
                        },
                        {"type": "null"},
                    ]
                },
                "reasoning": {"type": "string"},
            },
            "required": ["decision", "new_range", "reasoning"],
            "additionalProperties": False,
        }

    def validate(self, data: Any, ctx: PromptContext) -> JurorAnswer:
        answer = validate_model(JurorAnswer, data)
        unknown = set(answer.new_range or {}) - set(ctx.ranges)
        if unknown:
            raise AnswerError(
                f"new_range has unknown parameters {sorted(unknown)}; "
                f"valid: {', '.join(ctx.ranges)}"
            )
        if answer.decision == "RECONSIDER_RANGE" and not answer.new_range:
            raise AnswerError("RECONSIDER_RANGE needs a new_range")
        return answer

    def fallback(self, ctx: PromptContext, error: str, data: Any) -> JurorAnswer:
        """EXPLORE_FURTHER: the same ranges once more."""
        return JurorAnswer(decision="EXPLORE_FURTHER", reasoning="fallback: juror answer unusable")

    def policy(self, ctx: PromptContext) -> dict:
        """Shift a range whose best value sits on a boundary (a positive gain's lower limit
        never below :func:`floors`); otherwise halve it around the best value."""
        stats = exploration_statistics(ctx.history, ctx.ranges)["parameters"]
        best = best_k(ctx.history, 1)[0] if ctx.history else None
        if best is None:
            return {
                "decision": "EXPLORE_FURTHER",
                "new_range": None,
                "reasoning": "no attempts to judge",
            }
        new_range, notes = {}, []
        low = floors(ctx)
        for name, (lo, hi) in ctx.ranges.items():
            width = hi - lo
            value = best.params[name]
            side = stats.get(name, {}).get("best_at_boundary")
            if side is not None:
                new_lo, new_hi = value - width / 2, value + width / 2
                notes.append(f"{name}: best {value:g} at the {side} boundary, range shifted")
            else:
                new_lo, new_hi = max(lo, value - width / 4), min(hi, value + width / 4)
                notes.append(f"{name}: best {value:g} inside, range halved around it")
            new_lo = max(new_lo, low[name])  # gains that are positive stay positive
            new_lo, new_hi = float(f"{new_lo:.6g}"), float(f"{new_hi:.6g}")
            if new_hi - new_lo < 1e-9 * max(abs(new_hi), 1.0):
                new_lo, new_hi = lo, hi
            new_range[name] = [new_lo, new_hi]
        return {
            "decision": "RECONSIDER_RANGE",
            "new_range": new_range,
            "reasoning": "; ".join(notes),
        }
