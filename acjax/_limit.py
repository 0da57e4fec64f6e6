"""The best input within the actuator limit: for each Monte Carlo sample, with its initial
state, parameters and noise known in advance, the input sequence within +-u_max that
minimises the output's MSE, found by trajectory optimisation (optax Adam) through the
differentiable simulator. No causal controller judged by the same Monte Carlo can beat the
true optimum of that problem; local optimisation finds an upper bound of it, which is why
the result is "best found" and starts from the best design's own input as well.

The input optimised is the one applied to the plant (after the actuator's disturbance and
saturation): a controller's command is unbounded before saturation, so any applied sequence
within +-u_max is one some command produces, and the disturbance changes nothing."""

from __future__ import annotations

import functools
from typing import final

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from acjax._controllers import Controller
from acjax._metrics import METRIC_NAMES, MetricProfile, profile_named
from acjax._montecarlo import MonteCarloResult, evaluate
from acjax._scenario import Scenario
from acjax._simulate import ScenarioArrays, batch_simulator
from acjax._solvers import make_step, solver_named

#: Adam's steps and rate (a fraction of u_max a step), each step projected onto +-u_max
STEPS = 300
LEARNING_RATE = 0.02
#: Starts besides the design's input and its bang-bang version (u_max times its sign): no
#: input, and full input either way
CONSTANT_STARTS = (0.0, 1.0, -1.0)
NOTE = "best found by local optimisation"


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

    def __call__(self, gains, state, error, x_meas, dt):
        k = jnp.minimum(state[0].astype(jnp.int32), self.n_steps - 1)
        return gains[k], (state[0] + 1.0,)

    def noise_gain(self, gains, dt):
        return jnp.zeros((), gains.dtype)


def without_disturbance(scenario: Scenario) -> Scenario:
    """``scenario`` with its actuator disturbance off: an open-loop input is then applied as
    it is (the draws of the initial states, parameters and noise are unchanged)."""
    return scenario.model_copy(update={"disturbance_level": 0.0})


@functools.cache
def _optimiser(plant, solver, n_steps: int, steps: int, learning_rate: float):
    step = make_step(plant, solver)
    out = plant.output_index
    u_max = plant.u_max
    optimiser = optax.adam(learning_rate * u_max)

    def mse(a, x0, p, noise_out, sigma, dt, target):  # one sample, one input sequence
        def body(x, inputs):
            k, a_k, n_k = inputs
            e = target - (x[out] + sigma * n_k)
            x_next, _ = step(k * dt, tuple(x[i] for i in range(x.shape[0])), a_k, p, dt)
            return jnp.stack(x_next), e * e

        _, e2 = jax.lax.scan(body, x0, (jnp.arange(n_steps, dtype=x0.dtype), a, noise_out))
        return jnp.mean(e2)

    batched = jax.vmap(mse, in_axes=(0, 0, 0, 0, None, None, None))

    def total(w, *args):
        losses = batched(w, *args)
        return jnp.sum(losses), losses

    grad = jax.value_and_grad(total, has_aux=True)

    @jax.jit
    def run(w, x0, p, noise_out, sigma, dt, target):
        state = optimiser.init(w)

        def body(carry, _):
            w, state, best_w, best = carry
            (_, losses), g = grad(w, x0, p, noise_out, sigma, dt, target)
            better = losses < best
            best_w = jnp.where(better[:, None], w, best_w)
            best = jnp.minimum(losses, best)
            updates, state = optimiser.update(g, state, w)
            w = jnp.clip(optax.apply_updates(w, updates), -u_max, u_max)  # the projection
            return (w, state, best_w, best), None

        inf = jnp.full(w.shape[0], jnp.inf, w.dtype)
        (w, _, best_w, best), _ = jax.lax.scan(body, (w, state, w, inf), None, length=steps)
        losses = batched(w, x0, p, noise_out, sigma, dt, target)
        better = losses < best
        return jnp.where(better[:, None], w, best_w), jnp.minimum(losses, best)

    return run


def best_input(
    plant,
    scenario: Scenario,
    *,
    samples: int,
    seed: int,
    profile: MetricProfile | str,
    design_input: np.ndarray | None = None,
    steps: int = STEPS,
    learning_rate: float = LEARNING_RATE,
) -> dict:
    """The best input found within +-u_max for each sample of the Monte Carlo (``samples``,
    ``seed``) of ``scenario``, judged by that Monte Carlo's own metrics: ``{"design":
    "optimal input", "metrics": the means over samples, "note": ...}``. ``design_input``: the
    best design's applied input per sample [samples, n_steps] (``MonteCarloResult.u``), a
    start whose own metrics the result never exceeds."""
    profile = profile_named(profile)
    solver = solver_named(scenario.solver)
    dt = scenario.dt or plant.dt
    n_steps = int(round((scenario.horizon or plant.horizon) / dt))
    quiet = without_disturbance(scenario)
    sim = batch_simulator(plant, OpenLoopInput(n_steps), solver=solver, profile=profile,
                          n_steps=n_steps, n_samples=samples)  # fmt: skip
    x0, params, noise, _ = sim.draws(ScenarioArrays.from_scenario(quiet), seed, np.float64)
    x0, params = np.asarray(x0).T, np.asarray(params).T  # [N, n], [N, p]
    noise_out = np.asarray(noise)[:, plant.output_index, :].T.astype(np.float64)  # [N, T]
    u_max = plant.u_max
    starts = [np.full((samples, n_steps), c * u_max) for c in CONSTANT_STARTS]
    if design_input is not None:
        design = np.clip(np.asarray(design_input, float), -u_max, u_max)
        starts += [u_max * np.sign(design), design]
    w0 = np.concatenate(starts)
    rep = len(starts)
    run = _optimiser(plant, solver, n_steps, steps, learning_rate)
    w, losses = run(
        jnp.asarray(w0), jnp.asarray(np.tile(x0, (rep, 1))), jnp.asarray(np.tile(params, (rep, 1))),
        jnp.asarray(np.tile(noise_out, (rep, 1))), quiet.randomness_level, dt, 0.0,
    )  # fmt: skip
    losses = np.asarray(losses).reshape(rep, samples)
    found = np.asarray(w).reshape(rep, samples, n_steps)
    best = found[np.argmin(losses, axis=0), np.arange(samples)]  # [N, T]
    candidates = best if design_input is None else np.concatenate([best, starts[-1]])
    result = evaluate(plant, OpenLoopInput(n_steps), candidates, quiet, samples=samples,
                      seed=seed, profile=profile, solver=solver)  # fmt: skip
    per_sample = _diagonal_best(result, samples)
    means = MonteCarloResult(
        plant=plant.name, controller="OPEN_LOOP", param_names=(), params=np.zeros((1, 0)),
        scenario=scenario, samples=samples, seed=seed, profile=profile.name,
        solver=solver.name, dt=dt, per_sample=per_sample,
    ).means()  # fmt: skip
    return {"design": "optimal input", "metrics": means, "note": NOTE}


def _diagonal_best(result: MonteCarloResult, samples: int) -> dict[str, np.ndarray]:
    """Each sample's metrics under its own input (candidate j on sample j; with the design's
    inputs after them, the one of the two with the lower MSE), as [1, N] arrays."""
    idx = np.arange(samples)
    rows = result.per_sample
    pick = np.zeros(samples, dtype=int)
    if rows["mse"].shape[0] == 2 * samples:
        pick = np.where(rows["mse"][samples + idx, idx] < rows["mse"][idx, idx], samples, 0)
    return {name: rows[name][pick + idx, idx][None, :] for name in METRIC_NAMES}
