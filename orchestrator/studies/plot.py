"""``acjax plot``: pictures of a design from its MCAP log. A design run: per scenario, the
final design's Monte Carlo band and mean of the output and the command with the settling band
and the overshoot target; per iteration, the parameters and metrics with the scenario
boundaries and target lines. A ControlEval task: the closed loop's step response with the
settling-time window and the steady-state bound, and the Bode plot of the loop C G with its
gain and phase margins marked. Each figure is drawn by a function that returns it (its data
is what the tests read) and written as a PNG."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from acjax import Bound, ConfigError, Spec
from acjax.problem import MARGIN_METRICS
from orchestrator.log.mcap import read_run_log, records
from orchestrator.log.schema import Proposal, RunConfigRecord, Trajectory, WorkflowEvent

DPI = 100
#: The metrics the per-iteration figure shows, with the target each is held to
ITERATION_METRICS = (("mse", "MSE"), ("settling_time", "settling time [s]"),
                     ("overshoot", "overshoot [%]"))  # fmt: skip


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def read_run(path: str | Path) -> tuple[list, RunConfigRecord]:
    """A run log's messages and its configuration (a LogError or ConfigError if none)."""
    messages, _ = read_run_log(path)
    configs = records(messages, RunConfigRecord)
    if not configs:
        raise ConfigError(f"{path} holds no run configuration: not an acjax run log")
    return messages, configs[0]


def is_task_log(config: RunConfigRecord) -> bool:
    """A ControlEval task's log (its plant a transfer function, its design loop metrics)."""
    return config.plant.startswith("tf:") and isinstance(config.spec, list)


def scenarios_designed(messages) -> dict[str, dict]:
    """Each scenario's full description, from its ``scenario_start`` events."""
    out = {}
    for e in records(messages, WorkflowEvent):
        if e.event == "scenario_start" and isinstance(e.scenario, dict):
            out.setdefault(e.scenario["id"], e.scenario)
    return out


def scenario_figure(trajectory: Trajectory, scenario: dict | None, plant, profile):
    """The final design's output and command over time: mean and 5-95 % band, the settling
    band around the target and the overshoot target beyond it, the actuator limits."""
    plt = _pyplot()
    t = np.arange(len(trajectory.y_mean)) * trajectory.dt
    fig, (ax_y, ax_u) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    ax_y.fill_between(t, trajectory.y_p05, trajectory.y_p95, alpha=0.3, label="5-95 % of samples")
    ax_y.plot(t, trajectory.y_mean, lw=1.5, label="mean")
    e0 = abs(trajectory.y_mean[0])
    sigma = float((scenario or {}).get("randomness_level", 0.0))
    band = profile.settling_band * e0 + profile.noise_sigmas * sigma
    ax_y.axhline(0.0, color="k", lw=0.6, label="target")
    ax_y.axhspan(-band, band, color="tab:green", alpha=0.15, label=f"settling band ±{band:.3g}")
    overshoot = _target((scenario or {}).get("targets"), "overshoot")
    if overshoot is not None and math.isfinite(overshoot):
        side = -math.copysign(1.0, trajectory.y_mean[0] or 1.0)
        level = side * overshoot / 100.0 * e0
        ax_y.axhline(level, color="tab:red", ls="--", lw=1,
                     label=f"overshoot target {overshoot:g} %")  # fmt: skip
    ax_y.set_ylabel(plant.state_labels[plant.output_index])
    ax_y.legend(loc="upper right", fontsize=8)
    ax_u.fill_between(t, trajectory.u_p05, trajectory.u_p95, alpha=0.3, label="5-95 % of samples")
    ax_u.plot(t, trajectory.u_mean, lw=1.2, label="mean")
    for sign in (-1, 1):
        ax_u.axhline(sign * plant.u_max, color="k", ls=":", lw=0.8)
    ax_u.set_ylabel(f"{plant.input_name} (|u| <= {plant.u_max:g})")
    ax_u.set_xlabel("time [s]")
    ax_u.legend(loc="upper right", fontsize=8)
    for ax in (ax_y, ax_u):
        ax.grid(True, alpha=0.3)
    params = ", ".join(f"{k}={v:.4g}" for k, v in trajectory.params.items())
    fig.suptitle(f"{plant.name}, scenario {trajectory.scenario}: {trajectory.controller} "
                 f"({params})", fontsize=10)  # fmt: skip
    fig.tight_layout()
    return fig


def _target(targets: dict | None, metric: str) -> float | None:
    """A scenario's limit on ``metric``: its paper target, or its spec bound's (the upper
    side where it has one)."""
    if not targets:
        return None
    if "bounds" not in targets:
        return targets.get(metric)
    for bound in targets["bounds"]:
        if bound["metric"] == metric:
            return bound["upper"] if bound.get("upper") is not None else bound.get("lower")
    return None


