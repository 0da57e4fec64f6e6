"""The run state the paper's agents see (:class:`PromptContext`, a
:class:`~orchestrator.agents.agent.SearchContext`) and the blocks their prompts are built
from, filled into the paper's templates (``templates/*.txt``)."""

from __future__ import annotations

from dataclasses import dataclass, field

from acjax import CHANCE_CONFIDENCE, DEFAULT_SAMPLES, Spec
from acjax.internal import fmt
from orchestrator.agents.agent import SearchContext
from orchestrator.agents.analysis import ANALYSIS_WINDOW, Attempt, best_k
from orchestrator.agents.templates import render
from plants import Plant

TREND_METRICS = (
    "mse",
    "settling_time",
    "overshoot",
    "stable",
    "zero_crossings",
    "control_effort",
    "control_zero_crossings",
)


@dataclass(kw_only=True)
class PromptContext(SearchContext):
    """Everything a paper agent's prompt (and its builtin policy) may look at: the search
    state, the plant and controller, and the ladder; filled by the workflow."""

    plant: Plant
    controller: str
    samples: int = DEFAULT_SAMPLES
    juror_note: str | None = None
    reconsiderations: int = 0
    available_controllers: dict[str, dict[str, tuple[float, float]]] = field(default_factory=dict)
    scenario_level: int = 1
    n_levels: int = 3
    ladder_rung: dict | None = None
    #: where the Actor starts when the round has no history: the previous scenario's best
    start: dict[str, float] | None = None
    #: the scenario's problem when it is not the paper's regulation (a set-point step), in
    #: words (acjax.Scenario.problem); empty for regulation, whose prompts are the paper's
    problem: str = ""
    #: the integral's law against a clipped command (acjax.PIDController)
    anti_windup: str = "none"
    #: the controller's sample time [s] where it is not the integration step (0: it is)
    sample_time: float = 0.0
    #: one sample of computation delay
    compute_delay: bool = False


def num(value: float, digits: int = 4) -> str:
    """A metric as the paper's prompts print it: ``digits`` after the point."""
    return fmt(value, digits, style="f")


def stable_text(stable_fraction: float, samples: int) -> str:
    if stable_fraction >= 1.0:
        return "Yes"
    return f"No ({round(stable_fraction * samples)}/{samples} samples stable)"


def window(ctx: PromptContext) -> list[Attempt]:
    return ctx.history[-ANALYSIS_WINDOW:]


def arrow(values: list[str]) -> str:
    return " -> ".join(values)


def trend(attempts: list[Attempt], title: str) -> str:
    if not attempts:
        return "No previous attempts available.\n"
    lines = [f"{title} {len(attempts)} RESULTS:", "Parameters:"]
    for name in attempts[-1].params:
        lines.append(f"{name}: " + arrow([num(a.params[name]) for a in attempts]))
    lines += ["", "Metrics:"]
    for name in TREND_METRICS:
        if name == "stable":
            lines.append("stable: " + arrow([num(a.stable_fraction) for a in attempts]))
        else:
            digits = 2 if name == "settling_time" else 4
            lines.append(f"{name}: " + arrow([num(a.metrics[name], digits) for a in attempts]))
    return "\n".join(lines) + "\n"


#: The metrics the paper's prompts always show (with their targets)
PAPER_METRICS = ("mse", "settling_time", "overshoot", "zero_crossings", "stable")


def spec_metric_lines(a: Attempt, spec: Spec, with_targets: bool) -> list[str]:
    """A line for each metric a user's spec bounds beyond the paper's (a margin, a rise
    time, ...): ``- phase_margin: 71.2 (Target: phase_margin >= 45)``."""
    lines = []
    for bound in spec.bounds:
        target = f" (Target: {bound})" if with_targets else ""
        if bound.probability is not None and bound.key in a.metrics:  # a chance bound
            lines.append(f"- Fraction of samples with {bound.relation}: "
                         f"{num(a.metrics[bound.observed_key], 2)} observed, at least "
                         f"{num(a.metrics[bound.key], 2)} with "
                         f"{100 * CHANCE_CONFIDENCE:g}% confidence{target}")
            continue
        if bound.metric in PAPER_METRICS or bound.metric not in a.metrics:
            continue
        spread = (a.loop_metrics or {}).get(bound.metric)
        where = ""
        if spread is not None and spread["at"] != "nominal":  # the worst of the set
            where = (f" (the worst over the uncertainty set, at {spread['at']}; nominal "
                     f"{num(spread['nominal'])}; 95% of the samples do better than "
                     f"{num(spread['p5'])})")
        lines.append(f"- {bound.metric}: {num(a.metrics[bound.metric])}{where}{target}")
    return lines


