"""What a scenario's verdict is compared with: LQR's design and the best input within the
actuator limit under the run's Monte Carlo. Both depend on the plant, the scenario and its
Monte Carlo options (samples, seed, metric profile, solver) only, so every run of a process,
and with a shared folder every run of a study, computes each distinct one once
(:class:`SharedReferences`); each run then takes every sample's best of that input and of its
own designs'."""

from __future__ import annotations

import asyncio
import functools
import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from acjax import AcjaxError, MonteCarloOptions, Scenario, Spec, evaluate
from acjax.internal import STALLED, STEPS, monte_carlo_fingerprint
from acjax.limits import (
    InputLimit,
    MSEBound,
    best_input,
    is_affine,
    judge_inputs,
    mse_lower_bound,
)
from acjax.metrics import METRIC_NAMES
from acjax.problem import MARGIN_METRICS, MAX_ABS_GAIN, uncertainty_loops
from orchestrator.agents.offload import simulate_off_loop

T = TypeVar("T")
#: A mode of the linearisation whose real part exceeds this is unstable
UNSTABLE_REAL = 1e-9


@dataclass(frozen=True)
class MonteCarloSetup:
    """A scenario's Monte Carlo (plant, scenario, and the run's Monte Carlo options): what
    the references depend on, and their key."""

    plant: Any
    scenario: Scenario
    options: MonteCarloOptions

    @functools.cached_property
    def fingerprint(self) -> str:
        """The Monte Carlo's fingerprint (its draws themselves, not the seed that drew them),
        drawn once per setup. Blocking."""
        return monte_carlo_fingerprint(self.plant, self.scenario, self.options)

    def key(self, kind: str) -> str:
        """``kind`` of reference and :attr:`fingerprint`. Blocking (it may draw them)."""
        return f"{kind}-{STEPS}-{STALLED:g}-{self.fingerprint}"


def _lqr_gain(plant) -> tuple[dict[str, float], np.ndarray] | None:
    from acjax.baselines import lqr

    try:
        result = lqr(plant)
    except AcjaxError:
        return None  # LQR does not apply (no FSF, or no stabilising solution)
    if not np.all(np.abs(result.k) <= MAX_ABS_GAIN):  # NaN too: no gain the simulator takes
        return None
    return result.gains, result.k


def lqr_reference(setup: MonteCarloSetup) -> dict | None:
    """LQR's design under ``setup``: ``{"design": "LQR", "params", "metrics"}``, or None
    where LQR does not apply. Blocking."""
    gain = _lqr_gain(setup.plant)
    if gain is None or "FSF" not in setup.plant.controllers():
        return None
    # recorded, as :func:`_lqr_inputs` runs it: one compiled program for both
    means = evaluate(setup.plant, "FSF", gain[0], setup.scenario, setup.options,
                     record=True, internal=True).means()  # fmt: skip
    return {"design": "LQR", "params": gain[0], "metrics": means}


def stabilising_feedback(plant) -> np.ndarray | None:
    """LQR's gain where the plant is open-loop unstable at the operating point (a search of
    open-loop inputs is then badly conditioned, see :mod:`acjax.limits`), else None."""
    from acjax.baselines import linearize

    gain = _lqr_gain(plant)
    if gain is None:
        return None
    a, _ = linearize(plant)
    return gain[1] if np.max(np.linalg.eigvals(a).real) > UNSTABLE_REAL else None


def has_program(setup: MonteCarloSetup) -> bool:
    """Whether the best input under ``setup`` is a convex program (a step affine in state
    and input, a finite actuator limit, a float64 Monte Carlo): then the limit is that
    program's solution, and its dual the certified bound. Blocking."""
    plant, options = setup.plant, setup.options
    return bool(np.isfinite(plant.u_max) and options.dtype == "float64"
                and is_affine(plant, options.solver_for(setup.scenario)))  # fmt: skip


def _lqr_inputs(setup: MonteCarloSetup) -> list[np.ndarray]:
    """LQR's applied input under ``setup`` ([samples, n_steps]), where LQR applies."""
    gain = _lqr_gain(setup.plant)
    if gain is None:
        return []
    lqr_run = evaluate(setup.plant, "FSF", gain[0], setup.scenario, setup.options,
                       record=True, internal=True)  # fmt: skip
    return [lqr_run.u[0]]


def input_limit(setup: MonteCarloSetup) -> InputLimit:
    """The best input found under ``setup``, started from LQR's applied input where LQR
    applies, and searched with :func:`stabilising_feedback`. Blocking."""
    return best_input(setup.plant, setup.scenario, setup.options, starts=_lqr_inputs(setup),
                      feedback=stabilising_feedback(setup.plant))  # fmt: skip


