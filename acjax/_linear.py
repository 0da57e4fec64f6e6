"""Linear loops to design: a plant's transfer function with a spec (any plant, through its
linearisation), the batched JAX evaluator the agents design with, and the independent
python-control judge of a final design (ControlEval's rule, its defects fixed)."""

from __future__ import annotations

import abc
import functools
import math
import threading
from typing import Annotated, final

import jax
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from acjax._errors import ConfigError
from acjax._loopcontrollers import LoopController
from acjax._loops import loop_metrics, loop_tf
from acjax._names import LOOP_METRICS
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


#: A loop with no settling-time bound is measured over this many times its plant's fastest
#: time constant (1 / the largest magnitude of a nonzero pole) ...
HORIZON_TIME_CONSTANTS = 4.0
#: ... and over at least this many times its input delay, or ...
HORIZON_DELAYS = 10.0
#: ... this many seconds when its plant has neither a nonzero pole nor a delay.
DEFAULT_HORIZON_S = 10.0


class LoopTask(BaseModel, abc.ABC):
    """A linear loop to design: the plant ``num / den`` times an input delay ``tau``, in unity
    negative feedback with the controller, and its spec. Refused: a coefficient that is not
    finite, a denominator whose leading coefficient is zero, an improper plant (a numerator of
    higher degree than the denominator) and a negative delay."""

    model_config = ConfigDict(extra="ignore")
    file: str
    category: str
    id: int
    num: list[Finite] = Field(min_length=1)
    den: list[Finite] = Field(min_length=2)
    tau: Finite = Field(default=0.0, ge=0.0)
    #: what the agents' prompts say of the plant beyond its transfer function
    description: str = ""

    @model_validator(mode="after")
    def _proper_plant(self) -> LoopTask:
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
        return self

    @abc.abstractmethod
    def spec(self, *, strict: bool = False) -> Spec:
        """The bounds a design of this loop must meet."""

    @property
    def label(self) -> str:
        """How logs and progress lines name the task: ``CATEGORY#ID``."""
        return f"{self.category}#{self.id}"

    @property
    @abc.abstractmethod
    def horizon(self) -> float:
        """The longest settling time the loop may have, in seconds: its step response is
        measured over twice this, and the default search ranges aim at a crossover of
        ``CROSSOVER_TIMES_SETTLING / horizon``."""


@final
class SpecTask(LoopTask):
    """A user's loop: any plant and any spec over :data:`LOOP_METRICS` (build one with
    :func:`spec_task`); ``bounds`` always holds the stability bound."""

    bounds: Spec
    horizon_s: Finite = Field(gt=0.0)

    def spec(self, *, strict: bool = False) -> Spec:
        """``bounds`` (``strict`` adds nothing: every bound of a user's spec is checked)."""
        return self.bounds

    @property
    def horizon(self) -> float:
        return self.horizon_s

    @property
    def label(self) -> str:
        """The plant's name (a user's loop is one task)."""
        return self.file


def natural_horizon(num, den, tau: float = 0.0) -> float:
    """The horizon of a loop whose spec bounds no settling time: ``HORIZON_TIME_CONSTANTS``
    times the plant's fastest time constant, at least ``HORIZON_DELAYS`` times its delay,
    else ``DEFAULT_HORIZON_S``."""
    poles = np.roots(np.asarray(den, float))
    speeds = np.abs(poles[np.abs(poles) > 1e-9])
    candidates = []
    if speeds.size:
        candidates.append(HORIZON_TIME_CONSTANTS / float(speeds.max()))
    if tau > 0:
        candidates.append(HORIZON_DELAYS * tau)
    return max(candidates) if candidates else DEFAULT_HORIZON_S


def spec_task(
    num, den, spec: Spec | str, *, tau: float = 0.0, name: str = "loop", description: str = "",
    horizon: float | None = None,
) -> SpecTask:
    """The loop of the plant ``num / den`` (times a delay ``tau``) and ``spec`` (a Spec or its
    text, over :data:`LOOP_METRICS`), with the stability bound of ControlEval's rule
    (every closed-loop pole's real part below ``MAX_POLE_REAL``) unless the spec bounds
    ``max_pole_real`` itself; its horizon is the spec's longest settling time or, when it
    bounds none, :func:`natural_horizon`. A ConfigError names a metric no loop has."""
    if isinstance(spec, str):
        spec = Spec.parse(spec, known=LOOP_METRICS)
    unknown = [m for m in spec.metrics() if m not in LOOP_METRICS]
    if unknown:
        raise ConfigError(f"a loop has no metric {unknown[0]!r}; valid: {', '.join(LOOP_METRICS)}")
    if "max_pole_real" not in spec.metrics():
        spec = Spec(bounds=(Bound.at_most("max_pole_real", MAX_POLE_REAL), *spec.bounds))
    longest = spec.upper("settling_time")
    if math.isfinite(longest):
        horizon = longest
    elif horizon is None:
        horizon = natural_horizon(num, den, tau)
    try:
        return SpecTask(file=name, category=name, id=0, num=list(num), den=list(den),
                        tau=tau, description=description, bounds=spec,
                        horizon_s=horizon)  # fmt: skip
    except ValidationError as exc:
        raise ConfigError(f"{name}: {validation_message(exc)}") from None


