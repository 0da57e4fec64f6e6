"""``acjax report``: the paper's Table 4 layout, per-model statistics over seeds, CSV and
Markdown tables, and PNG figures like its Fig. 6, from a sweep directory or one run."""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from acjax import Spec
from acjax.errors import ConfigError
from acjax.internal import fmt
from orchestrator.log.mcap import read_run_log, records
from orchestrator.log.schema import AgentCall, Proposal, RunConfigRecord, RunSummary
from orchestrator.studies.driver import StudyResult, read_manifest

DEFAULT_WEIGHTS = (1.0, 0.01, 0.1)  #: MSE, overshoot (%), settling time (s)


@dataclass
class RunData:
    model: str
    seed: int
    path: Path
    config: RunConfigRecord | None
    proposals: list[Proposal]
    calls: list[AgentCall]
    summary: RunSummary | None


def load_run(path: Path, model: str | None = None, seed: int | None = None) -> RunData:
    messages, _ = read_run_log(path)
    configs = records(messages, RunConfigRecord)
    config = configs[0] if configs else None
    summaries = records(messages, RunSummary)
    return RunData(
        model=model or (config.model if config else "?"),
        seed=seed if seed is not None else (config.seed if config else 0),
        path=path,
        config=config,
        proposals=records(messages, Proposal),
        calls=records(messages, AgentCall),
        summary=summaries[-1] if summaries else None,
    )


def load_runs(source: str | Path) -> list[RunData]:
    """The runs of a sweep folder (through its manifest) or the one run of an MCAP file."""
    source = Path(source)
    if source.is_file():
        return [load_run(source)]
    study = StudyResult.model_validate(read_manifest(source))
    runs = []
    for entry in study.runs.values():
        path = Path(entry.mcap)
        if not path.is_absolute() and not path.exists():
            path = source / entry.model / f"seed{entry.seed}.mcap"
        if path.exists():
            runs.append(load_run(path, entry.model, entry.seed))
    return sorted(runs, key=lambda r: (r.model, r.seed))


def weighted(metrics: dict, weights) -> float:
    values = (metrics["mse"], metrics["overshoot"], metrics["settling_time"])
    if any(v is None or not math.isfinite(v) for v in values):
        return math.inf
    return float(sum(w * v for w, v in zip(weights, values, strict=True)))


def best_proposal(run: RunData, weights) -> Proposal | None:
    stable = [p for p in run.proposals if p.stable_fraction >= 1.0] or run.proposals
    return min(stable, key=lambda p: weighted(p.metrics, weights)) if stable else None


def _spec_for(plant: str, scenario: str) -> Spec | None:
    """The shipped scenario's spec (None: no targets, nothing to reach)."""
    from acjax import load_ladder

    for s in load_ladder(plant):
        if s.id == scenario and s.targets is not None:
            return s.spec()
    return None


def _fmt(v, d=4) -> str:
    return "—" if v is None else fmt(v, d, style="f")


def _best_row(model: str, runs: list[RunData], weights) -> dict | None:
    """Table 4's row of ``model``: its best run's best proposal by the weighted sum."""
    candidates = [(best_proposal(r, weights), r) for r in runs]
    candidates = [(p, r) for p, r in candidates if p is not None]
    if not candidates:
        return None
    p, r = min(candidates, key=lambda pr: weighted(pr[0].metrics, weights))
    m = p.metrics
    return {
        "method": model, **p.params, "MSE": m["mse"], "Mp": m["overshoot"],
        "Ts": m["settling_time"], "Effort": m["control_effort"], "seed": r.seed,
        "iteration": p.iteration, "weighted": weighted(p.metrics, weights),
    }  # fmt: skip


def _mean(values, default=0.0):
    return float(np.mean(values)) if len(values) else default


