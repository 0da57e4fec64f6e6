"""Linear loops to design: a plant's transfer function with a spec (any plant, through its
linearisation), the batched JAX evaluator the agents design with, and the independent
python-control judge of a final design (ControlEval's rule, its defects fixed)."""

from __future__ import annotations

import abc
import math
import threading
from collections.abc import Sequence
from typing import Annotated, Literal, NamedTuple, final

import jax.numpy as jnp
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from acjax._errors import ConfigError
from acjax._export import integrator_split, split_integrator, tracking_rate
from acjax._loopcontrollers import LoopController
from acjax._loops import (
    CROSSOVER_TIMES_SETTLING,
    clipped_continuous_response,
    clipped_loop_response,
    closed_loop_poles,
    frequency_grid,
    frequency_metrics,
    integrator_ss,
    load_iae,
    loop_metrics,
    loop_tf,
    margins,
    observable_ss,
    output_ss,
    polymul,
    response_metrics,
    same_width,
    tustin_tf,
)
from acjax._names import ANTI_WINDUP, LOOP_METRICS
from acjax._programs import StoredProgram, config_key
from acjax._robust import box_samples, box_vertices, limits, tail, worst_index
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

#: What each anti-windup law does to the integrator of a loop controller C(s) = Ki / s +
#: C0(s) (PI, PID, LEADLAG) while the command is clipped; sampled, the integrator is the
#: Tustin form's Ki dt / (z - 1) and the tracking acts once a sample, at most the excess
ANTI_WINDUP_LAWS = {
    "none": "none (the integrator keeps integrating while the command is clipped)",
    "clamp": "clamp (the integrator Ki/s of C(s) = Ki/s + C0(s) holds while the command is "
             "beyond the limit and Ki e drives it further)",
    "back-calculation": "back-calculation (while the command is clipped, the integrator of "
                        "C(s) = Ki/s + C0(s) tracks it: its rate gains (u - v) / Tt, v the "
                        "command asked for and u the clipped one, Tt = C0(0) / Ki, the "
                        "integral time Kp / Ki of PI and PID)",
}  # fmt: skip


#: A loop with no settling-time bound is measured over this many times its plant's fastest
#: time constant (1 / the largest magnitude of a nonzero pole) ...
HORIZON_TIME_CONSTANTS = 4.0
#: ... and over at least this many times its input delay, or ...
HORIZON_DELAYS = 10.0
#: ... this many seconds when its plant has neither a nonzero pole nor a delay.
DEFAULT_HORIZON_S = 10.0


class LoopPlant(BaseModel):
    """One plant of a loop's uncertainty set: ``num / den`` times a delay ``tau``, and where
    in the set it lies (``K +20 %, T1 -20 %``; empty for the nominal plant)."""

    num: list[Finite]
    den: list[Finite]
    tau: Finite = 0.0
    label: str = ""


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
    #: the actuator limit: the command is clipped to +-u_max (None: no limit)
    u_max: float | None = Field(default=None, gt=0.0, allow_inf_nan=False)
    #: the set-point step the loop follows, in units of the measured output
    step: Finite = Field(default=1.0, gt=0.0)
    #: the controller's sample time: C(z), the Tustin form of C(s), on the zero-order-hold
    #: plant (None: the loop is judged in continuous time)
    controller_dt: float | None = Field(default=None, gt=0.0, allow_inf_nan=False)
    #: the fraction each uncertain parameter is perturbed by, and the extreme plants it
    #: gives (the nominal plant is num, den, tau)
    uncertainty: Finite = Field(default=0.0, ge=0.0, lt=1.0)
    extremes: list[LoopPlant] = Field(default_factory=list)
    #: plants drawn uniformly from the uncertainty box, judged beside the extremes (their
    #: tail reported as the 5th percentile)
    samples: list[LoopPlant] = Field(default_factory=list)
    #: what the integrator of a controller with one does while the command is clipped
    #: (:data:`ANTI_WINDUP_LAWS`; it acts only under an actuator limit)
    anti_windup: Literal[ANTI_WINDUP] = "none"  # type: ignore[valid-type]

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

    def plants(self) -> list[LoopPlant]:
        """The plants a design is judged on: the nominal one, then :attr:`extremes`."""
        return [LoopPlant(num=self.num, den=self.den, tau=self.tau, label="nominal"),
                *self.extremes]  # fmt: skip

    @property
    def u_limit(self) -> float:
        """The actuator limit per unit of the step (inf: none): the unit-step loop's clip."""
        return math.inf if self.u_max is None else self.u_max / self.step

    def conditions(self) -> list[str]:
        """What a design is judged under beyond the nominal continuous loop, in words."""
        out = []
        if self.u_max is not None:
            out.append(f"the command clipped to +-{self.u_max:g} (the actuator limit) on a "
                       f"set-point step of {self.step:g}")  # fmt: skip
        if self.extremes:
            drawn = f" and {len(self.samples)} drawn from the box" if self.samples else ""
            out.append(f"the worst case over the nominal plant and {len(self.extremes)} "
                       f"extreme plants of +-{100 * self.uncertainty:g} % on its uncertain "
                       f"parameters{drawn}")  # fmt: skip
        if self.controller_dt is not None:
            out.append(f"the controller sampled every {self.controller_dt:g} s (C(z), the "
                       "Tustin form of C(s), on the zero-order-hold plant)")  # fmt: skip
        if self.u_max is not None and self.anti_windup != "none":
            out.append(f"anti-windup {ANTI_WINDUP_LAWS[self.anti_windup]}")
        return out

    @property
    def label(self) -> str:
        """How logs and progress lines name the task: ``CATEGORY#ID``."""
        return f"{self.category}#{self.id}"

    @property
    @abc.abstractmethod
    def horizon(self) -> float:
        """The longest settling time the loop may have, in seconds: its step response is
        measured over twice this (:attr:`step_window`), and the default search ranges aim
        at a crossover of ``CROSSOVER_TIMES_SETTLING / horizon``."""

    @property
    def step_window(self) -> float:
        """The seconds over which the loop metrics measure the step response (a response
        that has not settled by then has an infinite settling time): twice the horizon."""
        return 2.0 * self.horizon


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
    horizon: float | None = None, u_max: float | None = None, step: float = 1.0,
    controller_dt: float | None = None, uncertainty: float = 0.0,
    extremes: Sequence[LoopPlant] = (), anti_windup: str = "none",
    samples: Sequence[LoopPlant] = (),
) -> SpecTask:  # fmt: skip
    """The loop of the plant ``num / den`` (times a delay ``tau``) and ``spec`` (a Spec or its
    text, over :data:`LOOP_METRICS`), with the stability bound of ControlEval's rule
    (every closed-loop pole's real part below ``MAX_POLE_REAL``) unless the spec bounds
    ``max_pole_real`` itself; its horizon is the spec's longest settling time or, when it
    bounds none, :func:`natural_horizon`. ``u_max``, ``step``, ``controller_dt``,
    ``uncertainty``, ``extremes`` and ``anti_windup``: what the design is judged under
    (:class:`LoopTask`).
    A ConfigError names a metric no loop has or an option out of range."""
    if isinstance(spec, str):
        spec = Spec.parse(spec, known=LOOP_METRICS)
    unknown = [m for m in spec.metrics() if m not in LOOP_METRICS]
    if unknown:
        raise ConfigError(f"a loop has no metric {unknown[0]!r}; valid: {', '.join(LOOP_METRICS)}")
    if spec.chances():
        raise ConfigError(f"{spec.chances()[0]}: a linear loop is judged on its plants, not on "
                          "Monte Carlo samples; bound its worst case (drop the '@'), or "
                          "design with acjax run")  # fmt: skip
    if anti_windup != "none" and u_max is None:
        raise ConfigError(f"anti-windup {anti_windup!r} acts while the command is clipped: give "
                          "the actuator limit (--u-max)")  # fmt: skip
    if "max_pole_real" not in spec.metrics():
        spec = Spec(bounds=(Bound.at_most("max_pole_real", MAX_POLE_REAL), *spec.bounds))
    longest = spec.upper("settling_time")
    if math.isfinite(longest):
        horizon = longest
    elif horizon is None:
        horizon = natural_horizon(num, den, tau)
    try:
        task = SpecTask(file=name, category=name, id=0, num=list(num), den=list(den),
                        tau=tau, description=description, bounds=spec, horizon_s=horizon,
                        u_max=u_max, step=step, controller_dt=controller_dt,
                        uncertainty=uncertainty, extremes=list(extremes),
                        samples=list(samples), anti_windup=anti_windup)  # fmt: skip
    except ValidationError as exc:
        raise ConfigError(f"{name}: {validation_message(exc)}") from None
    if controller_dt is not None and task.step_window / controller_dt > MAX_DISCRETE_STEPS:
        raise ConfigError(f"{name}: a controller sample time of {controller_dt:g} s is "
                          f"{task.step_window / controller_dt:.0f} samples over the "
                          f"response's {task.step_window:g} s (at most "
                          f"{MAX_DISCRETE_STEPS}): give a longer one")  # fmt: skip
    return task


