"""Plain-text rendering: the one number formatter (CLI, prompts, reports) and the CLI's
tables."""

from __future__ import annotations

import math

#: How tables head each metric
METRIC_LABELS = {
    "mse": "MSE",
    "rmse": "RMSE",
    "settling_time": "settling time [s]",
    "overshoot": "overshoot [%]",
    "rise_time": "rise time [s]",
    "zero_crossings": "error zero crossings",
    "control_zero_crossings": "control zero crossings",
    "control_effort": "control effort",
    "steady_state_error": "steady-state error",
    "stable": "stable",
}


def fmt(value: float | None, digits: int = 4, *, style: str = "auto", unit: str = "") -> str:
    """A number as text: ``inf``, ``-inf`` or ``nan`` where it is not finite (None, JSON's
    null for a time that never happens, reads ``inf``), else ``digits`` after the point
    (``style="f"``), ``digits`` significant digits (``"g"``) or, with ``"auto"``, fixed point
    between 10^-digits and 1e5 and scientific outside; ``unit`` follows a finite number."""
    if value is None:
        return "inf"
    value = float(value)
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if math.isnan(value):
        return "nan"
    if style == "g":
        return f"{value:.{digits}g}{unit}"
    if style == "auto" and value != 0 and (abs(value) >= 1e5 or abs(value) < 10.0**-digits):
        return f"{value:.3e}{unit}"
    return f"{value:.{digits}f}{unit}"


def table(headers: list[str], rows: list[list[str]]) -> str:
    """``rows`` under ``headers`` as a plain-text table with aligned columns."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
    line = "  ".join(h.ljust(w) for h, w in zip(headers, widths, strict=True))
    out = [line, "  ".join("-" * w for w in widths)]
    for r in rows:
        out.append(
            "  ".join(
                c.rjust(w) if i else c.ljust(w)
                for i, (c, w) in enumerate(zip(r, widths, strict=True))
            )
        )
    return "\n".join(out)


def summary_table(summary: dict[str, dict[str, float]]) -> str:
    """A Monte Carlo summary (metric -> statistic -> value) as a plain-text table."""
    from acjax._metrics import METRIC_NAMES

    stats = ("mean", "std", "p05", "p50", "p95", "worst")
    rows = [[METRIC_LABELS[n], *(fmt(summary[n][s]) for s in stats)] for n in METRIC_NAMES]
    return table(["metric", *stats], rows)