def _stats_row(model: str, runs: list[RunData], plant: str | None) -> dict:
    """A model's statistics over its runs (seeds)."""
    iters_to_target = []
    for r in runs:
        for i, p in enumerate(r.proposals, 1):
            spec = _spec_for(plant, p.scenario)
            if spec is not None and spec.met(p.metrics):
                iters_to_target.append(i)
                break
    latencies = [c.latency_s for r in runs for c in r.calls if c.latency_s]
    summaries = [r.summary for r in runs if r.summary]
    return {
        "model": model,
        "runs": len(runs),
        "finished": len(summaries),
        "success_rate": _mean([s.success for s in summaries]),
        "reached_target": len(iters_to_target),
        "iterations_to_target_mean": _mean(iters_to_target, None),
        "iterations_mean": _mean([len(r.proposals) for r in runs]),
        "tokens_mean": _mean([s.tokens for s in summaries]),
        "cost_usd_total": float(sum(s.cost_usd for s in summaries)),
        "latency_s_mean": _mean(latencies),
        "repairs_total": int(sum(s.repairs for s in summaries)),
    }


def _markdown(title: str, weights, cols, param_names, table_rows, stats_rows) -> str:
    lines = [
        title,
        "",
        f"Best run per model by the weighted sum {weights[0]:g} MSE + {weights[1]:g} Mp(%) + "
        f"{weights[2]:g} Ts(s) (stable proposals first).",
        "",
        "| " + " | ".join(cols) + " |",
        "|" + "---|" * len(cols),
    ]
    for row in table_rows:
        cells = [
            row["method"],
            *(_fmt(row.get(n), 3) for n in param_names),
            _fmt(row["MSE"]),
            _fmt(row["Mp"], 2),
            _fmt(row["Ts"], 2),
            _fmt(row["Effort"], 1),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "| model | runs | finished | success rate | reached target | iterations to target "
        "| iterations | tokens/run | cost USD | latency s/call | repairs |",
        "|" + "---|" * 11,
    ]
    for s in stats_rows:
        lines.append(
            f"| {s['model']} | {s['runs']} | {s['finished']} | {s['success_rate']:.2f} | "
            f"{s['reached_target']} | {_fmt(s['iterations_to_target_mean'], 1)} | "
            f"{s['iterations_mean']:.1f} | {s['tokens_mean']:.0f} | {s['cost_usd_total']:.4f} | "
            f"{s['latency_s_mean']:.3f} | {s['repairs_total']} |"
        )
    return "\n".join(lines) + "\n"