def plant_task(
    plant, spec: Spec | str, *, u_max: float | None = None, uncertainty: float = 0.0,
    step: float | None = None, controller_dt: float | None = None, anti_windup: str = "none",
) -> SpecTask:  # fmt: skip
    """The loop of ``plant`` and ``spec`` (see :func:`spec_task`). ``plant``: ``tf:[NUM]/[DEN]
    [@TAU]`` (that transfer function, its delay by the judge's Pade approximation), or a
    registered name, ``module:PLANT`` or a :class:`plants.Plant`: the transfer function from
    its input to its measured output of its linearisation at its operating point (the origin,
    by ``jax.jacfwd`` as LQR uses), over half its simulation horizon when the spec bounds no
    settling time. A ConfigError when the plant has no such linearisation.

    Judged under: the actuator limit ``u_max`` (default: a module plant's own; a ``tf:``
    plant has none unless given), a set-point step of ``step`` (default: 1 for ``tf:``, the
    size of a module plant's initial output), the controller sampled every ``controller_dt``,
    the integrator's ``anti_windup`` law and, with ``uncertainty`` F > 0, the extreme plants
    of +-F on each uncertain parameter (:func:`uncertainty_extremes`)."""
    from acjax._plants import resolve_plant
    from plants import parse_transfer_function, parse_transfer_function_text

    if not 0.0 <= uncertainty < 1.0:
        raise ConfigError(f"the uncertainty must be a fraction in [0, 1), got {uncertainty}")
    options = {"u_max": u_max, "controller_dt": controller_dt, "uncertainty": uncertainty,
               "anti_windup": anti_windup}
    if isinstance(plant, str) and plant.startswith("tf:"):
        try:
            num, den, tau = parse_transfer_function_text(plant)
            model = parse_transfer_function(plant) if uncertainty else None
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        extremes = uncertainty_extremes(model, uncertainty) if model is not None else []
        samples = uncertainty_samples(model, uncertainty) if model is not None else []
        return spec_task(num, den, spec, tau=tau, name=plant, step=step or 1.0,
                         extremes=extremes, samples=samples, **options)  # fmt: skip
    plant = resolve_plant(plant)
    num, den = linear_plant(plant)
    description = (
        f"{plant.title}: {plant.description} Linearised at its operating point (every state "
        f"zero), from the input {plant.input_name} to the measured output "
        f"{plant.output_name}."
    )
    options["u_max"] = plant.u_max if u_max is None else u_max
    initial = abs(float(plant.x0[plant.output_index]))
    return spec_task(num, den, spec, name=plant.name, description=description,
                     horizon=plant.horizon / 2, step=step or initial or 1.0,
                     extremes=uncertainty_extremes(plant, uncertainty),
                     samples=uncertainty_samples(plant, uncertainty), **options)  # fmt: skip


#: A sampled loop's step response has at most this many samples
MAX_DISCRETE_STEPS = 100_000


def uncertainty_extremes(plant, fraction: float) -> list[LoopPlant]:
    """The plants at the extremes of ``plant``'s uncertainty box
    (:func:`acjax._robust.box_vertices`), each as its transfer function (a ``tf:`` plant's
    from its physical parameters, a module plant's from its linearisation there)."""
    return _loop_plants(plant, box_vertices(plant, fraction))


def uncertainty_samples(plant, fraction: float) -> list[LoopPlant]:
    """:data:`acjax._robust.BOX_SAMPLES` plants drawn uniformly from ``plant``'s
    uncertainty box (:func:`acjax._robust.box_samples`), as :func:`uncertainty_extremes`."""
    return _loop_plants(plant, box_samples(plant, fraction))


def _loop_plants(plant, points) -> list[LoopPlant]:
    out = []
    for params, label in points:
        num, den, tau = plant_at(plant, params)
        out.append(LoopPlant(num=num, den=den, tau=tau, label=label))
    return out


