"""The public evaluation entry point: candidate gains x Monte Carlo samples in one compiled
call, with per-candidate summaries (mean, std, p05/p50/p95, worst, stable fraction)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from acjax._config import require_x64
from acjax._controllers import CONTROLLER_KINDS, Controller, make_controller
from acjax._errors import ConfigError, InternalError, SolverError
from acjax._metrics import (
    HIGHER_IS_BETTER,
    METRIC_NAMES,
    MetricProfile,
    PaperProfile,
    profile_named,
)
from acjax._names import DEFAULT_SAMPLES, MAX_ABS_GAIN, MAX_SAMPLES
from acjax._plants import resolve_plant
from acjax._scenario import Scenario
from acjax._simulate import ScenarioArrays, batch_simulator
from acjax._solvers import Solver, solver_named
from plants import Plant

SUMMARY_STATS = ("mean", "std", "p05", "p50", "p95", "worst")
DTYPES = {"float64": jnp.float64, "float32": jnp.float32}


@dataclass(frozen=True, kw_only=True)
class MonteCarloOptions:
    """How a Monte Carlo is drawn and judged, passed whole to :func:`evaluate`: ``samples``
    draws of a scenario from ``seed``, metrics by ``profile``, integrated by ``solver`` (None:
    the scenario's own) in ``dtype``. A profile or solver may be given by name (``"standard"``,
    ``"rk4"``); every field is checked here, a bad one a :class:`ConfigError`."""

    samples: int = DEFAULT_SAMPLES
    seed: int = 0
    profile: MetricProfile = PaperProfile()
    solver: Solver | None = None
    dtype: str = "float64"

    def __post_init__(self) -> None:
        for name in ("samples", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise ConfigError(f"{name} must be an integer, got {value!r}")
        if not 1 <= self.samples <= MAX_SAMPLES:
            raise ConfigError(f"samples must be in [1, {MAX_SAMPLES}], got {self.samples}")
        if self.seed < 0:
            raise ConfigError(f"seed must be >= 0, got {self.seed}")
        if self.dtype not in DTYPES:
            raise ConfigError(f"unknown dtype {self.dtype!r}; valid: {', '.join(DTYPES)}")
        try:
            object.__setattr__(self, "profile", profile_named(self.profile))
            if self.solver is not None:
                object.__setattr__(self, "solver", solver_named(self.solver))
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        object.__setattr__(self, "samples", int(self.samples))
        object.__setattr__(self, "seed", int(self.seed))

    def solver_for(self, scenario: Scenario) -> Solver:
        """The solver of a Monte Carlo of ``scenario``: these options', else the scenario's."""
        try:
            return self.solver or solver_named(scenario.solver)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None

    def replace(self, **changes) -> MonteCarloOptions:
        """These options with ``changes`` (checked again)."""
        return dataclasses.replace(self, **changes)


def _percentile(values: np.ndarray, q: float) -> float:
    if np.all(np.isfinite(values)):
        return float(np.percentile(values, q))
    # Linear interpolation breaks on inf - inf; rank on the sorted values instead.
    ordered = np.sort(values)
    pos = q / 100.0 * (len(ordered) - 1)
    lo, hi = ordered[math.floor(pos)], ordered[math.ceil(pos)]
    if np.isinf(lo) or np.isinf(hi):
        return float(hi if np.isinf(hi) else lo)
    return float(lo + (hi - lo) * (pos - math.floor(pos)))


def summarize(name: str, values: np.ndarray) -> dict[str, float]:
    """Summary statistics of one metric over the Monte Carlo samples."""
    values = np.asarray(values, dtype=np.float64)
    any_inf = bool(np.any(np.isinf(values)))
    mean = float(np.mean(values))
    std = math.inf if any_inf else float(np.std(values))
    worst = float(np.min(values) if name in HIGHER_IS_BETTER else np.max(values))
    return {
        "mean": mean,
        "std": std,
        "p05": _percentile(values, 5),
        "p50": _percentile(values, 50),
        "p95": _percentile(values, 95),
        "worst": worst,
    }


@dataclass(frozen=True)
class MonteCarloResult:
    """Per-sample metrics ``[P, N]`` of P candidates under N Monte Carlo samples."""

    plant: str
    controller: str
    param_names: tuple[str, ...]
    params: np.ndarray
    scenario: Scenario
    samples: int
    seed: int
    profile: str  #: the metric profile's name
    solver: str  #: the solver's name
    dt: float
    per_sample: dict[str, np.ndarray]
    y: np.ndarray | None = None
    u: np.ndarray | None = None
    #: [P, N]: the samples whose adaptive solver could not finish a step (each counted as
    #: failed there: not stable, its metrics over the steps before)
    solver_failed: np.ndarray | None = None
    _summaries: dict[int, dict[str, dict[str, float]]] = field(default_factory=dict, repr=False)

    @property
    def population(self) -> int:
        return int(self.params.shape[0])

    def params_dict(self, i: int = 0) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.param_names, self.params[i], strict=True)}

    def summary(self, i: int = 0) -> dict[str, dict[str, float]]:
        if i not in self._summaries:
            self._summaries[i] = {
                name: summarize(name, self.per_sample[name][i]) for name in METRIC_NAMES
            }
        return self._summaries[i]

    def means(self, i: int = 0) -> dict[str, float]:
        """Monte Carlo mean of every metric (inf if any sample never settles)."""
        return {name: float(np.mean(self.per_sample[name][i])) for name in METRIC_NAMES}

    def stable_fraction(self, i: int = 0) -> float:
        return float(np.mean(self.per_sample["stable"][i]))

    def to_json(self, i: int = 0) -> dict:
        """The ``acjax simulate --json`` object; non-finite numbers (never settled) are null."""
        return {
            "plant": self.plant,
            "controller": self.controller,
            "params": self.params_dict(i),
            "scenario": self.scenario.id,
            "samples": self.samples,
            "profile": self.profile,
            "metrics": {
                name: {k: json_number(v) for k, v in stats.items()}
                for name, stats in self.summary(i).items()
            },
            "stable_fraction": self.stable_fraction(i),
        }


def json_number(value: float) -> float | None:
    """JSON has no infinity: a time that never happens is written as null."""
    return float(value) if math.isfinite(value) else None


def gains_matrix(
    controller: Controller, params: Mapping[str, float] | Sequence[Mapping[str, float]]
) -> np.ndarray:
    """Validate parameter dicts against the controller's names; returns ``[P, G]``."""
    rows = [params] if isinstance(params, Mapping) else list(params)
    if not rows:
        raise ConfigError("no parameter sets given")
    names = controller.param_names
    out = np.empty((len(rows), len(names)))
    for r, row in enumerate(rows):
        unknown = set(row) - set(names)
        missing = [n for n in names if n not in row]
        if unknown or missing:
            raise ConfigError(
                f"{controller.kind} takes parameters {', '.join(names)}; "
                + (f"unknown: {', '.join(sorted(unknown))}" if unknown else "")
                + ("; " if unknown and missing else "")
                + (f"missing: {', '.join(missing)}" if missing else "")
            )
        for c, n in enumerate(names):
            out[r, c] = checked_gain(n, row[n])
    return out


