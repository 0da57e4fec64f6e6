"""The best input within the actuator limit: for each Monte Carlo sample, with its initial
state, parameters and noise known in advance, the input sequence within +-u_max that
minimises the output's MSE, found by trajectory optimisation (optax Adam) through the
differentiable simulator. No causal controller judged by the same Monte Carlo can beat the
true optimum of that problem; local optimisation finds an upper bound of it, which is why
the result is "best found", and why every input a controller applied in that Monte Carlo
(LQR's, each design's) is a start and a candidate too: the limit is never above any of them.

The input optimised is the one applied to the plant (after the actuator's disturbance and
saturation): a controller's command is unbounded before saturation, so any applied sequence
within +-u_max is one some command produces, and the disturbance changes nothing.

An open-loop input through an unstable plant is badly conditioned: a step that moves every
u_k a little lets the state run away, and Adam (which moves every coordinate by about its
rate) then never improves on a good start. So the sequence is parametrised around each
start's own trajectory x_ref: u_k = clip(a_k - K (x_k - x_ref,k)), with K a stabilising
state feedback (LQR's, where it applies). At a = the start's input the trajectory is the
start's; any a still gives one input sequence per sample, the one judged."""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from typing import final

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from acjax._controllers import Controller
from acjax._errors import ConfigError
from acjax._metrics import METRIC_NAMES
from acjax._montecarlo import MonteCarloOptions, MonteCarloResult, _simulate
from acjax._names import MAX_ABS_GAIN
from acjax._plants import resolve_plant
from acjax._scenario import Scenario
from acjax._simulate import ScenarioArrays, batch_simulator
from acjax._solvers import make_step

#: Adam's steps at most and rate (a fraction of u_max a step), each step projected onto
#: +-u_max ...
STEPS = 300
LEARNING_RATE = 0.02
#: ... stopped once CHECK_STEPS steps improve the samples' mean best MSE by less than this
#: fraction: a hundredth of the Monte Carlo's own standard error of a mean (about 1 %)
STALLED = 1e-4
CHECK_STEPS = 25
#: Starts besides the inputs controllers applied (and their bang-bang versions): no input,
#: and full input either way
CONSTANT_STARTS = (0.0, 1.0, -1.0)
#: What a limit's verdict says of it: the best input found, not a proved optimum ...
NOTE = "best found by local optimisation"
#: ... or, for a plant affine in its state and input, the convex program's solution
OPTIMUM_NOTE = "the clairvoyant optimum (a convex quadratic program, within its duality gap)"


@final
class OpenLoopInput(Controller):
    """A fixed input sequence (``gains`` are u_0 .. u_{n-1}), ignoring every measurement."""

    n_steps: int = eqx.field(static=True)
    kind: str = eqx.field(static=True, default="OPEN_LOOP", kw_only=True)

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(f"u{k}" for k in range(self.n_steps))

    def init_state(self, dtype=jnp.float64):
        return (jnp.zeros((), dtype),)

    def __call__(self, gains, state, error, x_meas, dt, target=0.0):
        k = jnp.minimum(state[0].astype(jnp.int32), self.n_steps - 1)
        return gains[k], (state[0] + 1.0,)

    def noise_gain(self, gains, dt):
        return jnp.zeros((), gains.dtype)


def without_disturbance(scenario: Scenario) -> Scenario:
    """``scenario`` with its actuator disturbance and its load step off: an open-loop input is
    then applied as it is (the draws of the initial states, parameters and noise are
    unchanged)."""
    return scenario.model_copy(update={"disturbance_level": 0.0, "load_step": 0.0})


