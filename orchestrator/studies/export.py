"""``acjax export`` and :func:`load_design`: the final design of a run's or a ControlEval
task's MCAP log as the next tool takes it (C(s), its Tustin form, a python-control object,
or state feedback's gain vector with its state names)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from acjax.export import controller_design, difference_equation, tustin
from orchestrator.log.mcap import LogError, records
from orchestrator.log.schema import RunSummary
from orchestrator.studies.plot import is_task_log, read_run, task_design


@dataclass(frozen=True)
class StateFeedback:
    """u = -K x: the gain of each state, in the plant's state order."""

    K: np.ndarray
    states: tuple[str, ...]


def final_design(path: str | Path) -> dict:
    """The log's final design (:func:`acjax.export.controller_design`) with where it comes
    from (``scenario``, ``source``); a LogError when the run stopped before one."""
    messages, config = read_run(path)
    if is_task_log(config):
        _, params, kind, num, den = task_design(messages, config)
        return {"family": kind, "params": params, "num": num, "den": den,
                "scenario": None, "source": "the loop's final design"}  # fmt: skip
    summaries = records(messages, RunSummary)
    if not summaries or not summaries[-1].scenarios:
        raise LogError(f"{path} holds no final design (its run stopped before its summary)")
    last = summaries[-1].scenarios[-1]
    design = last.design
    if design is None:  # a log of a version that wrote no design: build it from the gains
        if not last.best_params:
            raise LogError(f"{path}: the run's last scenario has no design ({last.verdict})")
        from acjax import resolve_plant

        design = controller_design(last.controller, last.best_params, resolve_plant(config.plant))
    return {**design, "scenario": last.id, "source": f"scenario {last.id}'s best design"}


def load_design(path: str | Path):
    """The final design of a run's or a ControlEval task's MCAP log: a
    ``control.TransferFunction`` C(s) (u = C(s) e, e = target - y), or for full-state
    feedback a :class:`StateFeedback` (u = -K x)."""
    design = final_design(path)
    if design["family"] == "FSF":
        return StateFeedback(np.asarray(design["K"], float), tuple(design["states"]))
    import control

    return control.tf(design["num"], design["den"])


def export_text(design: dict, dt: float | None) -> str:
    """C(s) and, with ``dt``, its Tustin difference equation, for a person to read."""
    head = f"{design['family']} ({design['source']}): " + ", ".join(
        f"{k}={v:.6g}" for k, v in design["params"].items()
    )
    if design["family"] == "FSF":
        gains = ", ".join(f"{k:.6g} {s}" for k, s in zip(design["K"], design["states"],
                                                        strict=True))  # fmt: skip
        return f"{head}\nu = -({gains})"
    lines = [head, f"C(s) = {_poly(design['num'])} / {_poly(design['den'])}"]
    if dt is not None:
        b, a = tustin(design["num"], design["den"], dt)
        lines += [f"Tustin, dt = {dt:g} s: b = {_coeffs(b)}, a = {_coeffs(a)}",
                  difference_equation(b, a)]  # fmt: skip
    return "\n".join(lines)


def _coeffs(values) -> str:
    return "[" + ", ".join(f"{v:.10g}" for v in values) + "]"


def _poly(coeffs) -> str:
    degree = len(coeffs) - 1
    terms = []
    for i, c in enumerate(coeffs):
        k = degree - i
        if c == 0:
            continue
        power = "" if k == 0 else ("s" if k == 1 else f"s^{k}")
        terms.append(f"{c:.6g}" + (f" {power}" if power else ""))
    return "(" + " + ".join(terms or ["0"]) + ")"