def checked_gain(name: str, value, *, option: str = "parameter") -> float:
    """``value`` of the gain ``name`` as a float: a number, finite, of magnitude at most
    :data:`MAX_ABS_GAIN`; else a ConfigError that names ``option``, the gain and the value."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{option} {name}={value!r} is not a number") from None
    if not abs(number) <= MAX_ABS_GAIN:  # NaN too
        raise ConfigError(f"{option} {name}={value!r} must be finite with |{name}| <= "
                          f"{MAX_ABS_GAIN:g}")  # fmt: skip
    return number


def evaluate(
    plant: Plant | str,
    controller: str | Controller,
    params: Mapping[str, float] | Sequence[Mapping[str, float]] | np.ndarray,
    scenario: Scenario,
    options: MonteCarloOptions | None = None,
    *,
    samples: int | None = None,
    seed: int | None = None,
    profile: MetricProfile | str | None = None,
    solver: Solver | str | None = None,
    dtype: str | None = None,
    record: bool = False,
    internal: bool = False,
) -> MonteCarloResult:
    """Simulate P candidate parameter sets under ``options.samples`` Monte Carlo draws of
    ``scenario`` in one compiled call and return per-sample metrics.

    ``options``: the Monte Carlo's :class:`MonteCarloOptions` (its defaults when None); a
    keyword among ``samples``, ``seed``, ``profile``, ``solver`` and ``dtype`` overrides its
    field. Every argument is checked as the user's input (a bad one is a
    :class:`ConfigError`), and an adaptive solver that cannot finish a step is a
    :class:`SolverError` saying what to do. ``internal``: the arguments are acjax's own (its
    agents' validated proposals, the limit search's inputs), so a bad one is an
    :class:`InternalError`, a bug, and a sample whose solver failed counts as failed
    (``solver_failed``) instead: a proposal never ends a run."""
    overrides = {"samples": samples, "seed": seed, "profile": profile, "solver": solver,
                 "dtype": dtype}  # fmt: skip
    overrides = {k: v for k, v in overrides.items() if v is not None}
    try:
        options = (options or MonteCarloOptions()).replace(**overrides)
        plant, controller, gains = _checked(plant, controller, params)
    except ConfigError as exc:
        if internal:
            raise InternalError(f"acjax passed evaluate a bad argument: {exc}") from exc
        raise
    result = _simulate(plant, controller, gains, scenario, options, record=record)
    failed = result.solver_failed
    if not internal and failed.any():  # the user's own call: say so, and what to do
        raise SolverError(
            f"{result.solver} failed on {int(failed.sum())} of {failed.size} trajectories "
            f"(step-size controller hit max_steps); try a smaller dt or --solver rk4"
        )
    return result


def _checked(plant, controller, params):
    """evaluate's arguments checked: (plant, controller, gains [P, G])."""
    plant = resolve_plant(plant)
    if isinstance(controller, str):
        if controller.upper() not in CONTROLLER_KINDS:
            raise ConfigError(
                f"unknown controller {controller!r}; valid: {', '.join(CONTROLLER_KINDS)}"
            )
        controller = make_controller(controller, plant)
    if isinstance(params, np.ndarray):
        gains = np.atleast_2d(np.asarray(params, dtype=np.float64))
        n_names = len(controller.param_names)
        if gains.ndim != 2 or gains.shape[1] != n_names:
            raise ConfigError(f"{controller.kind} gains must be an array [P, {n_names}] (one "
                              f"column a parameter), got shape {np.shape(params)}")  # fmt: skip
        bad = np.count_nonzero(~np.isfinite(gains) | (np.abs(gains) > MAX_ABS_GAIN))
        if bad:
            raise ConfigError(f"{controller.kind} gains must be finite with magnitude <= "
                              f"{MAX_ABS_GAIN:g}: {bad} of {gains.size} are not")  # fmt: skip
    else:
        gains = gains_matrix(controller, params)
    return plant, controller, gains