@dataclass(frozen=True)
class InputLimit:
    """The best input found for each sample of one Monte Carlo: its metrics per sample
    (``per_sample[name]``: [N]) and the input applied (``inputs``: [N, T]); ``optimal``:
    the inputs solve the clairvoyant problem (a convex program, :mod:`acjax.limits`), not a
    local search."""

    per_sample: dict[str, np.ndarray]
    inputs: np.ndarray
    optimal: bool = False

    def means(self) -> dict[str, float]:
        return {name: float(np.mean(self.per_sample[name])) for name in METRIC_NAMES}

    def to_json(self) -> dict:
        """``{"design": "optimal input", "metrics": the means over samples, "note": ...,
        "optimal": whether it is the clairvoyant optimum or the best found}``"""
        note = OPTIMUM_NOTE if self.optimal else NOTE
        return {"design": "optimal input", "metrics": self.means(), "note": note,
                "optimal": self.optimal}  # fmt: skip

    def beaten_by(self, design: MonteCarloResult) -> np.ndarray:
        """The samples on which ``design`` (one candidate, recorded) has the lower MSE."""
        return design.per_sample["mse"][0] < self.per_sample["mse"]

    def with_design(self, design: MonteCarloResult) -> InputLimit:
        """Each sample's better of this input and ``design``'s (one candidate, recorded):
        a limit that is at most the design's MSE, sample for sample."""
        assert design.u is not None
        applied = np.asarray(design.u[0], float)
        # a sample whose applied input is not finite throughout gives no limit
        better = self.beaten_by(design) & np.all(np.isfinite(applied), axis=-1)
        if not better.any():
            return self
        per_sample = {name: np.where(better, design.per_sample[name][0], self.per_sample[name])
                      for name in METRIC_NAMES}  # fmt: skip
        inputs = np.where(better[:, None], applied, self.inputs)
        return InputLimit(per_sample, inputs, self.optimal)


def finite_rows(inputs: np.ndarray) -> np.ndarray:
    """``inputs`` [N, T] with every row that is not finite throughout replaced by no input:
    a sample on which a controller's input diverged gives no start (the zero input, a
    constant start already, stands in its place)."""
    finite = np.all(np.isfinite(inputs), axis=-1, keepdims=True)
    return np.where(finite, inputs, 0.0)


#: Compiled limit searches kept (least recently used first out)
MAX_SEARCHES = 64


@functools.lru_cache(maxsize=MAX_SEARCHES)
def _optimiser(plant, solver, n_steps: int, steps: int, learning_rate: float, starts: int):
    step = make_step(plant, solver)
    out = plant.output_index
    u_max = plant.u_max
    optimiser = optax.adam(learning_rate * u_max)

    def rollout(a, x_ref, k, x0, p, noise_out, sigma, dt, target):
        """One sample's squared errors, applied inputs and states under u = clip(a - k (x -
        x_ref))."""

        def body(x, inputs):
            i, a_i, x_ref_i, n_i = inputs
            u = jnp.clip(a_i - jnp.dot(k, x - x_ref_i), -u_max, u_max)
            e = target - (x[out] + sigma * n_i)
            x_next, _ = step(i * dt, tuple(x[j] for j in range(x.shape[0])), u, p, dt)
            return jnp.stack(x_next), (e * e, u, x)

        steps_ = jnp.arange(n_steps, dtype=x0.dtype)
        _, (e2, u, xs) = jax.lax.scan(body, x0, (steps_, a, x_ref, noise_out))
        return e2, u, xs

    def mse(a, x_ref, k, *args):
        return jnp.mean(rollout(a, x_ref, k, *args)[0])

    samples = (0, 0, None, 0, 0, 0, None, None, None)
    batched_rollout = jax.vmap(rollout, in_axes=samples)
    batched = jax.vmap(mse, in_axes=samples)

    def total(a, *args):
        losses = batched(a, *args)
        return jnp.sum(losses), losses

    grad = jax.value_and_grad(total, has_aux=True)

    @jax.jit
    def run(a, k, x0, p, noise_out, sigma, dt, target):
        """The best of Adam's iterates from each start ``a`` (the starts' own trajectories
        are the references): its applied inputs and loss."""
        args = (x0, p, noise_out, sigma, dt, target)
        x_ref = batched_rollout(a, jnp.zeros(a.shape + x0.shape[-1:], a.dtype),
                                jnp.zeros_like(k), *args)[2]  # fmt: skip
        state = optimiser.init(a)

        def body(carry, _):
            a, state, best_a, best = carry
            (_, losses), g = grad(a, x_ref, k, *args)
            # a start whose own trajectory runs away to inf or NaN (an unstable plant's
            # open loop) gives non-finite losses and gradients: its row is never the best,
            # and Adam leaves it where it is
            losses = jnp.where(jnp.isfinite(losses), losses, jnp.inf)
            g = jnp.where(jnp.isfinite(g), g, 0.0)
            better = losses < best
            best_a = jnp.where(better[:, None], a, best_a)
            best = jnp.minimum(losses, best)
            updates, state = optimiser.update(g, state, a)
            a = jnp.clip(optax.apply_updates(a, updates), -u_max, u_max)  # the projection
            return (a, state, best_a, best), None

        def chunk(carry):
            inner, done, _ = carry
            after = jax.lax.scan(body, inner, None, length=CHECK_STEPS)[0]
            return after, done + CHECK_STEPS, inner[3]

        def going(carry):
            (_, _, _, best), done, before = carry
            # the samples' mean best over their starts (row r * samples + j is start r of
            # sample j) improved by less than STALLED in the last CHECK_STEPS (a sample's
            # first finite loss is an infinite gain; one with none yet, no gain)
            best, before = (jnp.min(b.reshape(starts, -1), axis=0) for b in (best, before))
            finite = jnp.isfinite(best) & jnp.isfinite(before)
            gain = jnp.where(finite, before - best, jnp.where(jnp.isfinite(best), jnp.inf, 0.0))
            gain = jnp.sum(gain)
            stalled = gain <= STALLED * jnp.sum(jnp.where(finite, jnp.abs(best), 0.0))
            return (done < steps) & ~(stalled & (done > CHECK_STEPS))  # two chunks at least

        inf = jnp.full(a.shape[0], jnp.inf, a.dtype)
        (a, _, best_a, best), _, _ = jax.lax.while_loop(
            going, chunk, ((a, state, a, inf), 0, inf))
        losses = batched(a, x_ref, k, *args)
        losses = jnp.where(jnp.isfinite(losses), losses, jnp.inf)
        best_a = jnp.where((losses < best)[:, None], a, best_a)
        return batched_rollout(best_a, x_ref, k, *args)[1], jnp.minimum(losses, best)

    return run