def optimal_limit(setup: MonteCarloSetup, bound: MSEBound) -> InputLimit:
    """The limit of a setup that :func:`has_program`: the program's solution (``bound``'s
    inputs), judged by the Monte Carlo itself beside LQR's applied input; the best input
    searched instead where the solver left a sample short of the optimum
    (:meth:`~acjax.limits.MSEBound.solved`). Blocking."""
    if not bound.solved:
        return input_limit(setup)
    return judge_inputs(setup.plant, setup.scenario, setup.options,
                        [bound.inputs, *_lqr_inputs(setup)], optimal=True)  # fmt: skip


def _save_limit(path: Path, limit: InputLimit) -> None:
    with open(path, "wb") as f:
        np.savez(f, inputs=limit.inputs, optimal=limit.optimal, **limit.per_sample)


def _load_limit(path: Path) -> InputLimit:
    with np.load(path) as data:
        optimal = bool(data["optimal"]) if "optimal" in data.files else False
        return InputLimit({n: data[n] for n in METRIC_NAMES}, data["inputs"], optimal)


def _save_bound(path: Path, bound: MSEBound) -> None:
    with open(path, "wb") as f:
        np.savez(f, bound=bound.bound, primal=bound.primal, inputs=bound.inputs)


def _load_bound(path: Path) -> MSEBound:
    with np.load(path) as data:
        return MSEBound(bound=data["bound"], primal=data["primal"], inputs=data["inputs"])


def _save_json(path: Path, value: dict | None) -> None:
    path.write_text(json.dumps(value))


def _load_json(path: Path) -> dict | None:
    return json.loads(path.read_text())


class SharedReferences:
    """Each distinct reference computed once: in this process (concurrent runs that ask for
    the same one wait for the one computation), and across processes through ``folder``
    (one file per reference, written under a file lock) when one is given."""

    def __init__(self, folder: str | Path | None = None) -> None:
        self.folder = Path(folder) if folder else None
        self._done: dict[str, Any] = {}
        self._pending: dict[str, asyncio.Future] = {}

    async def bound(self, setup: MonteCarloSetup) -> MSEBound:
        """The certified MSE lower bound of ``setup`` (a plant affine in its state and
        input, with an actuator limit)."""
        key = await simulate_off_loop(setup.key, "bound")
        return await self._get(
            key, ".bound.npz",
            lambda: mse_lower_bound(setup.plant, setup.scenario, setup.options),
            _save_bound, _load_bound,
        )  # fmt: skip

    async def reference(self, setup: MonteCarloSetup) -> dict | None:
        key = await simulate_off_loop(setup.key, "lqr")
        return await self._get(key, ".json", lambda: lqr_reference(setup),
                               _save_json, _load_json)  # fmt: skip

    async def limit(self, setup: MonteCarloSetup) -> InputLimit:
        """The limit of ``setup``: the convex program's solution where it :func:`has_program`
        (the bound's primal: computed once for both), else (or where the bound failed: it
        is reported apart) the best input searched."""
        bound = None
        if await simulate_off_loop(has_program, setup):
            try:
                bound = await self.bound(setup)
            except Exception:  # noqa: BLE001  (the bound's own report says why)
                bound = None
        if bound is not None:
            key = await simulate_off_loop(setup.key, "optimum")
            return await self._get(key, ".npz", lambda: optimal_limit(setup, bound),
                                   _save_limit, _load_limit)  # fmt: skip
        key = await simulate_off_loop(setup.key, "limit")
        return await self._get(key, ".npz", lambda: input_limit(setup),
                               _save_limit, _load_limit)  # fmt: skip

    async def _get(self, key: str, suffix: str, compute: Callable[[], T],
                   save: Callable[[Path, T], None], load: Callable[[Path], T]) -> T:  # fmt: skip
        if key in self._done:
            return self._done[key]
        pending = self._pending.get(key)
        if pending is not None and pending.get_loop() is asyncio.get_running_loop():
            return await asyncio.shield(pending)
        future = asyncio.get_running_loop().create_future()
        self._pending[key] = future
        try:
            value = await simulate_off_loop(self._compute, key + suffix, compute, save, load)
        except BaseException as exc:
            future.set_exception(exc)
            future.exception()  # retrieved: a waiter re-raises it, none is fine
            raise
        finally:
            del self._pending[key]
        self._done[key] = value
        future.set_result(value)
        return value

    def _compute(self, name: str, compute: Callable[[], T], save, load) -> T:
        if self.folder is None:
            return compute()
        from filelock import FileLock

        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / name
        with FileLock(str(path) + ".lock"):
            if path.exists():
                return load(path)
            value = compute()
            tmp = path.with_name(path.name + ".tmp")
            save(tmp, value)
            os.replace(tmp, path)  # readers see a whole file or none
            return value


