"""The numbers the paper computes for its agents: improvement and parameter-convergence
analyses (Terminator), exploration statistics (Juror), the best-k list and the score."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from acjax import Bound, Miss, Spec

ANALYSIS_WINDOW = 5  #: "TREND FROM PREVIOUS 5 RESULTS"
CONVERGED_PERCENT = 5.0
BEST_K = 2  #: the logs list two best attempts
BOUNDARY_FRACTION = 0.05  #: "best at a boundary": within 5 % of the range width


@dataclass
class Attempt:
    """One evaluated proposal: its parameters and the Monte Carlo mean of each metric."""

    iteration: int
    params: dict[str, float]
    metrics: dict[str, float]
    stable_fraction: float
    score: float
    strategy: str = "UNKNOWN"
    #: the mean and p05/p95 of the output and command over time, when the evaluation
    #: recorded them (the ``/eval/trajectory`` payload, see ``LadderRun``)
    trajectory: dict | None = field(default=None, repr=False, compare=False)
    #: the linearised loop's metrics over the rung's uncertainty set, where computed:
    #: ``{metric: {nominal, worst, p5, at}}`` (``metrics`` holds the worst)
    loop_metrics: dict | None = field(default=None, repr=False, compare=False)

    @property
    def stable(self) -> bool:
        return self.stable_fraction >= 1.0


#: Added to the score of a candidate that misses its success spec, and per unit of unstable
#: fraction: a design that meets the spec beats every design that does not.
INFEASIBLE_PENALTY = 10.0
NON_FINITE_TERM = 100.0
#: A missed bound's distance, relative to its limit, counts at most this much.
MAX_RELATIVE_MISS = 10.0
MAX_ZERO_CROSSINGS = 5  #: the Terminator's "zero_crossings <= 5"


@functools.lru_cache(maxsize=64)
def success_spec(spec: Spec) -> Spec:
    """What the Terminator's success needs: the design spec, and zero crossings <= 5."""
    return spec.with_bounds(Bound.at_most("zero_crossings", MAX_ZERO_CROSSINGS))


def relative_miss(miss: Miss) -> float:
    """How far outside its bound a metric is, relative to the limit (capped)."""
    if not math.isfinite(miss.by):
        return MAX_RELATIVE_MISS
    scale = abs(miss.limit) if abs(miss.limit) > 1e-9 else 1.0
    return min(miss.by / scale, MAX_RELATIVE_MISS)


def score(metrics: dict[str, float], stable_fraction: float, spec: Spec) -> float:
    """Lower is better: stability, then the spec, then MSE (the paper's priorities).

    ``mse / mse_limit + 10 * unstable fraction``, plus ``10 + the relative distance of every
    missed bound`` (:func:`relative_miss`) when the success spec (:func:`success_spec`) is
    missed. A design that meets the spec thus beats every one that does not; among those
    that do, the lower MSE wins; among those that do not, the one closer to the spec.
    A non-finite MSE counts 100.
    """
    mse, limit = metrics["mse"], spec.upper("mse")
    if not math.isfinite(mse):
        mse_term = NON_FINITE_TERM
    else:
        mse_term = mse / limit if 0 < limit else mse
    misses = success_spec(spec).misses(metrics)
    penalty = INFEASIBLE_PENALTY + sum(map(relative_miss, misses)) if misses else 0.0
    return mse_term + INFEASIBLE_PENALTY * (1.0 - stable_fraction) + penalty


def rank_key(attempt: Attempt) -> tuple:
    """Best-k order: the score (which puts stable, target-meeting, low-MSE attempts first),
    then the earlier iteration."""
    return (attempt.score, attempt.iteration)


def best_k(history: list[Attempt], k: int = BEST_K) -> list[Attempt]:
    return sorted(history, key=rank_key)[:k]


def _pct_change(first: float, last: float) -> float:
    if not (math.isfinite(first) and math.isfinite(last)) or first == 0:
        return 0.0
    return (first - last) / abs(first) * 100.0


def improvement_analysis(window: list[Attempt]) -> dict:
    """% improvement (positive = better) from the first to the last attempt of the window."""
    first, last = window[0].metrics, window[-1].metrics
    return {
        "mse_change": round(_pct_change(first["mse"], last["mse"]), 4),
        "settling_time_change": round(
            _pct_change(first["settling_time"], last["settling_time"]), 4
        ),
        "overshoot_change": round(_pct_change(first["overshoot"], last["overshoot"]), 4),
        "iterations_analyzed": len(window),
    }