def write_report(
    source: str | Path, out: str | Path | None = None, *, weights=DEFAULT_WEIGHTS
) -> dict:
    """``table4.csv``, ``stats.csv``, ``report.md`` and the figures of a sweep directory or
    one run, under ``out`` (default SOURCE/report)."""
    runs = load_runs(source)
    if not runs:
        raise ConfigError(f"{source}: the study has no finished run log yet")
    if not any(r.proposals for r in runs):
        raise ConfigError(f"{source}: no run log holds a proposal (nothing to report)")
    source = Path(source)
    out = Path(out) if out else (source.parent if source.is_file() else source) / "report"
    out.mkdir(parents=True, exist_ok=True)
    plant = runs[0].config.plant if runs[0].config else None
    by_model: dict[str, list[RunData]] = defaultdict(list)
    for r in runs:
        by_model[r.model].append(r)
    table_rows = [row for m, rs in by_model.items() if (row := _best_row(m, rs, weights))]
    stats_rows = [_stats_row(m, rs, plant) for m, rs in by_model.items()]
    param_names = [k for k in table_rows[0] if k not in _ROW_FIELDS] if table_rows else []
    lqr_row = _lqr_row(runs[0], weights)
    if lqr_row and set(param_names) <= set(lqr_row):  # an FSF study: LQR is comparable
        table_rows.append(lqr_row)
    paths = {
        "table_csv": out / "table4.csv",
        "stats_csv": out / "stats.csv",
        "markdown": out / "report.md",
    }
    cols = ["method", *param_names, "MSE", "Mp", "Ts", "Effort"]
    with open(paths["table_csv"], "w", newline="") as f:
        w = csv.DictWriter(
            f, fieldnames=[*cols, "seed", "iteration", "weighted"], extrasaction="ignore"
        )
        w.writeheader()
        w.writerows(table_rows)
    with open(paths["stats_csv"], "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(stats_rows[0]))
        w.writeheader()
        w.writerows(stats_rows)
    title = f"# {plant}: {len(runs)} runs, {len(by_model)} models"
    paths["markdown"].write_text(
        _markdown(title, weights, cols, param_names, table_rows, stats_rows)
    )
    paths.update(_figures(by_model, param_names, out))
    paths.update(_best_run_pictures(by_model, table_rows, out))
    return paths


def _best_run_pictures(by_model: dict[str, list[RunData]], table_rows, out: Path) -> dict:
    """``acjax plot``'s figures of each model's best run (Table 4's), under best-MODEL/."""
    from orchestrator.studies.plot import plot_log

    pictures = {}
    for row in table_rows:
        runs = [r for r in by_model.get(row["method"], []) if r.seed == row.get("seed")]
        if runs:
            for i, path in enumerate(plot_log(runs[0].path, out / f"best-{row['method']}")):
                pictures[f"best_{row['method']}_{i}"] = path
    return pictures


#: The columns of a Table 4 row that are not the design's parameters
_ROW_FIELDS = ("method", "MSE", "Mp", "Ts", "Effort", "seed", "iteration", "weighted")


def _lqr_row(run: RunData, weights) -> dict | None:
    """LQR's row: the reference the run's workflow evaluated under the run's own Monte Carlo
    and profile, for the scenario of the run's first proposal (none where the run carries no
    reference: LQR does not apply, or a log of a version that kept none for met scenarios)."""
    if run.summary is None or not run.proposals:
        return None
    scenario_id = run.proposals[0].scenario
    reference = next(
        (s.reference for s in run.summary.designs or run.summary.scenarios
         if s.id == scenario_id and s.reference),
        None,
    )  # fmt: skip
    if reference is None:
        return None
    m = reference["metrics"]
    row = {
        "method": "LQR",
        **reference["params"],
        "MSE": m["mse"],
        "Mp": m["overshoot"],
        "Ts": m["settling_time"],
        "Effort": m["control_effort"],
    }
    row["weighted"] = weighted(m, weights)
    return row


def _figures(by_model: dict[str, list[RunData]], param_names: list[str], out: Path) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def series(runs: list[RunData], get) -> np.ndarray:
        length = max((len(r.proposals) for r in runs), default=0)
        data = np.full((len(runs), length), np.nan)
        for i, r in enumerate(runs):
            for j, p in enumerate(r.proposals):
                v = get(p)
                data[i, j] = v if v is not None and math.isfinite(v) else np.nan
        return data

    paths = {}
    fig, axes = plt.subplots(
        1, max(len(param_names), 1), figsize=(4 * max(len(param_names), 1), 3.2), squeeze=False
    )
    for ax, name in zip(axes[0], param_names, strict=False):
        for model, runs in by_model.items():
            data = series(runs, lambda p, n=name: p.params.get(n))
            if data.size == 0:
                continue
            x = np.arange(1, data.shape[1] + 1)
            mean, std = np.nanmean(data, 0), np.nanstd(data, 0)
            ax.plot(x, mean, label=model)
            ax.fill_between(x, mean - std, mean + std, alpha=0.2)
        ax.set_title(name)
        ax.set_xlabel("iteration")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    paths["figure_params"] = out / "fig_params.png"
    fig.savefig(paths["figure_params"], dpi=100)
    plt.close(fig)

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2))
    for ax, (key, title) in zip(
        axes, [("mse", "MSE"), ("settling_time", "Ts (s)"), ("overshoot", "Mp (%)")], strict=True
    ):
        for model, runs in by_model.items():
            data = series(runs, lambda p, k=key: p.metrics.get(k))
            if data.size:
                ax.plot(np.arange(1, data.shape[1] + 1), np.nanmean(data, 0), label=model)
        ax.set_title(title)
        ax.set_xlabel("iteration")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    paths["figure_metrics"] = out / "fig_metrics.png"
    fig.savefig(paths["figure_metrics"], dpi=100)
    plt.close(fig)
    return paths