def iterations_figure(proposals: list[Proposal], scenarios: dict[str, dict], title: str):
    """Parameters and metrics proposal by proposal (the margins too where the spec bounded
    them); a dotted line where the scenario or the controller changes, each metric's target
    as a red step line."""
    plt = _pyplot()
    names = list(dict.fromkeys(n for p in proposals for n in p.params))
    shown = [*ITERATION_METRICS, *((m, m.replace("_", " ")) for m in MARGIN_METRICS
                                   if any(m in p.metrics for p in proposals))]  # fmt: skip
    fig, axes = plt.subplots(1 + len(shown), 1, sharex=True,
                             figsize=(9, 2.2 * (1 + len(shown))))  # fmt: skip
    x = np.arange(1, len(proposals) + 1)
    for name in names:
        axes[0].plot(x, [p.params.get(name, np.nan) for p in proposals], ".-", lw=1, label=name)
    axes[0].set_ylabel("parameters")
    axes[0].legend(loc="upper right", fontsize=8, ncol=min(len(names), 4))
    for ax, (metric, label) in zip(axes[1:], shown, strict=True):
        values = [p.metrics.get(metric) for p in proposals]
        ax.plot(x, [np.nan if v is None else v for v in values], ".-", lw=1, label=label)
        target = [_target((scenarios.get(p.scenario) or {}).get("targets"), metric)
                  for p in proposals]  # fmt: skip
        ax.step(x, [np.nan if v is None else v for v in target], where="mid", color="tab:red",
                ls="--", lw=1, label="target")  # fmt: skip
        ax.set_ylabel(label)
        ax.legend(loc="upper right", fontsize=8)
    starts = [i + 1 for i in range(1, len(proposals))
              if (proposals[i].scenario, proposals[i].controller)
              != (proposals[i - 1].scenario, proposals[i - 1].controller)]  # fmt: skip
    for ax in axes:
        ax.grid(True, alpha=0.3)
        for s in starts:
            ax.axvline(s - 0.5, color="k", ls=":", lw=0.8)
    for s, p in zip([1, *starts], [proposals[0], *(proposals[s - 1] for s in starts)],
                    strict=True):  # fmt: skip
        axes[0].annotate(f"{p.scenario} {p.controller}", (s, 1.0), fontsize=7, va="bottom",
                         xycoords=("data", "axes fraction"))  # fmt: skip
    axes[-1].set_xlabel("proposal (in the order evaluated)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def task_design(messages, config: RunConfigRecord) -> tuple[Any, dict, str, list, list]:
    """The task's plant (num, den, tau) and its final controller (kind, params, num, den)."""
    from acjax.loops import LOOP_CONTROLLERS
    from plants import parse_transfer_function_text

    num, den, tau = parse_transfer_function_text(config.plant)
    ends = [e for e in records(messages, WorkflowEvent)
            if e.event == "termination" and e.verdict is not None]  # fmt: skip
    final = [e for e in ends if e.params]
    if not final:
        if ends and ends[-1].verdict == "infeasible":
            raise ConfigError(f"the task has no design: it is infeasible ({ends[-1].reason})")
        raise ConfigError("the task's log has no final design (the run did not finish)")
    kind, params = final[-1].controller, final[-1].params
    c_num, c_den = LOOP_CONTROLLERS[kind].transfer_function(params, num, den)
    return (num, den, tau), params, kind, list(c_num), list(c_den)


def _loop(plant: tuple, c_num, c_den):
    import control

    from acjax.internal import delayed_plant

    return control.tf(c_num, c_den) * delayed_plant(*plant)


def _spec(config: RunConfigRecord) -> Spec:
    """The task's spec as its log records it."""
    return Spec(bounds=tuple(Bound.model_validate(b) for b in config.spec or []))


def step_figure(messages, config: RunConfigRecord, title: str):
    """The closed loop's unit step response, the settling-time window and the band of the
    steady-state bound around 1."""
    import control

    plt = _pyplot()
    plant, params, kind, c_num, c_den = task_design(messages, config)
    closed = control.feedback(_loop(plant, c_num, c_den), 1)
    spec = _spec(config)
    ts_lo, ts_hi = max(spec.lower("settling_time"), 0.0), spec.upper("settling_time")
    # a spec with no settling time: python-control's own horizon for the loop
    t = np.linspace(0.0, 1.5 * ts_hi, 2000) if math.isfinite(ts_hi) else None
    response = control.step_response(closed, T=t)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(response.time, np.squeeze(response.outputs), lw=1.5, label="y(t), unit step")
    ax.axhline(1.0, color="k", lw=0.6)
    ess = spec.upper("steady_state_error")
    if math.isfinite(ess):
        ax.axhspan(1 - ess, 1 + ess, color="tab:green", alpha=0.3,
                   label=f"steady-state error <= {ess:g}")  # fmt: skip
    ax.axhspan(0.98, 1.02, color="tab:green", alpha=0.1, label="2 % settling band")
    if math.isfinite(ts_hi):
        ax.axvspan(ts_lo, ts_hi, color="tab:orange", alpha=0.12,
                   label=f"settling window [{ts_lo:.3g}, {ts_hi:.3g}] s")  # fmt: skip
    settled = control.step_info(closed, T=t, SettlingTimeThreshold=0.02)["SettlingTime"]
    if np.isfinite(settled):
        ax.axvline(settled, color="tab:orange", lw=1.2, label=f"2 % settling time {settled:.3g} s")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("output")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    text = ", ".join(f"{k}={v:.4g}" for k, v in params.items())
    ax.set_title(f"{title}: {kind} ({text})", fontsize=10)
    fig.tight_layout()
    return fig


def bode_figure(messages, config: RunConfigRecord, title: str):
    """|C G| in dB and its phase in degrees over frequency, the gain margin marked at the
    phase crossover and the phase margin at the gain crossover (python-control's margin)."""
    import control

    plt = _pyplot()
    plant, params, kind, c_num, c_den = task_design(messages, config)
    loop = _loop(plant, c_num, c_den)
    gm, pm, w180, wc = control.margin(loop)
    centre = [w for w in (wc, w180) if w and np.isfinite(w) and w > 0] or [1.0]
    w = np.logspace(np.log10(min(centre)) - 2.5, np.log10(max(centre)) + 2.5, 1500)
    mag, phase, w = control.frequency_response(loop, w)
    mag, phase = np.squeeze(mag), np.degrees(np.unwrap(np.squeeze(phase)))
    fig, (ax_m, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    ax_m.semilogx(w, 20 * np.log10(mag), lw=1.5, label="|C G|")
    ax_m.axhline(0.0, color="k", lw=0.6)
    ax_p.semilogx(w, phase, lw=1.5, label="phase of C G")
    ax_p.axhline(-180.0, color="k", lw=0.6)
    if np.isfinite(wc) and wc > 0:
        ax_m.axvline(wc, color="tab:blue", ls=":", lw=1)
        phase_c = np.interp(np.log(wc), np.log(w), phase)
        ax_p.annotate("", (wc, -180.0 + pm), (wc, -180.0),
                      arrowprops={"arrowstyle": "<->", "color": "tab:green"})  # fmt: skip
        ax_p.plot([wc], [phase_c], "o", color="tab:green",
                  label=f"phase margin {pm:.1f} deg at {wc:.3g} rad/s")  # fmt: skip
    if np.isfinite(gm) and np.isfinite(w180) and w180 > 0:
        ax_p.axvline(w180, color="tab:red", ls=":", lw=1)
        ax_m.plot([w180], [-20 * np.log10(gm)], "o", color="tab:red",
                  label=f"gain margin {20 * np.log10(gm):.1f} dB at {w180:.3g} rad/s")  # fmt: skip
    else:
        ax_m.plot([], [], " ", label="gain margin infinite: the phase never crosses -180 deg")
    ax_m.set_ylabel("magnitude [dB]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("frequency [rad/s]")
    for ax in (ax_m, ax_p):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(f"{title}: the loop C G under {kind}", fontsize=10)
    fig.tight_layout()
    return fig


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    _pyplot().close(fig)
    return path


def plot_log(source: str | Path, out: str | Path | None = None) -> list[Path]:
    """Every figure of one MCAP log as PNG files under ``out`` (default: beside the log, in
    a folder named after it); their paths."""
    from acjax import resolve_plant
    from acjax.internal import profile_named

    source = Path(source)
    messages, config = read_run(source)
    out = Path(out) if out is not None else source.with_suffix("")
    out.mkdir(parents=True, exist_ok=True)
    if is_task_log(config):
        scenario = next((p.scenario for p in records(messages, Proposal)), source.stem)
        return [_save(step_figure(messages, config, scenario), out / "step.png"),
                _save(bode_figure(messages, config, scenario), out / "bode.png")]  # fmt: skip
    plant = resolve_plant(config.plant, u_max=config.u_max)
    profile = profile_named(config.profile).noise_robust()
    scenarios = scenarios_designed(messages)
    paths = []
    for tr in records(messages, Trajectory):
        fig = scenario_figure(tr, scenarios.get(tr.scenario), plant, profile)
        paths.append(_save(fig, out / f"scenario-{tr.scenario}-{tr.controller}.png"))
    proposals = records(messages, Proposal)
    if proposals:
        title = f"{config.plant} with {config.model}, seed {config.seed}: every proposal"
        paths.append(_save(iterations_figure(proposals, scenarios, title), out / "iterations.png"))
    if not paths:
        raise ConfigError(f"{source} has no proposal yet: nothing to draw")
    return paths
