"""The run state the agents of a loop design (a ControlEval task) see, and the blocks their
prompts share: the plant, the controller, the requirements in the paper's style, the metrics
of an attempt and the recent history."""

from __future__ import annotations

from dataclasses import dataclass, field

from acjax import Spec
from acjax.internal import fmt
from acjax.linear import LoopTask
from acjax.loops import LoopController
from orchestrator.agents.agent import SearchContext
from orchestrator.agents.analysis import ANALYSIS_WINDOW, Attempt, best_k
from orchestrator.agents.templates import render


@dataclass(kw_only=True)
class LoopContext(SearchContext):
    """Everything a loop-design prompt (and a builtin agent) may look at: the search state,
    the task and the controller family."""

    task: LoopTask
    controller: LoopController
    #: controllers tried before this one, each with its best attempt's misses
    earlier: list[str] = field(default_factory=list)


#: How the prompts name each metric: label, unit, digits
METRIC_LABELS = {
    "max_pole_real": ("Largest real part of a closed-loop pole", "", 4),
    "phase_margin": ("Phase margin", " degrees", 2),
    "gain_margin": ("Gain margin (ratio)", "", 3),
    "gain_crossover": ("Gain crossover frequency", " rad/s", 4),
    "phase_crossover": ("Phase crossover frequency", " rad/s", 4),
    "settling_time": ("2% settling time", " s", 4),
    "overshoot": ("Overshoot", " percent", 2),
    "steady_state_error": ("Steady-state error (unit step)", "", 6),
    "control_peak": ("Peak command of the set-point step", "", 4),
    "sensitivity_peak": ("Sensitivity peak Ms = max |S|", "", 3),
    "complementary_peak": ("Complementary sensitivity peak Mt = max |T|", "", 3),
    "delay_margin": ("Delay margin", " s", 4),
    "disk_margin": ("Disk margin (balanced, alpha)", "", 3),
    "bandwidth": ("Closed-loop bandwidth (-3 dB)", " rad/s", 4),
    "noise_gain": ("Noise gain max |C S|", "", 4),
    "load_iae": ("IAE after a unit load step at the plant input", "", 4),
}
#: The metrics every attempt shows, in this order
SHOWN_METRICS = (
    "max_pole_real", "phase_margin", "gain_margin", "gain_crossover", "settling_time",
    "overshoot", "steady_state_error", "control_peak", "sensitivity_peak", "delay_margin",
    "noise_gain", "load_iae",
)  # fmt: skip


def value_text(metric: str, value: float) -> str:
    _, unit, digits = METRIC_LABELS.get(metric, (metric, "", 4))
    return fmt(value, digits, style="f", unit=unit)


def poly_text(coeffs: list[float], var: str = "s") -> str:
    """``[1, 0.39]`` -> ``s + 0.39``."""
    terms = []
    n = len(coeffs) - 1
    for i, c in enumerate(coeffs):
        if c == 0:
            continue
        power = n - i
        mag = abs(c)
        coef = "" if (mag == 1 and power > 0) else f"{mag:.6g}"
        sym = "" if power == 0 else (var if power == 1 else f"{var}^{power}")
        body = f"{coef}*{sym}" if coef and sym else (coef or sym)
        terms.append(("- " if c < 0 else "+ ") + body)
    text = " ".join(terms) or "0"
    return text[2:] if text.startswith("+ ") else "-" + text[2:]


def plant_text(task: LoopTask) -> str:
    """The plant's transfer function, its delay, and what the task says of it."""
    text = f"G(s) = ({poly_text(task.num)}) / ({poly_text(task.den)})"
    if task.tau > 0:
        text += f" * exp(-{task.tau:g}*s)  (an input delay of {task.tau:g} s)"
    text = f"{text}\n{task.description}" if task.description else text
    conditions = task.conditions()
    if conditions:
        text += "\nEvery metric below is judged with " + "; ".join(conditions) + "."
        if task.u_max is not None:
            winding = ("winds up" if task.anti_windup == "none"
                       else f"acts as its anti-windup ({task.anti_windup}) says")  # fmt: skip
            text += (" A command beyond the limit is clipped: the integrator of a controller "
                     f"that saturates {winding}, and the clipped response is what is judged.")
    return text


def requirements_text(spec: Spec) -> str:
    """The spec as the paper's prompts state targets, one requirement a line."""
    lines = []
    for b in spec.bounds:
        label, unit, _ = METRIC_LABELS.get(b.metric, (b.metric, "", 4))
        if b.metric == "max_pole_real" and b.upper is not None:
            lines.append(f"- Stability: every closed-loop pole has a real part below {b.upper:g}")
        elif b.lower is not None and b.upper is not None:
            lines.append(f"- {label} between {b.lower:.4g}{unit} and {b.upper:.4g}{unit}")
        elif b.upper is not None:
            lines.append(f"- {label} of at most {b.upper:.4g}{unit}")
        else:
            lines.append(f"- {label} of at least {b.lower:.4g}{unit}")
    return "\n".join(lines)


def metric_lines(attempt: Attempt, spec: Spec) -> str:
    missed = {m.metric for m in spec.misses(attempt.metrics)}
    lines = []
    for name in SHOWN_METRICS:
        if name not in attempt.metrics:
            continue
        label = METRIC_LABELS[name][0]
        mark = ""
        if name in {b.metric for b in spec.bounds}:
            mark = " (NOT MET)" if name in missed else " (met)"
        lines.append(f"- {label}: {value_text(name, attempt.metrics[name])}{mark}")
    return "\n".join(lines)


def params_text(params: dict[str, float]) -> str:
    return ", ".join(f"{k} = {v:.6g}" for k, v in params.items())


def ranges_text(ranges: dict[str, tuple[float, float]]) -> str:
    return "\n".join(f"- {n}: [{lo:.6g}, {hi:.6g}]" for n, (lo, hi) in ranges.items())


def history_text(ctx: LoopContext) -> str:
    recent = ctx.history[-ANALYSIS_WINDOW:]
    if not recent:
        return "No previous attempts.\n"
    lines = [f"RECENT ATTEMPTS ({len(recent)}):"]
    for a in recent:
        missed = ", ".join(str(m) for m in ctx.spec.misses(a.metrics)) or "none"
        lines.append(f"#{a.iteration}: {params_text(a.params)} | missed: {missed}")
    best = best_k(ctx.history, 1)[0]
    lines.append(f"Best so far (#{best.iteration}): {params_text(best.params)}")
    return "\n".join(lines) + "\n"


def system_fields(ctx: LoopContext) -> dict:
    return {
        "controller": ctx.controller.name,
        "controller_description": ctx.controller.description,
        "plant": plant_text(ctx.task),
        "requirements": requirements_text(ctx.spec),
        "iteration": ctx.iteration,
        "max_iterations": ctx.max_iterations,
    }


def messages(role: str, system: dict, user: dict) -> list[dict]:
    return render("orchestrator.linear", role, system, user)