#: The fields of a scenario that change no simulated number
_UNSIMULATED = {"id", "description", "targets", "max_iterations", "min_iterations"}


@functools.lru_cache(maxsize=64)
def _plant_text(plant) -> str:
    """The plant's whole description (equinox's pretty-printer takes milliseconds)."""
    return repr(plant)


def monte_carlo_fingerprint(plant, scenario: Scenario, options: MonteCarloOptions) -> str:
    """A key that two Monte Carlos share exactly when they judge every controller alike:
    the plant, the scenario's simulated fields, the metric profile, the solver and the draws
    themselves (initial states, parameters, noise, disturbance), so seeds that draw the same
    numbers (a nominal scenario's) share it."""
    dt = scenario.dt or plant.dt
    n_steps = int(round((scenario.horizon or plant.horizon) / dt))
    solver, profile = options.solver_for(scenario), options.profile
    sim = batch_simulator(plant, OpenLoopInput(n_steps), solver=solver, profile=profile,
                          n_steps=n_steps, n_samples=options.samples)  # fmt: skip
    digest = hashlib.sha256()
    fields = scenario.model_dump(mode="json", exclude=_UNSIMULATED)
    digest.update(f"{_plant_text(plant)}|{profile!r}|{solver!r}|{options.samples}|{fields}"
                  .encode())  # fmt: skip
    draws = sim.draws(ScenarioArrays.from_scenario(scenario), options.seed, np.float64)
    for array in draws:
        digest.update(np.ascontiguousarray(np.asarray(array)).tobytes())
    return digest.hexdigest()[:24]