def parameter_convergence(window: list[Attempt]) -> dict:
    """Mean |relative change| in % between consecutive attempts, per parameter."""
    changes: dict[str, float] = {}
    for name in window[-1].params:
        values = [a.params[name] for a in window]
        steps = [
            abs(b - a) / max(abs(a), 1e-12) * 100.0
            for a, b in zip(values, values[1:], strict=False)
        ]
        changes[name] = round(float(np.mean(steps)), 4) if steps else 0.0
    max_change = max(changes.values()) if changes else 0.0
    return {
        "parameter_changes": changes,
        "max_change_percent": max_change,
        "converged": bool(len(window) > 1 and max_change <= CONVERGED_PERCENT),
        "iterations_analyzed": len(window),
    }


def exploration_statistics(history: list[Attempt], ranges: dict[str, tuple[float, float]]) -> dict:
    """Per parameter: min/max/mean/std, coverage of the range, whether the best attempt sits
    at a boundary; plus the stable rate over the attempts."""
    best = best_k(history, 1)[0] if history else None
    stats: dict[str, dict] = {}
    for name, (lo, hi) in ranges.items():
        values = np.asarray([a.params[name] for a in history if name in a.params], float)
        width = hi - lo
        if values.size == 0:
            continue
        best_value = best.params.get(name) if best else None
        at_boundary = None
        if best_value is not None:
            if best_value <= lo + BOUNDARY_FRACTION * width:
                at_boundary = "lower"
            elif best_value >= hi - BOUNDARY_FRACTION * width:
                at_boundary = "upper"
        stats[name] = {
            "min": round(float(values.min()), 6),
            "max": round(float(values.max()), 6),
            "mean": round(float(values.mean()), 6),
            "std": round(float(values.std()), 6),
            "coverage": round(float((values.max() - values.min()) / width), 4) if width else 0.0,
            "best": best_value,
            "best_at_boundary": at_boundary,
        }
    stable_rate = float(np.mean([a.stable for a in history])) if history else 0.0
    return {"parameters": stats, "stable_rate": round(stable_rate, 4), "attempts": len(history)}


#: A design that meets its spec scores minus its smallest relative slack, counted up to this
#: much: among met designs the one farthest inside every bound wins (a margin against the
#: independent judge's own sampling of the step response).
MAX_SLACK = 1.0


#: ln(1 / 0.02): a mode exp(sigma t) decays into the 2 % band after this many time constants
SETTLING_TIME_CONSTANTS = math.log(50.0)


def settling_for_search(metrics: dict[str, np.ndarray], window: float) -> np.ndarray:
    """The settling times a loop search scores: the measured ones, and for a stable step that
    has not settled within the ``window`` seconds it was measured over (inf) a finite
    estimate, the slowest closed-loop pole's 2 % decay time ``ln 50 / -max_pole_real``, at
    least ``window``. Without it every unsettled candidate scores alike and a search slides
    to whatever else it can improve (tiny gains with a flat sensitivity peak); with it,
    faster poles score better. Only the score: every reported and judged metric stays inf."""
    measured = np.asarray(metrics["settling_time"], float)
    pole = np.asarray(metrics.get("max_pole_real", np.full_like(measured, np.nan)), float)
    with np.errstate(divide="ignore", invalid="ignore"):
        estimate = np.maximum(SETTLING_TIME_CONSTANTS / -pole, window)
    usable = np.isinf(measured) & (pole < 0) & np.isfinite(estimate)
    return np.where(usable, estimate, measured)


def loop_scores(metrics: dict[str, np.ndarray], spec: Spec, *, window: float) -> np.ndarray:
    """Scores of a batch of loop designs (lower is better), the rule of :func:`score`
    without an MSE: ``-min(smallest relative slack, MAX_SLACK)`` (in [-1, 0]) for a design
    that meets ``spec``, else ``INFEASIBLE_PENALTY`` plus each missed bound's relative
    distance (capped at ``MAX_RELATIVE_MISS``, as :func:`relative_miss`), a step unsettled
    within its ``window`` seconds by :func:`settling_for_search`."""
    if "settling_time" in spec.metrics():
        metrics = {**metrics, "settling_time": settling_for_search(metrics, window)}
    slacks = spec.slacks(metrics)
    if slacks.shape[0] == 0:
        return np.zeros(np.shape(next(iter(metrics.values()))))
    met = np.all(slacks >= 0, axis=0)
    shortfall = np.sum(np.minimum(np.maximum(-slacks, 0.0), MAX_RELATIVE_MISS), axis=0)
    return np.where(
        met, -np.minimum(np.min(slacks, axis=0), MAX_SLACK), INFEASIBLE_PENALTY + shortfall
    )