def plant_task(plant, spec: Spec | str) -> SpecTask:
    """The loop of ``plant`` and ``spec`` (see :func:`spec_task`). ``plant``: ``tf:[NUM]/[DEN]
    [@TAU]`` (that transfer function, its delay by the judge's Pade approximation), or a
    registered name, ``module:PLANT`` or a :class:`plants.Plant`: the transfer function from
    its input to its measured output of its linearisation at its operating point (the origin,
    by ``jax.jacfwd`` as LQR uses), over half its simulation horizon when the spec bounds no
    settling time. A ConfigError when the plant has no such linearisation."""
    from acjax._plants import resolve_plant
    from plants import parse_transfer_function_text

    if isinstance(plant, str) and plant.startswith("tf:"):
        try:
            num, den, tau = parse_transfer_function_text(plant)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        return spec_task(num, den, spec, tau=tau, name=plant)
    plant = resolve_plant(plant)
    num, den = linear_plant(plant)
    description = (
        f"{plant.title}: {plant.description} Linearised at its operating point (every state "
        f"zero), from the input {plant.input_name} to the measured output "
        f"{plant.output_name}."
    )
    return spec_task(num, den, spec, name=plant.name, description=description,
                     horizon=plant.horizon / 2)  # fmt: skip


def linear_plant(plant) -> tuple[list[float], list[float]]:
    """(num, den) of ``plant`` linearised at the origin, from its input to its measured output;
    a ConfigError naming the plant when its vector field cannot be differentiated there, its
    Jacobians are not finite, or the input does not reach the output."""
    from acjax._certify import output_transfer_function
    from acjax._lqr import linearize

    where = f"plant {plant.name!r} has no linearisation at its operating point"
    try:
        a, b = linearize(plant)
    except Exception as exc:  # the user's vector field, as jax.jacfwd traces it
        raise ConfigError(
            f"{where}: jax.jacfwd cannot differentiate its vector field there "
            f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})"
        ) from None
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ConfigError(f"{where}: its Jacobians there are not finite (a kink or a "
                          "singularity at the origin?)")  # fmt: skip
    num, den = output_transfer_function(a, b, plant.output_index)
    if not np.any(num):
        raise ConfigError(f"{where} that a loop can use: the input does not reach the "
                          f"measured output {plant.output_name} (G(s) = 0)")  # fmt: skip
    return [float(c) for c in num], [float(c) for c in den]


def validation_message(exc: ValidationError) -> str:
    """The first error of a task's validation, as one line naming its field."""
    first = exc.errors()[0]
    field = ".".join(map(str, first["loc"]))
    where = f"field {field}: " if field else ""
    return where + first["msg"].removeprefix("Value error, ")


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


def plant_tf(task: LoopTask):
    """The task's plant with its whole numerator and, for a delay, the Pade approximation."""
    return delayed_plant(task.num, task.den, task.tau)


def judge(task: LoopTask, ctrl_num, ctrl_den, *, strict: bool = False) -> Judgement:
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
            horizon = LONG_HORIZON_FACTOR * task.horizon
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


def plant_coefficients(task: LoopTask) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of the task's plant with its delay's Pade approximation (python-control's
    own, as the judge uses)."""
    plant = plant_tf(task)
    return np.asarray(plant.num[0][0], float), np.asarray(plant.den[0][0], float)


def default_ranges(
    task: LoopTask, controller: LoopController, plant: tuple[np.ndarray, np.ndarray] | None = None
) -> dict[str, tuple[float, float]]:
    """Search ranges of ``controller``'s parameters on ``task``: around a loop crossing over
    at ``CROSSOVER_TIMES_SETTLING / task.horizon``; ``plant``: the task's
    :func:`plant_coefficients` if already built."""
    num, den = plant if plant is not None else plant_coefficients(task)
    w = CROSSOVER_TIMES_SETTLING / task.horizon
    gain = abs(np.polyval(num, 1j * w) / np.polyval(den, 1j * w))
    return controller.ranges(w, float(gain))




class LoopEvaluator:
    """The judge's metrics of batches of ``controller`` designs on ``task``, in JAX, one
    compiled call a batch (:func:`acjax._loops.loop_metrics`): margins, the closed-loop pole
    with the largest real part, and the unit-step response over twice the longest allowed
    settling time (a response still outside the band then fails the window anyway)."""

    def __init__(self, task: LoopTask, controller: LoopController) -> None:
        self.task, self.controller = task, controller
        self.plant_num, self.plant_den = plant_coefficients(task)
        self.dt = 2.0 * task.horizon / STEP_POINTS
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


#: One loop-metrics computation at a time in the process: two of them run concurrently from
#: two Python threads on XLA's CPU client (its LAPACK eigenvalue and linear-solve kernels
#: inside a compiled loop) can wait on each other's intra-op pool forever. Each call is
#: short; the threads still overlap everything else (the search, the judge).
_EXECUTION_LOCK = threading.Lock()


@functools.partial(jax.jit, static_argnums=(4, 5))
def _evaluate(values, plant_num, plant_den, dt, controller: LoopController, n_steps: int):
    ctrl_num, ctrl_den = controller.tf(values, plant_num, plant_den)
    num, den = loop_tf(plant_num, plant_den, ctrl_num, ctrl_den)
    return loop_metrics(num, den, dt, n_steps=n_steps)


def evaluate_designs(task: LoopTask, ctrl_num, ctrl_den) -> dict[str, np.ndarray]:
    """The judge's metrics of a batch of controllers given as ``ctrl_num / ctrl_den``
    ([P, k] each) on ``task``, in JAX (see :class:`LoopEvaluator`)."""
    plant_num, plant_den = plant_coefficients(task)
    num, den = loop_tf(
        plant_num, plant_den,
        np.atleast_2d(np.asarray(ctrl_num, float)), np.atleast_2d(np.asarray(ctrl_den, float)),
    )  # fmt: skip
    dt = 2.0 * task.horizon / STEP_POINTS
    with _EXECUTION_LOCK:
        metrics = loop_metrics(num, den, dt, n_steps=STEP_POINTS)
        return {k: np.asarray(v) for k, v in metrics.items()}
