"""ControlEval tasks (the benchmark of ControlAgent): read from its own JSON files, turned into
a :class:`~acjax.Spec`, and an independent judge of a final design written with
python-control (not the JAX metrics), applying ControlEval's rule with its defects fixed."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from acjax._errors import ConfigError
from acjax._spec import Bound, Miss, Spec

#: Order of the Pade approximation of a task's input delay (ControlEval's own).
PADE_ORDER = 5
#: Every closed-loop pole's real part must be below this (ControlEval's stability test).
MAX_POLE_REAL = -0.01
#: A response that has not settled within python-control's automatic horizon is measured
#: again over this many times the task's longest allowed settling time.
LONG_HORIZON_FACTOR = 20.0


class Task(BaseModel):
    """One ControlEval task; ``category`` is its file's name without ``_data.json``."""

    model_config = ConfigDict(extra="ignore")
    file: str
    category: str
    id: int
    num: list[float] = Field(min_length=1)
    den: list[float] = Field(min_length=2)
    tau: float = Field(default=0.0, ge=0.0)
    phase_margin_min: float
    settling_time_min: float
    settling_time_max: float
    steadystate_error_max: float
    gain_margin_min: float | None = None
    overshoot_max: float | None = None
    scenario: str = ""
    metadata: str = ""

    def spec(self, *, strict: bool = False) -> Spec:
        """ControlEval's rule as a Spec; ``strict`` adds the gain-margin (a ratio) and
        overshoot bounds the files carry but ControlEval does not check."""
        bounds = [
            Bound.at_most("max_pole_real", MAX_POLE_REAL),
            Bound.at_least("phase_margin", self.phase_margin_min),
            Bound.within("settling_time", self.settling_time_min, self.settling_time_max),
            Bound.at_most("steady_state_error", self.steadystate_error_max),
        ]
        if strict and self.gain_margin_min is not None:
            bounds.append(Bound.at_least("gain_margin", self.gain_margin_min))
        if strict and self.overshoot_max is not None:
            bounds.append(Bound.at_most("overshoot", self.overshoot_max))
        return Spec(bounds=tuple(bounds))


def load_tasks(
    paths: list[str | Path], *, categories: list[str] | None = None, ids: list[int] | None = None
) -> list[Task]:
    """The tasks of ControlEval files or folders of them (``*_data.json``), optionally only
    some categories and ids."""
    files: list[Path] = []
    for path in map(Path, paths):
        if path.is_dir():
            files += sorted(path.glob("*_data.json"))
        elif path.is_file():
            files.append(path)
        else:
            raise ConfigError(f"no ControlEval file or folder at {path}")
    if not files:
        raise ConfigError(
            f"no ControlEval task files (*_data.json) in {', '.join(map(str, paths))}"
        )
    tasks = []
    for f in files:
        category = f.name.removesuffix(".json").removesuffix("_data")
        if categories and category not in categories:
            continue
        try:
            rows = json.loads(f.read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"cannot read ControlEval file {f}: {exc}") from None
        for row in rows:
            if ids is not None and row.get("id") not in ids:
                continue
            try:
                tasks.append(Task.model_validate({**row, "file": f.name, "category": category}))
            except ValidationError as exc:
                first = exc.errors()[0]
                field = ".".join(map(str, first["loc"]))
                raise ConfigError(
                    f"{f.name}, task {row.get('id')}: field {field}: {first['msg']}"
                ) from None
    return tasks


class Judgement(BaseModel):
    """The judge's verdict on one design: its metrics and the bounds it misses."""

    success: bool
    metrics: dict[str, float]
    misses: list[Miss]


def plant_tf(task: Task):
    """The task's plant with its whole numerator and, for a delay, the Pade approximation."""
    import control

    plant = control.tf(task.num, task.den)
    if task.tau > 0:
        plant = plant * control.tf(*control.pade(task.tau, PADE_ORDER))
    return plant


def judge(task: Task, ctrl_num, ctrl_den, *, strict: bool = False) -> Judgement:
    """Judge the controller ``ctrl_num / ctrl_den`` on ``task`` with python-control, by
    ControlEval's rule with its defects fixed: stability is checked on the loop with the
    delay (its Pade approximation), the plant keeps every numerator coefficient, and a
    response that has not settled within python-control's automatic horizon is measured over
    a longer one and fails if it still has not settled."""
    import control

    loop = control.tf(ctrl_num, ctrl_den) * plant_tf(task)
    closed = control.feedback(loop, 1)
    poles = control.poles(closed)
    max_real = float(np.max(poles.real)) if poles.size else -math.inf
    gm, pm, _, _ = control.margin(loop)
    metrics: dict[str, float] = {
        "max_pole_real": max_real,
        "phase_margin": float(pm),
        "gain_margin": float(gm),
        "steady_state_error": float(abs(1.0 - control.dcgain(closed))),
        "settling_time": math.inf,
        "overshoot": math.inf,
    }
    if max_real < 0:
        info = control.step_info(closed)
        if not math.isfinite(info["SettlingTime"]):
            horizon = LONG_HORIZON_FACTOR * task.settling_time_max
            t = np.linspace(0.0, horizon, 20001)
            info = control.step_info(closed, T=t)
            if not info["SettlingTime"] < t[-1]:
                info["SettlingTime"] = math.inf
        metrics["settling_time"] = float(info["SettlingTime"])
        metrics["overshoot"] = float(info["Overshoot"])
    misses = task.spec(strict=strict).misses(metrics)  # a NaN metric misses its bound
    return Judgement(success=not misses, metrics=metrics, misses=misses)


#: Steps of the batched step response over twice the longest allowed settling time.
STEP_POINTS = 4000


def evaluate_designs(task: Task, ctrl_num, ctrl_den) -> dict[str, np.ndarray]:
    """The judge's metrics of a batch of controllers ``ctrl_num / ctrl_den`` ([P, k] each)
    on ``task``, computed in JAX in one call per metric family (:mod:`acjax._loops`): margins,
    the closed-loop pole with the largest real part, and the unit-step response over twice
    the longest allowed settling time (a response still outside the band then fails the
    window anyway)."""
    from acjax._loops import closed_loop_poles, loop_tf, margins, step_metrics

    plant = plant_tf(task)
    num, den = loop_tf(
        np.asarray(plant.num[0][0], float), np.asarray(plant.den[0][0], float),
        np.atleast_2d(np.asarray(ctrl_num, float)), np.atleast_2d(np.asarray(ctrl_den, float)),
    )  # fmt: skip
    out = {k: np.asarray(v) for k, v in margins(num, den).items()}
    out["max_pole_real"] = np.asarray(closed_loop_poles(num, den)).real.max(axis=1)
    dt = 2.0 * task.settling_time_max / STEP_POINTS
    step = step_metrics(num, den, dt, n_steps=STEP_POINTS)
    stable = out["max_pole_real"] < 0
    out["settling_time"] = np.where(stable, np.asarray(step["settling_time"]), np.inf)
    out["overshoot"] = np.where(stable, np.asarray(step["overshoot"]), np.inf)
    out["steady_state_error"] = np.asarray(step["steady_state_error"])
    return out