def plant_at(plant, params) -> tuple[list[float], list[float], float]:
    """(num, den, tau) of ``plant`` with the parameters ``params``: a transfer-function
    plant's own (its delay kept apart), else its linearisation at the origin."""
    from acjax._certify import output_transfer_function
    from acjax._lqr import linearize
    from plants import TransferFunctionPlant

    if isinstance(plant, TransferFunctionPlant):
        num, den, tau = plant.physical_tf(np.asarray(params, float))
        return np.asarray(num, float).tolist(), np.asarray(den, float).tolist(), float(tau)
    a, b = linearize(plant, params)
    num, den = output_transfer_function(a, b, plant.output_index)
    return [float(c) for c in num], [float(c) for c in den], 0.0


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
    #: where in the uncertainty set each metric's worst case lies (none: the nominal plant)
    worst_at: dict[str, str] = {}
    #: under uncertainty, each metric's nominal, worst (``at``) and 5th percentile over the
    #: plants drawn from the box (``p5``, on the worse side)
    spread: dict[str, dict] = {}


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


def worst_case(per_plant: list[dict[str, float]], labels: list[str],
               spec: Spec) -> tuple[dict, dict]:  # fmt: skip
    """The worst value of each metric over the plants' metrics ``per_plant``, and where it
    occurs (``{metric: label}``, only where it is not the nominal plant, the first): for a
    metric ``spec`` bounds, the value with the least slack to its bounds (a window's either
    side), else the largest (the smallest for :data:`SMALLEST_IS_WORST`); a NaN is the worst
    of all."""
    metrics, where = {}, {}
    for name in per_plant[0]:
        values = np.array([m[name] for m in per_plant], float)
        if name in NOMINAL_ONLY:
            metrics[name] = float(values[0])
            continue
        i = int(worst_index(name, values, limits(spec, name)))
        metrics[name] = float(values[i])
        if i > 0 and values[i] != values[0]:
            where[name] = labels[i]
    return metrics, where


def certify_family(task: LoopTask, family, spec: Spec):
    """A :class:`~acjax.limits.Certificate` that no controller of ``family`` meets ``spec``
    on ``task``'s nominal plant (so on none of its plant set, which holds it), or None where
    nothing is proven. Only a continuous loop without delay is certified; the gain margin's
    certificate answers a lower bound on ``gain_margin``'s value, not a chance bound."""
    from acjax._certify import certify_loop

    if task.tau > 0 or task.controller_dt is not None:
        return None
    return certify_loop(task.num, task.den, family,
                        gain_margin_min=spec.lower("gain_margin"))  # fmt: skip


def judge(task: LoopTask, ctrl_num, ctrl_den, *, strict: bool = False) -> Judgement:
    """Judge the controller ``ctrl_num / ctrl_den`` on ``task`` with python-control, by
    ControlEval's rule with its defects fixed: stability is checked on the loop with the
    delay (its Pade approximation), the plant keeps every numerator coefficient, and a
    response that has not settled within python-control's automatic horizon is measured over
    a longer one and fails if it still has not settled. Under the task's conditions: each
    metric is its worst case over :meth:`LoopTask.plants`; with an actuator limit, a step
    whose command exceeds it is simulated again clipped (``scipy.integrate.solve_ivp``), and
    ``control_peak`` is the largest command asked for; with a controller sample time, the
    loop is C(z) (Tustin) on the zero-order-hold plant, ``max_pole_real`` is
    ``ln(max |z|) / dt``."""
    import control

    controller = control.tf(ctrl_num, ctrl_den)
    plants = task.plants()
    windup = _windup_parts(task, ctrl_num, ctrl_den)
    per_plant = [_judge_plant(task, controller, p, windup) for p in plants]
    labels = [p.label for p in plants]
    spec = task.spec(strict=strict)
    drawn = _sampled_metrics(task, ctrl_num, ctrl_den, per_plant[0])
    metrics, where = worst_case(per_plant + drawn, labels + [p.label for p in task.samples],
                                spec)  # fmt: skip
    misses = spec.misses(metrics)  # a NaN metric misses its bound
    spread = {}
    if drawn:
        for name, value in metrics.items():
            values = np.array([d[name] for d in drawn], float)
            spread[name] = {"nominal": per_plant[0][name], "worst": value,
                            "p5": float(tail(name, values)),
                            "at": where.get(name, "nominal")}  # fmt: skip
    return Judgement(success=not misses, metrics=metrics, misses=misses, worst_at=where,
                     spread=spread)  # fmt: skip


def _sampled_metrics(task: LoopTask, ctrl_num, ctrl_den,
                     nominal: dict[str, float]) -> list[dict[str, float]]:  # fmt: skip
    """The metrics of C(s) = ``ctrl_num / ctrl_den`` on each of the task's plants drawn
    from its uncertainty box, by the batched evaluator in one call (which the tests hold to
    this judge); a metric it does not compute there takes the nominal plant's."""
    from acjax._loopcontrollers import Given

    if not task.samples:
        return []
    drawn = task.model_copy(update={"extremes": task.samples, "samples": []})
    family, values = Given.values(ctrl_num, ctrl_den)
    out = LoopEvaluator(drawn, family).per_plant(values)
    return [{name: float(out[name][i, 0]) if name in out else value
             for name, value in nominal.items()} for i in range(1, len(task.samples) + 1)]


class _Windup(NamedTuple):
    """A controller as its clipped step's anti-windup law sees it: ``C = proportional +
    gain / (x - pole)``, the integrator's rate or increment gaining ``tracking (u - v)``
    while the command is clipped (back-calculation)."""

    law: str
    proportional: object  # control.TransferFunction
    gain: float
    tracking: float


def _windup_parts(task: LoopTask, num, den) -> _Windup | None:
    """C(s) = Ki / s + C0(s) of the controller ``num / den`` where the task's anti-windup law
    acts on it (an actuator limit, a pole at the origin), else None."""
    import control

    split = integrator_split(num, den)
    if task.anti_windup == "none" or task.u_max is None or split is None:
        return None
    ki, c0_num, c0_den, rate = split
    return _Windup(task.anti_windup, control.tf(c0_num, c0_den), ki, rate)


def _sampled_windup(windup: _Windup, ts: float) -> _Windup:
    """The Tustin form of C0 + Ki / s: C0(z) + Ki ts / 2 + Ki ts / (z - 1), the tracking once
    a sample (at most the whole excess)."""
    import control

    c0 = windup.proportional
    if c0.den[0][0].size > 1:
        c0 = control.sample_system(c0, ts, "tustin")
    else:
        c0 = control.tf(c0.num[0][0], c0.den[0][0], ts)
    return windup._replace(proportional=c0 + 0.5 * windup.gain * ts, gain=windup.gain * ts,
                           tracking=min(1.0, ts * windup.tracking))  # fmt: skip


