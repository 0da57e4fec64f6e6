"""Fill the paper's prompt templates (``prompts/*.txt``) from the run state."""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, field
from importlib import resources
from string import Template

from acjax import Targets
from orchestrator._analysis import (
    ANALYSIS_WINDOW,
    Attempt,
    best_k,
    exploration_statistics,
    improvement_analysis,
    parameter_convergence,
)
from plants import Plant

ROLES = ("selector", "scenarist", "actor", "critic", "terminator", "juror")
EXPLORE_FRACTION = 0.3  #: "Early in the process (first 30% of iterations) ... EXPLORE"
TREND_METRICS = (
    "mse",
    "settling_time",
    "overshoot",
    "stable",
    "zero_crossings",
    "control_effort",
    "control_zero_crossings",
)


@dataclass
class PromptContext:
    """Everything a prompt (and a builtin agent) may look at; filled by the workflow."""

    plant: Plant
    controller: str
    ranges: dict[str, tuple[float, float]]
    targets: Targets
    iteration: int = 1
    max_iterations: int = 20
    min_iterations: int = 5
    samples: int = 100
    history: list[Attempt] = field(default_factory=list)
    current: Attempt | None = None
    feedback: dict | None = None
    juror_note: str | None = None
    reconsiderations: int = 0
    available_controllers: dict[str, dict[str, tuple[float, float]]] = field(default_factory=dict)
    scenario_level: int = 1
    n_levels: int = 3
    ladder_rung: dict | None = None
    seed: int = 0


@functools.lru_cache(maxsize=32)
def load_template(name: str) -> Template:
    return Template(resources.files("orchestrator").joinpath(f"prompts/{name}.txt").read_text())


def _num(value: float, digits: int = 4) -> str:
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    return f"{value:.{digits}f}"


def _yes(stable_fraction: float, samples: int) -> str:
    if stable_fraction >= 1.0:
        return "Yes"
    return f"No ({round(stable_fraction * samples)}/{samples} samples stable)"


def recommended_strategy(ctx: PromptContext) -> str:
    early = ctx.iteration <= math.ceil(EXPLORE_FRACTION * ctx.max_iterations)
    poor = ctx.current is not None and not ctx.current.stable
    return "EXPLORE" if early or poor else "EXPLOIT"


def window(ctx: PromptContext) -> list[Attempt]:
    return ctx.history[-ANALYSIS_WINDOW:]


def _arrow(values: list[str]) -> str:
    return " -> ".join(values)


def _trend(attempts: list[Attempt], title: str) -> str:
    if not attempts:
        return "No previous attempts available.\n"
    lines = [f"{title} {len(attempts)} RESULTS:", "Parameters:"]
    for name in attempts[-1].params:
        lines.append(f"{name}: " + _arrow([_num(a.params[name]) for a in attempts]))
    lines += ["", "Metrics:"]
    for name in TREND_METRICS:
        if name == "stable":
            lines.append("stable: " + _arrow([_num(a.stable_fraction) for a in attempts]))
        else:
            digits = 2 if name == "settling_time" else 4
            lines.append(f"{name}: " + _arrow([_num(a.metrics[name], digits) for a in attempts]))
    return "\n".join(lines) + "\n"


def _metric_lines(a: Attempt, ctx: PromptContext, with_targets: bool) -> str:
    m, t = a.metrics, ctx.targets

    def tgt(v: float) -> str:
        return f" (Target: {v:.4f} or less)" if with_targets else ""

    return "\n".join(
        [
            f"- Mean Squared Error: {_num(m['mse'])}" + tgt(t.mse),
            f"- Settling Time: {_num(m['settling_time'], 2)}s"
            + (f" (Target: {t.settling_time:.2f}s or less)" if with_targets else ""),
            f"- Maximum Overshoot: {_num(m['overshoot'], 2)} percent"
            + (f" (Target: {t.overshoot:.4f} percent or less)" if with_targets else ""),
            f"- Zero-Crossings: {m['zero_crossings']:.0f}",
            f"- Control Signal Zero-Crossings: {m['control_zero_crossings']:.0f}",
            f"- Control Effort: {_num(m['control_effort'])}",
            f"- System Stable: {_yes(a.stable_fraction, ctx.samples)}",
        ]
    )


def _params_inline(params: dict[str, float]) -> str:
    return ", ".join(f"{k} = {v:.4f}" for k, v in params.items())