def metric_lines(a: Attempt, ctx: PromptContext, with_targets: bool) -> str:
    m, spec = a.metrics, ctx.spec

    def tgt(text: str) -> str:
        return f" (Target: {text} or less)" if with_targets else ""

    return "\n".join(
        [
            f"- Mean Squared Error: {num(m['mse'])}" + tgt(f"{spec.upper('mse'):.4f}"),
            f"- Settling Time: {num(m['settling_time'], 2)}s"
            + tgt(f"{spec.upper('settling_time'):.2f}s"),
            f"- Maximum Overshoot: {num(m['overshoot'], 2)} percent"
            + tgt(f"{spec.upper('overshoot'):.4f} percent"),
            f"- Zero-Crossings: {m['zero_crossings']:.0f}",
            f"- Control Signal Zero-Crossings: {m['control_zero_crossings']:.0f}",
            f"- Control Effort: {num(m['control_effort'])}",
            f"- System Stable: {stable_text(a.stable_fraction, ctx.samples)}",
            *spec_metric_lines(a, spec, with_targets),
        ]
    )


def params_inline(params: dict[str, float]) -> str:
    return ", ".join(f"{k} = {v:.4f}" for k, v in params.items())


def best_block(ctx: PromptContext, title: str = "BEST PERFORMING ATTEMPTS:") -> str:
    best = best_k(ctx.history)
    if not best:
        return "No best performance yet.\n"
    lines = [title]
    for i, a in enumerate(best, 1):
        params = ", ".join(f"{k}={v:.4f}" for k, v in a.params.items())
        lines += [
            f"Best #{i} (Iteration #{a.iteration}):",
            f"- Parameters: {params}",
            f"- Performance: MSE={num(a.metrics['mse'])}, Settling Time="
            f"{num(a.metrics['settling_time'], 2)}s, "
            f"Stable={stable_text(a.stable_fraction, ctx.samples)}",
            "",
        ]
    return "\n".join(lines)


def controller_details(plant: Plant, controller: str, problem: str = "",
                       anti_windup: str = "none", sample_time: float = 0.0,
                       compute_delay: bool = False) -> str:  # fmt: skip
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
        if problem:
            lines.append(f"- Problem: {problem}; the gains act on the state's distance from "
                         "the state at rest at the set-point")  # fmt: skip
        if sample_time:
            lines.append(f"- Sample time: {sample_time:g} s (the state read and the command "
                         "held between samples)")  # fmt: skip
        if compute_delay:
            lines.append("- Computation delay: one sample (each command applied at the next "
                         "sample)")  # fmt: skip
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
    if problem:
        lines.append(f"- Problem: {problem} (error e = reference - {plant.output_name})")
    if sample_time:
        lines.append(f"- Sample time: {sample_time:g} s (the output read and the command held "
                     "between samples)")  # fmt: skip
    if compute_delay:
        lines.append("- Computation delay: one sample (each command applied at the next sample)")
    if anti_windup != "none" and "I" in controller[1:]:
        lines.append(f"- Anti-windup: {anti_windup} (the integral stops winding up while the "
                     f"command is clipped at +-{plant.u_max:g})")  # fmt: skip
    return "\n".join(lines + [parts[n] for n in names[controller]])


def messages(role: str, system: dict, user: dict) -> list[dict]:
    return render("orchestrator.paper", role, system, user)


def system_fields(ctx: PromptContext) -> dict:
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
