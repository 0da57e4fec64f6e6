"""PNG plots of Monte Carlo trajectories (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_monte_carlo(result, path: str | Path, *, index: int = 0, output_label: str = "y") -> Path:
    """Output mean with its p05-p95 band, and the command u, of candidate ``index``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if result.y is None or result.u is None:
        raise ValueError("plot needs a result evaluated with record=True")
    y, u = result.y[index], result.u[index]
    t = np.arange(y.shape[-1]) * result.dt
    fig, (ax_y, ax_u) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    for ax, data, label in ((ax_y, y, output_label), (ax_u, u, "u")):
        lo, mid, hi = np.percentile(data, [5, 50, 95], axis=0)
        ax.fill_between(t, lo, hi, alpha=0.3, label="p05-p95")
        ax.plot(t, data.mean(axis=0), lw=1.5, label="mean")
        ax.plot(t, mid, lw=0.8, ls="--", label="median")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    ax_y.axhline(0.0, color="k", lw=0.6)
    ax_y.legend(loc="upper right")
    ax_u.set_xlabel("time [s]")
    params = ", ".join(f"{k}={v:g}" for k, v in result.params_dict(index).items())
    fig.suptitle(
        f"{result.plant} {result.controller} ({params}), scenario {result.scenario.id}, "
        f"{result.samples} samples"
    )
    fig.tight_layout()
    path = Path(path)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)  # a new folder is made, as for the logs
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