def _best_block(ctx: PromptContext, title: str = "BEST PERFORMING ATTEMPTS:") -> str:
    best = best_k(ctx.history)
    if not best:
        return "No best performance yet.\n"
    lines = [title]
    for i, a in enumerate(best, 1):
        params = ", ".join(f"{k}={v:.4f}" for k, v in a.params.items())
        lines += [
            f"Best #{i} (Iteration #{a.iteration}):",
            f"- Parameters: {params}",
            f"- Performance: MSE={_num(a.metrics['mse'])}, Settling Time="
            f"{_num(a.metrics['settling_time'], 2)}s, "
            f"Stable={_yes(a.stable_fraction, ctx.samples)}",
            "",
        ]
    return "\n".join(lines)


def controller_details(plant: Plant, controller: str) -> str:
    if controller == "FSF":
        names = [f"K{i + 1}" for i in range(plant.n_states)]
        terms = " ".join(
            f"{'-' if s > 0 else '+'} K{i + 1}*x{i + 1}" for i, s in enumerate(plant.fsf_signs)
        )
        lines = [
            "FULL-STATE FEEDBACK DETAILS:",
            f"- Control gains: {', '.join(names)}",
            f"- Control law: u = {terms.lstrip('+ ')} (all gains positive)",
        ]
        lines += [f"- K{i + 1} controls feedback from {n}" for i, n in enumerate(plant.state_names)]
        return "\n".join(lines)
    parts = {
        "Kp": "- Kp: Proportional gain (response speed vs overshoot)",
        "Ki": "- Ki: Integral gain (steady-state error vs oscillation)",
        "Kd": "- Kd: Derivative gain (damping vs noise sensitivity)",
    }
    names = {"P": ["Kp"], "PI": ["Kp", "Ki"], "PD": ["Kp", "Kd"], "PID": ["Kp", "Ki", "Kd"]}
    lines = [
        f"{controller} CONTROLLER DETAILS:",
        f"- Output feedback controller using {plant.output_name}",
    ]
    return "\n".join(lines + [parts[n] for n in names[controller]])


def _messages(role: str, system: dict, user: dict) -> list[dict]:
    return [
        {"role": "system", "content": load_template(f"{role}_system").substitute(system).strip()},
        {"role": "user", "content": load_template(f"{role}_user").substitute(user).strip()},
    ]


def _system_fields(ctx: PromptContext) -> dict:
    p = ctx.plant
    return {
        "controller": ctx.controller,
        "system_title": p.title,
        "system_lower": p.title.lower(),
        "system_description": p.description,
        "n_states": p.n_states,
        "state_variables": ", ".join(p.state_labels),
        "control_input": p.input_name,
        "iteration": ctx.iteration,
        "max_iterations": ctx.max_iterations,
    }


def actor_messages(ctx: PromptContext) -> list[dict]:
    hist = window(ctx)
    if hist:
        lines = [f"RECENT PERFORMANCE HISTORY ({len(hist)} attempts):", "Parameter Trends:"]
        for name in hist[-1].params:
            lines.append(f"- {name}: " + _arrow([_num(a.params[name]) for a in hist]))
        lines += ["", "Performance Trends:"]
        for name in TREND_METRICS:
            label = name.replace("_", " ").title()
            if name == "stable":
                values = [_yes(a.stable_fraction, ctx.samples) for a in hist]
            elif "crossings" in name:
                values = [f"{a.metrics[name]:.0f}" for a in hist]
            else:
                values = [_num(a.metrics[name], 2 if name == "settling_time" else 4) for a in hist]
            lines.append(f"- {label}: " + _arrow(values))
        history_block = "\n".join(lines) + "\n"
    else:
        history_block = ""
    fb = ctx.feedback
    if fb:
        suggestions = "\n".join(f"  * {s}" for s in fb.get("suggested_improvements", []))
        feedback_block = (
            f"LATEST FEEDBACK:\n- Strategy: {fb['strategy']}\n- Analysis: "
            f"{fb['result_analysis']}\n- Suggestions:\n{suggestions}\n"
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
        "best_block": _best_block(ctx) if ctx.history else "",
        "juror_block": f"JUROR'S NOTE:\n{ctx.juror_note}\n" if ctx.juror_note else "",
        "json_format": json_format,
    }
    return _messages("actor", _system_fields(ctx), user)


