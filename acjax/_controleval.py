"""ControlEval tasks (the benchmark of ControlAgent): read from its own JSON files, turned into
a :class:`~acjax.Spec`, and an independent judge of a final design written with
python-control (not the JAX metrics), applying ControlEval's rule with its defects fixed."""

from __future__ import annotations

import functools
import json
import math
import threading
from pathlib import Path
from typing import Annotated

import jax
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from acjax._errors import ConfigError
from acjax._loopcontrollers import LoopController
from acjax._loops import loop_metrics, loop_tf
from acjax._spec import Bound, Miss, Spec

#: Order of the Pade approximation of a task's input delay (ControlEval's own).
PADE_ORDER = 5
#: Every closed-loop pole's real part must be below this (ControlEval's stability test).
MAX_POLE_REAL = -0.01
#: A response that has not settled within python-control's automatic horizon is measured
#: again over this many times the task's longest allowed settling time.
LONG_HORIZON_FACTOR = 20.0


#: A number of a task file: finite (JSON's NaN and Infinity are refused)
Finite = Annotated[float, Field(allow_inf_nan=False)]


class Task(BaseModel):
    """One ControlEval task; ``category`` is its file's name without ``_data.json``. Refused
    at load: a coefficient that is not finite, a denominator whose leading coefficient is
    zero, an improper plant (a numerator of higher degree than the denominator), a delay that
    is negative, and an empty settling-time window."""

    model_config = ConfigDict(extra="ignore")
    file: str
    category: str
    id: int
    num: list[Finite] = Field(min_length=1)
    den: list[Finite] = Field(min_length=2)
    tau: Finite = Field(default=0.0, ge=0.0)
    phase_margin_min: Finite
    settling_time_min: Finite
    settling_time_max: Finite
    steadystate_error_max: Finite
    gain_margin_min: Finite | None = None
    overshoot_max: Finite | None = None
    scenario: str = ""
    metadata: str = ""

    @model_validator(mode="after")
    def _plant_and_window(self) -> Task:
        if self.den[0] == 0:
            raise ValueError("den: the leading coefficient is zero (write den from its highest "
                             "nonzero power)")  # fmt: skip
        num = np.trim_zeros(np.asarray(self.num), "f")
        if num.size == 0:
            raise ValueError("num: every coefficient is zero (the plant is G = 0)")
        if num.size > len(self.den):
            raise ValueError(
                f"num: the plant is improper (a numerator of degree {num.size - 1} over a "
                f"denominator of degree {len(self.den) - 1}); a physical plant is proper"
            )
        if not 0 <= self.settling_time_min <= self.settling_time_max:
            raise ValueError(
                f"settling_time_min: the settling-time window [{self.settling_time_min}, "
                f"{self.settling_time_max}] is empty or negative"
            )
        return self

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
            if not isinstance(row, dict):
                raise ConfigError(f"{f}: every task must be a JSON object, got {row!r:.60}")
            try:
                tasks.append(Task.model_validate({**row, "file": f.name, "category": category}))
            except ValidationError as exc:
                first = exc.errors()[0]
                field = ".".join(map(str, first["loc"]))
                where = f"field {field}: " if field else ""
                message = first["msg"].removeprefix("Value error, ")
                raise ConfigError(f"{f}, task {row.get('id')}: {where}{message}") from None
    return tasks


class Judgement(BaseModel):
    """The judge's verdict on one design: its metrics and the bounds it misses."""

    success: bool
    metrics: dict[str, float]
    misses: list[Miss]


def delayed_plant(num, den, tau: float = 0.0):
    """``num / den`` as a python-control transfer function, times the Pade approximation
    (order :data:`PADE_ORDER`) of a delay ``tau`` > 0."""
    import control

    plant = control.tf(num, den)
    if tau > 0:
        plant = plant * control.tf(*control.pade(tau, PADE_ORDER))
    return plant


def plant_tf(task: Task):
    """The task's plant with its whole numerator and, for a delay, the Pade approximation."""
    return delayed_plant(task.num, task.den, task.tau)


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
        info = _step_info(closed)
        if info is None or not math.isfinite(info["SettlingTime"]):
            horizon = LONG_HORIZON_FACTOR * task.settling_time_max
            t = np.linspace(0.0, horizon, 20001)
            info = _step_info(closed, T=t)
            if info is not None and not info["SettlingTime"] < t[-1]:
                info["SettlingTime"] = math.inf
        if info is not None:
            metrics["settling_time"] = float(info["SettlingTime"])
            metrics["overshoot"] = float(info["Overshoot"])
    misses = task.spec(strict=strict).misses(metrics)  # a NaN metric misses its bound
    return Judgement(success=not misses, metrics=metrics, misses=misses)


def _step_info(closed, **kwargs) -> dict | None:
    """``control.step_info``, or None where it fails: it raises IndexError on a response
    that never reaches 90 % of its final value within the horizon (it has not settled)."""
    import control

    try:
        return control.step_info(closed, **kwargs)
    except IndexError:
        return None