def best_input(
    plant,
    scenario: Scenario,
    options: MonteCarloOptions,
    *,
    starts: list[np.ndarray] = (),
    feedback: np.ndarray | None = None,
    steps: int = STEPS,
    learning_rate: float = LEARNING_RATE,
    constant_starts: bool = True,
) -> InputLimit:
    """The best input found within +-u_max for each sample of the Monte Carlo ``options`` of
    ``scenario`` (in float64, for the gradients), judged by that Monte Carlo's own metrics.
    ``starts``: inputs that controllers applied in it, one [samples, n_steps] array each
    (``MonteCarloResult.u``), each a start whose own MSE the result never exceeds on any
    sample; ``feedback``: the gain K (u = -K x) that stabilises the search (none: a pure
    open-loop search); ``steps``: Adam's steps at most, in whole checks of ``CHECK_STEPS``
    (rounded up), fewer once a check gains less than ``STALLED``; ``constant_starts``: start
    from no input and full input either way too (a search again from an earlier limit has
    tried them)."""
    if not plant.u_max <= MAX_ABS_GAIN:
        raise ConfigError(f"{plant.name}'s actuator limit |u| <= {plant.u_max:g} is beyond the "
                          f"largest input the simulator takes ({MAX_ABS_GAIN:g}): no best "
                          "input within it is searched")  # fmt: skip
    samples, seed, profile = options.samples, options.seed, options.profile
    solver = options.solver_for(scenario)
    dt = scenario.dt or plant.dt
    n_steps = int(round((scenario.horizon or plant.horizon) / dt))
    quiet = without_disturbance(scenario)
    sim = batch_simulator(plant, OpenLoopInput(n_steps), solver=solver, profile=profile,
                          n_steps=n_steps, n_samples=samples)  # fmt: skip
    x0, params, noise, _ = sim.draws(ScenarioArrays.from_scenario(quiet), seed, np.float64)
    x0, params = np.asarray(x0).T, np.asarray(params).T  # [N, n], [N, p]
    noise_out = np.asarray(noise)[:, plant.output_index, :].T.astype(np.float64)  # [N, T]
    u_max = plant.u_max
    applied = [finite_rows(np.clip(np.asarray(u, float), -u_max, u_max)) for u in starts]
    constants = CONSTANT_STARTS if constant_starts else ()
    initial = [np.full((samples, n_steps), c * u_max) for c in constants]
    initial += [u for a in applied for u in (u_max * np.sign(a), a)]
    rep = len(initial)
    k = np.zeros(plant.n_states) if feedback is None else np.asarray(feedback, float)
    run = _optimiser(plant, solver, n_steps, steps, learning_rate, rep)
    found, losses = run(
        jnp.asarray(np.concatenate(initial)), jnp.asarray(k),
        jnp.asarray(np.tile(x0, (rep, 1))), jnp.asarray(np.tile(params, (rep, 1))),
        jnp.asarray(np.tile(noise_out, (rep, 1))), quiet.randomness_level, dt, quiet.reference,
    )  # fmt: skip
    losses = np.asarray(losses).reshape(rep, samples)
    found = np.asarray(found).reshape(rep, samples, n_steps)
    best = finite_rows(found[np.argmin(losses, axis=0), np.arange(samples)])  # [N, T]
    return judge_inputs(plant, scenario, options, [best, *applied])


def judge_inputs(plant, scenario: Scenario, options: MonteCarloOptions,
                 candidates: list[np.ndarray], *, optimal: bool = False) -> InputLimit:  # fmt: skip
    """Each sample's best of ``candidates`` (inputs applied within +-u_max, [samples,
    n_steps] each), judged by the Monte Carlo ``options`` of ``scenario`` itself (in
    float64); ``optimal``: the first candidate solves the clairvoyant problem."""
    plant = resolve_plant(plant)
    samples, solver = options.samples, options.solver_for(scenario)
    u_max = plant.u_max
    rows_in = [finite_rows(np.clip(np.asarray(u, float), -u_max, u_max)) for u in candidates]
    n_steps = rows_in[0].shape[-1]
    # each sample under its own input only (paired: N trajectories a candidate, not N^2)
    result = _simulate(plant, OpenLoopInput(n_steps), np.stack(rows_in),
                       without_disturbance(scenario),
                       options.replace(solver=solver, dtype="float64"), record=False,
                       paired=True)  # fmt: skip
    idx = np.arange(samples)
    rows = {name: result.per_sample[name] for name in METRIC_NAMES}  # [candidates, N]
    pick = np.argmin(rows["mse"], axis=0)
    per_sample = {name: rows[name][pick, idx] for name in METRIC_NAMES}
    inputs = np.stack(rows_in)[pick, idx]
    return InputLimit(per_sample, inputs, optimal)