def sampled_parameters(plant, scenario: Scenario, options: MonteCarloOptions) -> np.ndarray:
    """The plant parameters [N, p] of each of the N samples of :func:`evaluate`'s Monte Carlo
    of ``scenario`` under ``options`` (the same draws, whatever the controller)."""
    from acjax._simulate import sample_draws

    plant = resolve_plant(plant)
    require_x64(options.dtype)
    dtype = DTYPES[options.dtype]
    n_steps = int(round((scenario.horizon or plant.horizon) / (scenario.dt or plant.dt)))
    draws = sample_draws(plant, ScenarioArrays.from_scenario(scenario, dtype), options.seed,
                         options.samples, n_steps, dtype)  # fmt: skip
    return np.asarray(draws[1], np.float64).T


def _simulate(plant, controller, gains, scenario, options: MonteCarloOptions, *,
              record, paired: bool = False) -> MonteCarloResult:  # fmt: skip
    """The Monte Carlo of checked arguments (see :func:`evaluate`); ``paired``: gains
    [P, N, G], each sample simulated with its own row (acjax's own inputs only)."""
    samples, seed, profile, dtype = options.samples, options.seed, options.profile, options.dtype
    solver = options.solver_for(scenario)
    require_x64(dtype)
    controller = controller.for_reference(scenario.reference)
    jdtype = DTYPES[dtype]
    horizon = scenario.horizon or plant.horizon
    dt = scenario.dt or plant.dt
    n_steps = int(round(horizon / dt))
    fn = batch_simulator(
        plant,
        controller,
        solver=solver,
        profile=profile,
        n_steps=n_steps,
        n_samples=samples,
        record=record,
        paired=paired,
    )
    out = fn(  # host inputs; the seed stands for jax.random.key(seed), made on the host
        np.asarray(gains, jdtype),
        ScenarioArrays.from_scenario(scenario, jdtype),
        seed,
        np.asarray(dt, jdtype),
        np.asarray(scenario.reference, jdtype),  # the set-point: 0 regulates
    )
    out = jax.device_get(out)  # one transfer for the whole result tree
    return MonteCarloResult(
        plant=plant.name,
        controller=controller.kind,
        param_names=controller.param_names,
        params=gains,
        scenario=scenario,
        samples=samples,
        seed=seed,
        profile=profile.name,
        solver=solver.name,
        dt=dt,
        per_sample={
            name: np.asarray(out["metrics"][i], dtype=np.float64)
            for i, name in enumerate(METRIC_NAMES)
        },
        y=np.asarray(out["y"]) if record else None,
        u=np.asarray(out["u"]) if record else None,
        solver_failed=~np.asarray(out["solver_ok"], bool),
    )