def _judge_plant(task: LoopTask, controller, plant: LoopPlant,
                 windup: _Windup | None = None) -> dict[str, float]:  # fmt: skip
    """The judge's metrics of ``controller`` on one plant of the task (``windup``: its
    integrator apart, where an anti-windup law acts on it)."""
    import control

    g = delayed_plant(plant.num, plant.den, plant.tau)
    ts = task.controller_dt
    if ts is not None:
        g = control.sample_system(g, ts, "zoh")
        if controller.den[0][0].size > 1:
            controller = control.sample_system(controller, ts, "tustin")
        else:  # a gain (sample_system would give it a pole and a zero at z = 1)
            controller = control.tf(controller.num[0][0], controller.den[0][0], ts)
        if windup is not None:
            windup = _sampled_windup(windup, ts)
    loop = controller * g
    closed = control.feedback(loop, 1)
    poles = control.poles(closed)
    if ts is None:
        max_real = float(np.max(poles.real)) if poles.size else -math.inf
    else:
        radius = float(np.max(np.abs(poles))) if poles.size else 0.0
        max_real = math.log(radius) / ts if radius > 0 else -math.inf  # 0: deadbeat
    gm, pm, delay = _margins(loop, ts)
    final = float(np.real(control.dcgain(closed)))
    metrics: dict[str, float] = {
        "max_pole_real": max_real,
        "phase_margin": float(pm),
        "gain_margin": float(gm),
        "delay_margin": delay,
        **_robustness(task, controller, g, loop),
        "load_iae": math.inf,
        "steady_state_error": abs(1.0 - final),
        "settling_time": math.inf,
        "overshoot": math.inf,
        "control_peak": math.inf,
    }
    if max_real >= 0:
        return metrics
    window = _time_grid(task, task.step_window)
    load = np.abs(step_outputs(control.feedback(g, controller), window))
    metrics["load_iae"] = float(np.trapezoid(load, window))
    info = _step_info(closed)
    if info is None or not math.isfinite(info["SettlingTime"]):
        t = _time_grid(task, LONG_HORIZON_FACTOR * task.horizon)
        # step_info reads a zero yfinal as none given: the system's own step then
        info = (_step_info(step_outputs(closed, t), T=t, yfinal=final) if final != 0
                else _step_info(closed, T=t))  # fmt: skip
        if info is not None and not info["SettlingTime"] < t[-1]:
            info["SettlingTime"] = math.inf
    t = window
    command = step_outputs(control.feedback(controller, g), t)
    peak = float(np.max(np.abs(command)))
    if peak > task.u_limit:  # the command saturates: the step again, clipped
        for grid in (t, _time_grid(task, LONG_HORIZON_FACTOR * task.horizon)):
            t = grid
            y, command = _clipped_step(controller, g, task.u_limit, t, windup)
            if abs(y[-1] - final) < SETTLING_BAND * abs(final):
                break  # settled by the end (else: still not settled over the long grid)
        peak = float(np.max(np.abs(command)))
        info = _step_info(y, T=t, yfinal=final)
        if info is not None and abs(y[-1] - final) >= SETTLING_BAND * abs(final):
            info["SettlingTime"] = math.inf
    if info is not None:
        metrics["settling_time"] = float(info["SettlingTime"])
        metrics["overshoot"] = float(info["Overshoot"])
    metrics["control_peak"] = peak * task.step
    return metrics


def _margins(loop, ts: float | None) -> tuple[float, float, float]:
    """Gain, phase and delay margins of ``loop`` by ``control.margin``; in discrete time of the
    loop mapped to the w-plane (``z = (1 + w ts / 2) / (1 - w ts / 2)``, the unit circle to
    the imaginary axis with the same gains and phases: ``control.margin`` of a sampled loop
    with an integrator finds a phase crossover at z = 1, where L is infinite), and z = -1,
    where L is real, a phase crossover where L(-1) < 0."""
    import control

    if ts is None:
        gm, pm, _, _ = control.margin(loop)
        return float(gm), float(pm), _delay_margin(loop, lambda w: w)
    num, den = np.asarray(loop.num[0][0], float), np.asarray(loop.den[0][0], float)
    n = max(len(num), len(den)) - 1
    num, den = np.pad(num, (n + 1 - len(num), 0)), np.pad(den, (n + 1 - len(den), 0))
    plus, minus = np.array([ts / 2, 1.0]), np.array([-ts / 2, 1.0])

    def mapped(p):
        return sum(c * np.polymul(np.polynomial.polynomial.polypow(plus[::-1], n - i)[::-1],
                                  np.polynomial.polynomial.polypow(minus[::-1], i)[::-1])
                   for i, c in enumerate(p))  # fmt: skip

    w_plane = control.tf(mapped(num), mapped(den))
    gm, pm, _, _ = control.margin(w_plane)
    nyquist = np.polyval(num, -1.0) / np.polyval(den, -1.0)
    if -math.inf < nyquist < 0 and abs(math.log(1 / abs(nyquist))) < abs(math.log(gm)):
        gm = 1 / abs(nyquist)
    return float(gm), float(pm), _delay_margin(w_plane, lambda w: 2 / ts * np.arctan(w * ts / 2))


def _delay_margin(loop, omega) -> float:
    """The smallest, over ``control.stability_margins``' gain crossovers, of the phase margin
    there (in [0, 360) degrees) over the crossover frequency ``omega(w)``, in seconds."""
    import control

    _, pms, _, _, wgcs, _ = control.stability_margins(loop, returnall=True)
    delays = [math.radians(pm % 360.0) / omega(w) for pm, w in zip(pms, wgcs, strict=True)
              if w > 0]  # fmt: skip
    return float(min(delays)) if delays else math.inf


#: The judge's frequency grid: as the JAX metrics' (acjax._loops.frequency_grid), with this
#: many points, each peak refined on this many between its grid neighbours
JUDGE_FREQUENCY_POINTS, JUDGE_REFINE_POINTS = 4001, 2001