#: The references of every run in this process that names no shared folder
PROCESS_REFERENCES = SharedReferences()
_BY_FOLDER: dict[str, SharedReferences] = {}


def shared_references(folder: str | Path | None) -> SharedReferences:
    """The process's references, shared through ``folder`` when one is given."""
    if folder is None:
        return PROCESS_REFERENCES
    key = str(Path(folder).resolve())
    if key not in _BY_FOLDER:
        _BY_FOLDER[key] = SharedReferences(folder)
    return _BY_FOLDER[key]


@dataclass
class ScenarioReferences:
    """One run's comparisons for each scenario: the shared references, and every sample's
    best of the shared input and of each design reached in that scenario (of every family),
    so that a scenario's limit is the same for every family and at most each design."""

    shared: SharedReferences
    options: MonteCarloOptions
    plant: Any
    #: each Monte Carlo's limit so far, by its key (MonteCarloSetup.key)
    limits: dict[str, InputLimit] = field(default_factory=dict)

    def setup(self, scenario: Scenario) -> MonteCarloSetup:
        return MonteCarloSetup(self.plant, scenario, self.options)

    async def reference(self, scenario: Scenario, spec: Spec) -> dict | None:
        """LQR's design with the misses of ``spec`` (None where LQR does not apply)."""
        reference = await self.shared.reference(self.setup(scenario))
        if reference is None:
            return None
        if any(m in spec.metrics() for m in MARGIN_METRICS):  # LQR's loop, at the input
            gains = np.array([list(reference["params"].values())])
            spread = await simulate_off_loop(self.loop_spread, scenario, gains, spec)
            metrics = reference["metrics"] | {k: float(v.worst[0]) for k, v in spread.items()}
            reference = {**reference, "metrics": metrics}
        misses = spec.only(reference["metrics"]).misses(reference["metrics"])
        return {**reference, "misses": [m.model_dump() for m in misses]}

    def loop_spread(self, scenario: Scenario, gains: np.ndarray, spec: Spec) -> dict:
        """LQR's loop over the scenario's uncertainty set, judged as the designs' are (a
        bound on a loop metric by its worst case)."""
        return uncertainty_loops(self.plant, scenario, self.options).spread("FSF", gains, spec)

    async def bound(self, scenario: Scenario) -> MSEBound | None:
        """The certified lower bound on the scenario's mean MSE over every input within the
        actuator limit, or None where none applies (a step not affine in state and input,
        or no actuator limit)."""
        solver = self.options.solver_for(scenario)
        if not np.isfinite(self.plant.u_max) or not await simulate_off_loop(
                is_affine, self.plant, solver):  # fmt: skip
            return None
        return await self.shared.bound(self.setup(scenario))

    async def limit(self, scenario: Scenario, design) -> tuple[str, InputLimit]:
        """The key of the scenario's Monte Carlo and its limit after ``design`` (its
        recorded Monte Carlo, or None): the shared best input, each sample's better of it
        and of every design so far, searched again from the designs' inputs when one beats
        it on some sample."""
        setup = self.setup(scenario)
        key = await simulate_off_loop(setup.key, "limit")
        limit = self.limits.get(key) or await self.shared.limit(setup)
        if limit.optimal and design is not None:  # a design beats an optimum by round-off
            limit = limit.with_design(design)
        elif design is not None and limit.beaten_by(design).any():
            refined = await simulate_off_loop(
                best_input, self.plant, scenario, self.options, starts=[design.u[0], limit.inputs],
                feedback=stabilising_feedback(self.plant), constant_starts=False,
            )  # fmt: skip
            limit = _better(limit, refined).with_design(design)
        self.limits[key] = limit
        return key, limit


def _better(a: InputLimit, b: InputLimit) -> InputLimit:
    """Each sample's better of two limits."""
    better = b.per_sample["mse"] < a.per_sample["mse"]
    return InputLimit(
        {n: np.where(better, b.per_sample[n], a.per_sample[n]) for n in METRIC_NAMES},
        np.where(better[:, None], b.inputs, a.inputs),
    )