def critic_messages(ctx: PromptContext) -> list[dict]:
    assert ctx.current is not None
    previous = [a for a in window(ctx) if a is not ctx.current]
    best = best_k([a for a in ctx.history if a is not ctx.current], 1)
    if best:
        b = best[0]
        best_block = (
            "BEST PERFORMANCE SO FAR:\nParameters:\n"
            f"{_params_inline(b.params)}\n\nMetrics:\n{_metric_lines(b, ctx, False)}\n"
        )
    else:
        best_block = "No best performance yet.\n"
    user = {
        "iteration": ctx.iteration,
        "max_iterations": ctx.max_iterations,
        "parameter_ranges": "\n".join(
            f"- {n}: [{lo:.2f}, {hi:.2f}]" for n, (lo, hi) in ctx.ranges.items()
        ),
        "current_parameters": _params_inline(ctx.current.params),
        "trend_block": _trend(previous, "TREND FROM PREVIOUS"),
        "best_block": best_block,
        "samples": ctx.samples,
        "computed_metrics": _metric_lines(ctx.current, ctx, True),
        "recommended_strategy": recommended_strategy(ctx),
    }
    return _messages("critic", {}, user)


def terminator_analyses(ctx: PromptContext) -> tuple[dict, dict]:
    win = window(ctx)
    return improvement_analysis(win), parameter_convergence(win)


def terminator_messages(ctx: PromptContext, critic_strategy: str) -> list[dict]:
    assert ctx.current is not None
    m, t = ctx.current.metrics, ctx.targets

    def met(value: float, target: float) -> str:
        return "SUCCESS" if value <= target else "NOT YET"

    current = "\n".join(
        [
            f"- MSE: {m['mse']:.6f} ({met(m['mse'], t.mse)})",
            f"- Settling time: {_num(m['settling_time'], 2)}s "
            f"({met(m['settling_time'], t.settling_time)})",
            f"- Overshoot: {_num(m['overshoot'])} ({met(m['overshoot'], t.overshoot)})",
            f"- System stable: {_yes(ctx.current.stable_fraction, ctx.samples)}",
            f"- Zero crossings: {m['zero_crossings']:.0f} (Lower is better - indicates fewer "
            "oscillations)",
            f"- Control effort: {_num(m['control_effort'])} (Lower is better - indicates "
            "efficient control)",
            f"- Control zero crossings: {m['control_zero_crossings']:.0f} (Lower is better - "
            "indicates smoother control)",
        ]
    )
    improvement, convergence = terminator_analyses(ctx)
    user = {
        "system_description": ctx.plant.description,
        "iteration": ctx.iteration,
        "max_iterations": ctx.max_iterations,
        "controller": ctx.controller,
        "min_iterations": ctx.min_iterations,
        "target_mse": f"{t.mse:.6f}",
        "target_ts": f"{t.settling_time:.2f}s",
        "target_os": f"{t.overshoot:.4f}",
        "target_mse_short": f"{t.mse:g}",
        "target_ts_short": f"{t.settling_time:g}",
        "target_os_short": f"{t.overshoot:g}",
        "samples": ctx.samples,
        "current_metrics": current,
        "critic_strategy": critic_strategy,
        "trend_block": _trend(window(ctx), "TREND FROM PREVIOUS"),
        "improvement_analysis": json.dumps(improvement, indent=2),
        "convergence_analysis": json.dumps(convergence, indent=2),
    }
    return _messages("terminator", {}, user)


def juror_messages(ctx: PromptContext) -> list[dict]:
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
    return _messages("juror", {}, user)


def selector_messages(ctx: PromptContext) -> list[dict]:
    t = ctx.targets
    available = "\n".join(
        f"- {c}: ({', '.join(f'{p}: [{lo:g}, {hi:g}]' for p, (lo, hi) in r.items())})"
        for c, r in ctx.available_controllers.items()
    )
    fields = _system_fields(ctx) | {
        "target_mse": f"{t.mse:g}",
        "target_ts": f"{t.settling_time:g}s",
        "target_os": f"{t.overshoot:g}%",
        "available_controllers": available,
        "controller_choices": "|".join(ctx.available_controllers),
    }
    return _messages("selector", fields, fields)


_LEVEL_FOCUS = {1: "nominal conditions", 2: "measurement noise and actuator disturbances"}


def scenarist_messages(ctx: PromptContext, initial_params: dict[str, float]) -> list[dict]:
    stage = ("initial", "intermediate", "advanced")[min(ctx.scenario_level, 3) - 1]
    fields = _system_fields(ctx) | {
        "parameters": ", ".join(f"{k}: {v:g}" for k, v in initial_params.items()),
        "level_focus": _LEVEL_FOCUS.get(ctx.scenario_level, "parametric uncertainty"),
        "stage": stage,
        "level": ctx.scenario_level,
        "n_levels": ctx.n_levels,
    }
    return _messages("scenarist", fields, fields)