def _robustness(task: LoopTask, controller, plant, loop) -> dict[str, float]:
    """The judge's robustness metrics of one loop: python-control's frequency responses on a
    grid, each peak refined on a dense grid around it; the disk margin by
    ``control.disk_margins`` there (its formula in continuous time); the bandwidth by
    ``brentq`` on python-control's |T|."""
    import control
    from scipy.optimize import brentq

    from acjax._loops import BANDWIDTH_DROP_DB, FREQUENCY_DECADES

    ts = task.controller_dt
    crossover = CROSSOVER_TIMES_SETTLING / task.horizon
    low, high = FREQUENCY_DECADES
    w = np.logspace(np.log10(crossover) - low, np.log10(crossover) + high,
                    JUDGE_FREQUENCY_POINTS)  # fmt: skip
    if ts is not None:
        w = np.append(w[w < math.pi / ts], math.pi / ts)
    s = control.feedback(1, loop)
    t = control.feedback(loop, 1)
    cs = control.feedback(controller, plant)

    def response(system, at):
        return np.asarray(control.frequency_response(system, at).complex).reshape(-1)

    def around(f):
        """The frequencies near the grid's largest value of ``f`` and its largest value."""
        values = f(w)
        i = int(np.argmax(values))
        local = np.geomspace(w[max(i - 1, 0)], w[min(i + 1, len(w) - 1)], JUDGE_REFINE_POINTS)
        return local, float(values[i])

    def peak(system, shift=0.0):
        local, best = around(lambda at: np.abs(response(system, at) - shift))
        return max(best, float(np.max(np.abs(response(system, local) - shift))))

    metrics = {"sensitivity_peak": peak(s), "complementary_peak": peak(t), "noise_gain": peak(cs)}
    if ts is None:  # C S at infinite frequency
        metrics["noise_gain"] = max(metrics["noise_gain"], abs(float(control.ss(cs).D[0, 0])))
    # control.disk_margins of a SISO loop (skew 0, without slycot) is 1 / max |S(jw) - 1/2|:
    # in continuous time that formula on S's responses here (the two agree to 1e-6;
    # disk_margins evaluates a state-space form a point at a time); a sampled loop's own
    if ts is None:
        metrics["disk_margin"] = 1.0 / peak(s, shift=0.5)
    else:
        local, _ = around(lambda at: np.abs(response(s, at) - 0.5))  # the smallest disk
        metrics["disk_margin"] = float(control.disk_margins(loop, local)[0])
    # control.bandwidth's rule, against |T(0)| (it compares the signed DC gain, and does not
    # take a sampled loop): the first frequency 3 dB below, by brentq
    t0 = abs(float(np.real(control.dcgain(t))))
    level = t0 * 10 ** (BANDWIDTH_DROP_DB / 20)
    under = np.abs(response(t, w)) < level
    if not math.isfinite(t0):
        metrics["bandwidth"] = math.nan
    elif not under.any():
        metrics["bandwidth"] = math.inf
    else:
        k = int(np.argmax(under))
        a = w[k - 1] if k else w[0] * 1e-6
        metrics["bandwidth"] = float(brentq(lambda x: abs(response(t, [x])[0]) - level, a, w[k],
                                            xtol=1e-14))  # fmt: skip
    return metrics


#: python-control's 2 % settling band
SETTLING_BAND = 0.02


def _time_grid(task: LoopTask, horizon: float) -> np.ndarray:
    """The judge's time grid over ``horizon``: 20001 points, or in discrete time every
    sample of the controller's period."""
    if task.controller_dt is None:
        return np.linspace(0.0, horizon, 20001)
    return np.arange(int(math.ceil(horizon / task.controller_dt)) + 1) * task.controller_dt


#: The continuous clamp's integrator, held beyond the limit, is ramped from integrating at
#: the limit to held at this fraction of it beyond: the held and the integrating sides meet
#: on a sliding surface that an integrator of a discontinuous right-hand side crosses back
#: and forth forever; the ramp makes it Lipschitz (LSODA, stiff-capable, then slides along
#: it), the command clipped to the limit there anyway.
CLAMP_BAND = 1e-6


def _clipped_step(controller, plant, u_limit: float, t: np.ndarray,
                  windup: _Windup | None = None):  # fmt: skip
    """The unit-step response y and the command asked for (before the clip) at ``t`` of the
    loop with the command clipped to +-``u_limit``: continuous by ``solve_ivp`` (LSODA), or
    sampled, each from python-control's state-space realisations; with ``windup`` the
    controller is its proportional part plus an integrator state the law acts on."""
    import control
    from scipy.integrate import solve_ivp

    if windup is None:
        windup = _Windup("none", controller, 0.0, 0.0)  # an integrator that never moves
    c, g = control.ss(windup.proportional), control.ss(plant)
    ac, bc, cc, dc = (np.asarray(m, float) for m in (c.A, c.B, c.C, c.D))
    ap, bp, cp, dp = (np.asarray(m, float) for m in (g.A, g.B, g.C, g.D))
    bc, cc, bp, cp, dc, dp = bc[:, 0], cc[0], bp[:, 0], cp[0], dc[0, 0], dp[0, 0]
    nc, npl = ac.shape[0], ap.shape[0]
    lift = 1.0 + dc * dp  # the algebraic loop of a plant with a direct term, solved

    def command(xc, xi, xp):
        demand = (cc @ xc + xi + dc * (1.0 - cp @ xp)) / lift
        u = min(max(demand, -u_limit), u_limit)
        return demand, u, cp @ xp + dp * u

    def integrator_input(demand, u, e, band=0.0):
        push = windup.gain * e
        if windup.law == "clamp":  # held beyond the limit (within ``band``: a ramp to held)
            beyond = demand - u_limit if push > 0 else -u_limit - demand
            return push if beyond <= 0 else push * max(0.0, 1.0 - beyond / band) if band else 0.0
        if windup.law == "back-calculation":
            return push + windup.tracking * (u - demand)
        return push

    if controller.isdtime(strict=True):
        xc, xi, xp = np.zeros(nc), 0.0, np.zeros(npl)
        ys, demands = [], []
        for _ in t:
            demand, u, y = command(xc, xi, xp)
            ys.append(y)
            demands.append(demand)
            xi += integrator_input(demand, u, 1.0 - y)
            xc, xp = ac @ xc + bc * (1.0 - y), ap @ xp + bp * u
        return np.asarray(ys), np.asarray(demands)

    def rhs(_, x):
        xc, xi, xp = x[:nc], x[nc], x[nc + 1 :]
        demand, u, y = command(xc, xi, xp)
        rate = integrator_input(demand, u, 1.0 - y, CLAMP_BAND * u_limit)
        return np.concatenate([ac @ xc + bc * (1.0 - y), [rate], ap @ xp + bp * u])

    sol = solve_ivp(rhs, (t[0], t[-1]), np.zeros(nc + 1 + npl), method="LSODA", t_eval=t,
                    rtol=1e-8, atol=1e-10, max_step=(t[-1] - t[0]) / 2000)  # fmt: skip
    out = [command(x[:nc], x[nc], x[nc + 1 :]) for x in sol.y.T]
    return np.array([o[2] for o in out]), np.array([o[0] for o in out])