#: Steps of the batched step response over twice the longest allowed settling time.
STEP_POINTS = 4000
#: The loop the default search ranges aim at crosses over at this many radians per second
#: times 1 / (the longest allowed settling time) (about a 2 % settling time for good damping).
CROSSOVER_TIMES_SETTLING = 4.0
#: Candidate batches are padded to a multiple of this size: a search (its screens and
#: CMA-ES generations have fixed sizes) compiles once per loop order and size, never per call.
BATCH_MULTIPLE = 16


def plant_coefficients(task: Task) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of the task's plant with its delay's Pade approximation (python-control's
    own, as the judge uses)."""
    plant = plant_tf(task)
    return np.asarray(plant.num[0][0], float), np.asarray(plant.den[0][0], float)


def default_ranges(
    task: Task, controller: LoopController, plant: tuple[np.ndarray, np.ndarray] | None = None
) -> dict[str, tuple[float, float]]:
    """Search ranges of ``controller``'s parameters on ``task``: around a loop crossing over
    at ``CROSSOVER_TIMES_SETTLING / settling_time_max``; ``plant``: the task's
    :func:`plant_coefficients` if already built."""
    num, den = plant if plant is not None else plant_coefficients(task)
    w = CROSSOVER_TIMES_SETTLING / task.settling_time_max
    gain = abs(np.polyval(num, 1j * w) / np.polyval(den, 1j * w))
    return controller.ranges(w, float(gain))


#: One loop-metrics computation at a time in the process: two of them run concurrently from
#: two Python threads on XLA's CPU client (its LAPACK eigenvalue and linear-solve kernels
#: inside a compiled loop) can wait on each other's intra-op pool forever. Each call is
#: short; the threads still overlap everything else (the search, the judge).
_EXECUTION_LOCK = threading.Lock()


class LoopEvaluator:
    """The judge's metrics of batches of ``controller`` designs on ``task``, in JAX, one
    compiled call a batch (:func:`acjax._loops.loop_metrics`): margins, the closed-loop pole
    with the largest real part, and the unit-step response over twice the longest allowed
    settling time (a response still outside the band then fails the window anyway)."""

    def __init__(self, task: Task, controller: LoopController) -> None:
        self.task, self.controller = task, controller
        self.plant_num, self.plant_den = plant_coefficients(task)
        self.dt = 2.0 * task.settling_time_max / STEP_POINTS
        self.calls = 0

    def __call__(self, values) -> dict[str, np.ndarray]:
        """Metrics of the designs ``values`` [P, len(controller.params)], each an array [P]."""
        values = np.atleast_2d(np.asarray(values, float))
        n = values.shape[0]
        size = -(-n // BATCH_MULTIPLE) * BATCH_MULTIPLE
        padded = np.concatenate([values, np.repeat(values[:1], size - n, axis=0)])
        with _EXECUTION_LOCK:
            out = _evaluate(
                padded, self.plant_num, self.plant_den, self.dt, self.controller, STEP_POINTS
            )
            out = {k: np.asarray(v)[:n] for k, v in out.items()}
        self.calls += 1
        return out

    def default_ranges(self) -> dict[str, tuple[float, float]]:
        """:func:`default_ranges` of this task and controller, from the plant built here."""
        return default_ranges(self.task, self.controller, (self.plant_num, self.plant_den))

    def transfer_function(self, params: dict[str, float]) -> tuple[list[float], list[float]]:
        """(num, den) of the controller ``params`` as lists (what the results report)."""
        with _EXECUTION_LOCK:
            return self.controller.transfer_function(params, self.plant_num, self.plant_den)


@functools.partial(jax.jit, static_argnums=(4, 5))
def _evaluate(values, plant_num, plant_den, dt, controller: LoopController, n_steps: int):
    ctrl_num, ctrl_den = controller.tf(values, plant_num, plant_den)
    num, den = loop_tf(plant_num, plant_den, ctrl_num, ctrl_den)
    return loop_metrics(num, den, dt, n_steps=n_steps)


def evaluate_designs(task: Task, ctrl_num, ctrl_den) -> dict[str, np.ndarray]:
    """The judge's metrics of a batch of controllers given as ``ctrl_num / ctrl_den``
    ([P, k] each) on ``task``, in JAX (see :class:`LoopEvaluator`)."""
    plant_num, plant_den = plant_coefficients(task)
    num, den = loop_tf(
        plant_num, plant_den,
        np.atleast_2d(np.asarray(ctrl_num, float)), np.atleast_2d(np.asarray(ctrl_den, float)),
    )  # fmt: skip
    dt = 2.0 * task.settling_time_max / STEP_POINTS
    return {k: np.asarray(v) for k, v in loop_metrics(num, den, dt, n_steps=STEP_POINTS).items()}