def step_outputs(system, t: np.ndarray) -> np.ndarray:
    """The unit-step response of the SISO ``system`` at the equispaced times ``t`` (from 0):
    ``control.step_response(system, T=t).outputs`` for a continuous system, without its Python
    step per sample. On python-control's state-space realisation, in blocks of ``m ~
    sqrt(len(t))`` samples: the blocks' starts x_(jm) a block's exact transition apart (one
    matrix exponential of the block's length, x_((j+1)m) = e^(A m dt) x_(jm) + int_0^(m dt)
    e^(A s) B ds), and within a block x_(jm+i) = Ad^i x_(jm) + x_i, with Ad = e^(A dt) and
    its first powers built a step at a time: round-off carried over about 2 sqrt(len(t))
    steps, where python-control's carries it over len(t) (a test holds it to python-control
    and, as accurate, to an ODE solver). A sampled system (a few samples: the controller's
    period) is python-control's own."""
    import control
    from scipy.linalg import expm

    ss = control.ss(system)
    if not ss.isctime():
        return np.asarray(control.step_response(system, T=t).outputs, float).reshape(-1)
    a, b = np.asarray(ss.A, float), np.asarray(ss.B, float)[:, 0]
    c, d = np.asarray(ss.C, float)[0], float(np.asarray(ss.D, float)[0, 0])
    n, count = a.shape[0], len(t)
    if n == 0 or count < 2:  # at rest: y = D u until a first step
        return np.full(count, d)

    def from_rest(seconds: float) -> np.ndarray:  # [[e^(A t), x(t)], [0, 1]]
        m = np.zeros((n + 1, n + 1))
        m[:n, :n], m[:n, n] = a * seconds, b * seconds
        return expm(m)

    dt = (t[-1] - t[0]) / (count - 1)
    block = math.isqrt(count)
    step, stride = from_rest(dt), from_rest(block * dt)
    ad, bd = step[:n, :n], step[:n, n]
    powers, offsets = [np.eye(n)], [np.zeros(n)]  # Ad^i and x_i, i < block
    for _ in range(block - 1):
        powers.append(ad @ powers[-1])
        offsets.append(ad @ offsets[-1] + bd)
    starts = [np.zeros(n)]
    for _ in range(-(-count // block) - 1):
        starts.append(stride[:n, :n] @ starts[-1] + stride[:n, n])
    starts = np.stack(starts)
    x = np.einsum("ikl,jl->jik", np.stack(powers), starts) + np.stack(offsets)[None]
    return x.reshape(-1, n)[:count] @ c + d


def _step_info(response, **kwargs) -> dict | None:
    """``control.step_info`` of a system or of a response, or None where it fails: it raises
    IndexError on a response that never reaches 90 % of its final value within the horizon
    (it has not settled)."""
    import control

    try:
        return control.step_info(response, **kwargs)
    except IndexError:
        return None


#: Steps of the batched step response over twice the longest allowed settling time.
STEP_POINTS = 4000
#: Candidates are judged this many at a time (a batch padded to a multiple of it): one
#: compiled program per loop order whatever the batch, a screen of hundreds or a CMA-ES
#: generation (a larger batch for screens, 64, judged the 100 ControlEval tasks no faster
#: and doubled the programs to compile)
BATCH_MULTIPLE = 16


def plant_coefficients(task: LoopTask) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of the task's plant with its delay's Pade approximation (python-control's
    own, as the judge uses)."""
    return _coefficients(plant_tf(task))


def _coefficients(tf) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(tf.num[0][0], float), np.asarray(tf.den[0][0], float)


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


def _plant_set(task: LoopTask) -> tuple[np.ndarray, np.ndarray]:
    """The task's plants (:meth:`LoopTask.plants`, each with its Pade delay; zero-order-hold
    sampled at the controller's sample time where it has one) as (num, den) [V, width], the
    numerators padded in front; a ConfigError where their orders differ."""
    import control

    rows = []
    for p in task.plants():
        g = delayed_plant(p.num, p.den, p.tau)
        if task.controller_dt is not None:
            g = control.sample_system(g, task.controller_dt, "zoh")
        num, den = _coefficients(g)
        num = np.trim_zeros(num, "f") if np.any(num) else np.zeros(1)
        rows.append((num / den[0], den / den[0]))
    width = len(rows[0][1])
    if any(len(den) != width for _, den in rows):
        raise ConfigError(f"{task.label}: the plants of its uncertainty set differ in order "
                          "(a coefficient vanishes at an extreme)")  # fmt: skip
    nums = np.stack([np.pad(n, (width - len(n), 0)) for n, _ in rows])
    return nums, np.stack([d for _, d in rows])


class LoopEvaluator:
    """The judge's metrics of batches of ``controller`` designs on ``task``, in JAX, one
    compiled call a batch (:func:`acjax._loops.loop_metrics`): margins, the closed-loop pole
    with the largest real part, and the unit-step response over twice the longest allowed
    settling time (a response still outside the band then fails the window anyway). Under
    the task's conditions, as the judge: the worst case over its plants, a step whose
    command exceeds the actuator limit simulated clipped (``control_peak``, the largest
    command asked for), and a sampled controller judged as C(z) on the zero-order-hold
    plant."""

    def __init__(self, task: LoopTask, controller: LoopController) -> None:
        self.task, self.controller = task, controller
        self.plant_num, self.plant_den = plant_coefficients(task)
        self.plant_nums, self.plant_dens = _plant_set(task)
        spec = task.spec()
        if task.controller_dt is not None:
            self.mode, self.dt = "discrete", float(task.controller_dt)
            self.n_steps = int(math.ceil(task.step_window / self.dt))
        else:
            clipped = task.u_max is not None or "control_peak" in spec.metrics()
            self.mode = "clipped" if clipped else "linear"
            self.dt, self.n_steps = task.step_window / STEP_POINTS, STEP_POINTS
        self.frequencies = frequency_grid(CROSSOVER_TIMES_SETTLING / task.horizon,
                                          task.controller_dt)  # fmt: skip
        bounds = [(m, limits(spec, m)) for m in spec.metrics()]
        # the bounds' shape (metrics, sides) is static; their limits are traced, so tasks
        # that differ only in their numbers share one compiled program
        self.bound_signs = tuple((m, tuple(sign for _, sign, _ in b)) for m, b in bounds)
        self.bound_values = np.array([(limit, scale) for _, b in bounds for limit, _, scale in b],
                                     float).reshape(-1, 2)  # fmt: skip
        winds = controller.integrating and task.u_max is not None and self.mode != "linear"
        self.anti_windup = task.anti_windup if winds else "none"
        self.calls = 0

    def __call__(self, values, *, per_plant: bool = False) -> dict[str, np.ndarray]:
        """Metrics of the designs ``values`` [P, len(controller.params)], each an array [P]
        (its worst case over the plants; ``per_plant``: see :meth:`per_plant`)."""
        values = np.atleast_2d(np.asarray(values, float))
        n = values.shape[0]
        size = -(-n // BATCH_MULTIPLE) * BATCH_MULTIPLE
        padded = np.concatenate([values, np.repeat(values[:1], size - n, axis=0)])
        parts = []
        program = loop_program(self.controller, self.n_steps, self.mode, self.bound_signs,
                               self.anti_windup, per_plant)  # fmt: skip
        dt, u_limit = np.asarray(self.dt, float), np.asarray(self.task.u_limit, float)
        with _EXECUTION_LOCK:
            for start in range(0, size, BATCH_MULTIPLE):  # one compiled size for every batch
                part = program(padded[start:start + BATCH_MULTIPLE], self.plant_num,
                               self.plant_den, self.plant_nums, self.plant_dens, dt, u_limit,
                               self.frequencies, self.bound_values)  # fmt: skip
                parts.append({k: np.asarray(v) for k, v in part.items()})
        out = {k: np.concatenate([p[k] for p in parts], axis=-1)[..., :n] for k in parts[0]}
        if "control_peak" in out:
            out["control_peak"] = out["control_peak"] * self.task.step
        self.calls += 1
        return out

    def per_plant(self, values) -> dict[str, np.ndarray]:
        """Every metric of the designs ``values`` on each of the task's plants, [V, P] each
        (no worst case taken)."""
        return self(values, per_plant=True)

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


def loop_program(controller: LoopController, n_steps: int, mode: str, bound_signs: tuple,
                 anti_windup: str, per_plant: bool) -> StoredProgram:  # fmt: skip
    """:func:`_evaluate` of one static configuration, made once for the process and kept on
    disk (:class:`acjax._programs.StoredProgram`). Called as ``program(values, plant_num,
    plant_den, plant_nums, plant_dens, dt, u_limit, w, bound_values)``, every one an array."""
    config = (controller, n_steps, mode, bound_signs, anti_windup, per_plant)
    with _LOOP_PROGRAMS_LOCK:
        program = _LOOP_PROGRAMS.get(config)
        if program is None:
            program = _LOOP_PROGRAMS[config] = _new_loop_program(*config)
        return program


def _new_loop_program(controller: LoopController, n_steps: int, mode: str,
                      bound_signs: tuple, anti_windup: str,
                      per_plant: bool) -> StoredProgram:  # fmt: skip
    # stored only where the family's source is acjax's (in the stored programs' key)
    cls, state = type(controller), controller.program_key()
    key = (config_key("loop metrics", f"{cls.__module__}.{cls.__qualname__}", repr(state),
                      n_steps, mode, repr(bound_signs), anti_windup, per_plant)
           if state is not None and cls.__module__.split(".")[0] == "acjax" else None)  # fmt: skip

    def run(values, plant_num, plant_den, plant_nums, plant_dens, dt, u_limit, w, bound_values):
        return _evaluate(values, plant_num, plant_den, plant_nums, plant_dens, dt, u_limit, w,
                         bound_values, controller, n_steps, mode, bound_signs, anti_windup,
                         per_plant)  # fmt: skip

    return StoredProgram(run, None, key)


def compiled_loop_programs() -> int:
    """How many loop-metric executables this process holds, one per configuration and
    argument shape (what a study of tasks that differ only in their numbers must not grow)."""
    with _LOOP_PROGRAMS_LOCK:
        return sum(program.signatures() for program in _LOOP_PROGRAMS.values())


_LOOP_PROGRAMS: dict[tuple, StoredProgram] = {}
_LOOP_PROGRAMS_LOCK = threading.Lock()


def _evaluate(values, plant_num, plant_den, plant_nums, plant_dens, dt, u_limit, w,
              bound_values, controller: LoopController, n_steps: int, mode: str,
              bound_signs: tuple, anti_windup: str, per_plant: bool = False):  # fmt: skip
    """The loop metrics of the designs ``values`` [P, n], each its worst case over the
    plants ``plant_nums / plant_dens`` [V, w] (``mode``: ``linear``, ``clipped`` or
    ``discrete``, the plants then in powers of z), the robustness metrics on the frequency
    grid ``w`` and ``load_iae`` only where the spec bounds them (the search needs them only
    then, and the judge reports them all), the worst as the spec's bounds say (``bound_signs``
    ``((metric, (sign, ...)), ...)``, each side's limit and scale a row of ``bound_values``,
    as :func:`acjax._robust.limits`), the clipped step's integrator under ``anti_windup``
    (:data:`ANTI_WINDUP_LAWS`); C(s) is set from the nominal plant ``plant_num /
    plant_den``. ``per_plant``: every metric on every plant, [V, P] each."""
    ctrl_num, ctrl_den = controller.tf(values, plant_num, plant_den)
    ctrl_num, ctrl_den = same_width(ctrl_num, ctrl_den)
    n_plants, n = plant_nums.shape[0], values.shape[0]
    ctrl_num, ctrl_den = jnp.tile(ctrl_num, (n_plants, 1)), jnp.tile(ctrl_den, (n_plants, 1))
    g_num, g_den = jnp.repeat(plant_nums, n, axis=0), jnp.repeat(plant_dens, n, axis=0)
    realisation = _controller_ss(ctrl_num, ctrl_den, anti_windup, dt, mode == "discrete")
    if mode == "discrete":
        ctrl_num, ctrl_den = tustin_tf(ctrl_num, ctrl_den, dt)
    num, den = same_width(polymul(ctrl_num, g_num), polymul(ctrl_den, g_den))
    sampled = mode == "discrete"
    bounded = set(LOOP_METRICS) if per_plant else {name for name, _ in bound_signs}
    robust = (frequency_metrics(ctrl_num, ctrl_den, g_num, g_den, w, dt if sampled else None)
              if bounded & set(FREQUENCY_METRICS) else {})  # fmt: skip
    if mode == "discrete":
        out = margins(num, den, dt)
        radius = jnp.max(jnp.abs(closed_loop_poles(num, den)), axis=1)
        out["max_pole_real"] = jnp.log(radius) / dt
        final = jnp.sum(num, axis=1) / jnp.sum(num + den, axis=1)
        y, demand = _clipped(g_num, g_den, realisation, u_limit, n_steps, None, anti_windup)
        step = response_metrics(y, final, dt)
        stable = radius < 1.0
        out["settling_time"] = jnp.where(stable, step["settling_time"], jnp.inf)
        out["overshoot"] = jnp.where(stable, step["overshoot"], jnp.inf)
        out["steady_state_error"] = jnp.abs(1.0 - final)
        out["control_peak"] = _peak(demand, stable)
    else:
        out = loop_metrics(num, den, dt, n_steps=n_steps)
        if mode == "clipped":
            stable = out["max_pole_real"] < 0
            y, demand = _clipped(g_num, g_den, realisation, u_limit, n_steps, dt, anti_windup)
            final = num[:, -1] / (num + den)[:, -1]
            clipped = response_metrics(y, final, dt)
            peak = _peak(demand, stable)
            saturated = peak > u_limit
            for key in ("settling_time", "overshoot"):
                out[key] = jnp.where(saturated & stable, clipped[key], out[key])
            out["control_peak"] = peak
    out.update(robust)
    if "load_iae" in bounded:
        stable = out["max_pole_real"] < 0
        iae = load_iae(ctrl_num, ctrl_den, g_num, g_den, dt, n_steps + 1, sampled)
        out["load_iae"] = jnp.where(stable & jnp.isfinite(iae), iae, jnp.inf)
    if per_plant:
        return {k: v.reshape(n_plants, n) for k, v in out.items()}
    bounds, row = {}, 0
    for name, signs in bound_signs:
        bounds[name] = tuple((bound_values[row + j, 0], sign, bound_values[row + j, 1])
                             for j, sign in enumerate(signs))  # fmt: skip
        row += len(signs)
    return {k: _worst(k, v.reshape(n_plants, n), bounds.get(k, ())) for k, v in out.items()}


def _controller_ss(c_num, c_den, anti_windup: str, dt, sampled: bool):
    """The clipped step's realisation of the controllers C(s) = ``c_num / c_den`` (one
    width; C(z), their Tustin form, where ``sampled``) and its integrator's tracking:
    observable, or with ``anti_windup`` C0 plus its integrator as the last state
    (:func:`acjax._loops.integrator_ss`), Ki dt / (z - 1) sampled (the Tustin form of
    Ki / s, less its direct term Ki dt / 2, which C0(z) takes)."""
    if anti_windup == "none":
        if sampled:
            c_num, c_den = tustin_tf(c_num, c_den, dt)
        if c_num.shape[-1] == 1:  # a constant C = C s / s (or z / z): a state it never moves
            c_num, c_den = (jnp.pad(x, ((0, 0), (0, 1))) for x in (c_num, c_den))
        return output_ss(c_num, c_den), 0.0
    ki, c0_num, c0_den = split_integrator(c_num, c_den, xp=jnp)
    tracking = tracking_rate(ki, c0_num, c0_den, xp=jnp)
    if not sampled:
        return integrator_ss(c0_num, c0_den, ki, 0.0), tracking
    c0_num, c0_den = tustin_tf(c0_num, c0_den, dt)
    c0_num = c0_num + (0.5 * ki * dt)[:, None] * c0_den
    return integrator_ss(c0_num, c0_den, ki * dt, 1.0), jnp.minimum(1.0, dt * tracking)


def _clipped(g_num, g_den, controller: tuple, u_limit, n_steps: int, dt, anti_windup: str):
    """The clipped unit step of the realisation ``controller`` (:func:`_controller_ss`) on G
    (both held over ``dt`` where it is given, else already in powers of z)."""
    plant = observable_ss(*same_width(g_num, g_den))
    realisation, tracking = controller
    if dt is None:
        return clipped_loop_response(plant, realisation, u_limit, n_steps,
                                     anti_windup=anti_windup, tracking=tracking)  # fmt: skip
    return clipped_continuous_response(plant, realisation, u_limit, dt, n_steps,
                                       anti_windup=anti_windup, tracking=tracking)  # fmt: skip


def _peak(demand, stable):
    """The largest command asked for (inf for an unstable loop)."""
    peak = jnp.max(jnp.abs(demand), axis=1)
    return jnp.where(stable & jnp.isfinite(peak), peak, jnp.inf)


#: The metrics of :func:`acjax.loops.frequency_metrics`
FREQUENCY_METRICS = ("sensitivity_peak", "complementary_peak", "disk_margin", "noise_gain",
                     "bandwidth")  # fmt: skip
#: Metrics that are the nominal plant's, not a worst case
NOMINAL_ONLY = ("gain_crossover", "phase_crossover")


def _worst(name: str, values, bounds: tuple):
    """The worst of ``values`` [V, P] over the plants, as :func:`worst_case` picks it
    (``bounds``: the spec's :func:`limits` on the metric); a NaN the worst of all."""
    if name in NOMINAL_ONLY or values.shape[0] == 1:
        return values[0]
    i = worst_index(name, values, bounds, xp=jnp)
    return jnp.take_along_axis(values, i[None, :], axis=0)[0]


def evaluate_designs(task: LoopTask, ctrl_num, ctrl_den) -> dict[str, np.ndarray]:
    """The judge's metrics of a batch of controllers given as ``ctrl_num / ctrl_den``
    ([P, k] each) on ``task``, in JAX: the nominal continuous loop's (ControlEval's; a task
    judged under conditions, :meth:`LoopTask.conditions`, needs :class:`LoopEvaluator`)."""
    if task.conditions():
        raise ConfigError(f"{task.label}: evaluate_designs judges the nominal continuous loop "
                          "only; use LoopEvaluator for its conditions")  # fmt: skip
    plant_num, plant_den = plant_coefficients(task)
    num, den = loop_tf(
        plant_num, plant_den,
        np.atleast_2d(np.asarray(ctrl_num, float)), np.atleast_2d(np.asarray(ctrl_den, float)),
    )  # fmt: skip
    dt = task.step_window / STEP_POINTS
    with _EXECUTION_LOCK:
        metrics = loop_metrics(num, den, dt, n_steps=STEP_POINTS)
        return {k: np.asarray(v) for k, v in metrics.items()}
