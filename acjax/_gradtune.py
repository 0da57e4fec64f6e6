"""The gradient tuner: optax Adam on a differentiable Monte Carlo cost (MSE plus smooth
surrogates of settling time and overshoot), projected onto the parameter ranges."""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
import optax

from acjax._config import require_x64
from acjax._controllers import Controller, make_controller
from acjax._names import DEFAULT_SAMPLES
from acjax._plants import plant_ranges
from acjax._scenario import Scenario, Targets
from acjax._simulate import (
    ScenarioArrays,
    closed_loop_input,
    draw_samples,
)
from acjax._solvers import Euler, Solver, make_step, solver_named, to_state
from plants import Plant

DEFAULT_STEPS = 200
DEFAULT_LEARNING_RATE = 0.05  #: Adam step, in units of each parameter's range width
SMOOTH_MAX_TEMPERATURE = 0.02  #: log-sum-exp temperature of the overshoot surrogate
STATE_CLIP = 1e3  #: keeps gradients finite while a candidate diverges
#: The scale of each cost term whose metric the scenario leaves unbounded
UNBOUNDED_TARGETS = Targets(mse=1.0, settling_time=1.0, overshoot=100.0)


def smooth_cost_terms(
    plant: Plant, controller: Controller, step, gains, x0, params, noise, dist, scen, dt,
    reference,
):  # fmt: skip
    """(MSE, ITAE / |e0|, smooth overshoot in %) of one trajectory, differentiable in gains;
    ``reference``: the scenario's set-point (0: regulation to the origin)."""
    dtype = x0.dtype
    two_pi_f = 2.0 * jnp.pi * scen.disturbance_frequency_hz
    n = noise.shape[0]
    horizon = n * dt

    def body(carry, inputs):
        x, cstate = carry
        k, noise_k, dist_k = inputs
        t = k.astype(dtype) * dt
        sine_k = jnp.sin(two_pi_f * t)
        e, u, cstate = closed_loop_input(
            plant, controller, gains, x, cstate, noise_k, sine_k, dist_k, scen, dt, reference, t
        )
        x_next, _ = step(t, x, u, params, dt)
        x_next = tuple(jnp.clip(jnp.nan_to_num(xi), -STATE_CLIP, STATE_CLIP) for xi in x_next)
        return (x_next, cstate), (e, t)

    init = (to_state(x0), controller.init_state(dtype))
    _, (e, t) = jax.lax.scan(body, init, (jnp.arange(n, dtype=jnp.int32), noise, dist))
    scale = jnp.maximum(jnp.abs(e[0]), 1e-9)
    mse = jnp.mean(e * e)
    itae = jnp.sum(t / horizon * jnp.abs(e)) * dt / scale
    past = -jnp.sign(e[0]) * e / scale
    tau = SMOOTH_MAX_TEMPERATURE
    smooth_max = tau * jax.nn.logsumexp(past / tau)
    overshoot = 100.0 * tau * jax.nn.softplus(smooth_max / tau)  # smooth max(0, peak)
    return mse, itae, overshoot


@functools.lru_cache(maxsize=16)
def _cost_and_grad(
    plant: Plant, controller: Controller, solver: Solver, n_steps: int, n_samples: int
):
    step = make_step(plant, solver)

    def cost(gains, scen, key, dt, targets, reference):
        x0, params, noise, dist = draw_samples(plant, scen, key, n_samples, n_steps, gains.dtype)
        terms = jax.vmap(
            lambda a, b, c, d: smooth_cost_terms(
                plant, controller, step, gains, a, b, c, d, scen, dt, reference
            ),
            in_axes=(1, 1, 2, 1),  # draw_samples puts the sample axis last
        )(x0, params, noise, dist)
        mse, itae, overshoot = (jnp.mean(v) for v in terms)
        total = mse / targets[0] + itae + overshoot / targets[2]
        return total, (mse, itae, overshoot)

    return jax.jit(jax.value_and_grad(cost, has_aux=True))


@dataclass
class GradTuneResult:
    """The gradient tuner's result: the tuned and the starting parameters, the cost at every
    step, the steps taken and the wall time."""
    plant: str
    controller: str
    params: dict[str, float]
    start: dict[str, float]
    cost_curve: list[float]
    wall_s: float
    steps: int


def gradtune(
    plant: Plant,
    controller_kind: str,
    scenario: Scenario,
    *,
    ranges: dict[str, tuple[float, float]] | None = None,
    steps: int = DEFAULT_STEPS,
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
    learning_rate: float = DEFAULT_LEARNING_RATE,
    solver: Solver | str = Euler(),
) -> GradTuneResult:
    """Adam in normalised coordinates (each range mapped to [0, 1]), projected onto the
    ranges after every step, from the middle of the ranges."""
    require_x64("float64")
    controller = make_controller(controller_kind, plant).for_reference(scenario.reference)
    ranges = ranges or plant_ranges(plant, controller.kind)
    lo = jnp.asarray([ranges[n][0] for n in controller.param_names])
    hi = jnp.asarray([ranges[n][1] for n in controller.param_names])
    targets = scenario.spec()
    dt = scenario.dt or plant.dt
    n_steps = int(round((scenario.horizon or plant.horizon) / dt))
    fn = _cost_and_grad(plant, controller, solver_named(solver), n_steps, samples)
    scen = ScenarioArrays.from_scenario(scenario)
    key = jax.random.key(seed)
    # each term of the cost is its metric over its bound (a metric the spec leaves
    # unbounded, over UNBOUNDED_TARGETS')
    scale = {m: targets.upper(m) if math.isfinite(targets.upper(m)) else
             getattr(UNBOUNDED_TARGETS, m) for m in ("mse", "settling_time", "overshoot")}
    target_arr = jnp.asarray([scale["mse"], scale["settling_time"], max(scale["overshoot"], 1.0)])
    optimizer = optax.adam(learning_rate)
    z = jnp.full(lo.shape, 0.5)
    state = optimizer.init(z)
    curve = []
    start = time.perf_counter()

    @jax.jit
    def update(z, state, grad_gains):
        grad_z = grad_gains * (hi - lo)
        updates, state = optimizer.update(grad_z, state, z)
        return jnp.clip(optax.apply_updates(z, updates), 0.0, 1.0), state

    best_z, best_cost = z, np.inf
    for _ in range(steps):
        gains = lo + z * (hi - lo)
        (total, _aux), grad = fn(gains, scen, key, jnp.asarray(dt), target_arr,
                                 jnp.asarray(scenario.reference))  # fmt: skip
        total = float(total)
        curve.append(total)
        if np.isfinite(total) and total < best_cost:
            best_z, best_cost = z, total
        z, state = update(z, state, jnp.nan_to_num(grad))
    gains = np.asarray(lo + best_z * (hi - lo))
    mid = np.asarray(lo + 0.5 * (hi - lo))
    return GradTuneResult(
        plant=plant.name,
        controller=controller.kind,
        params={n: float(v) for n, v in zip(controller.param_names, gains, strict=True)},
        start={n: float(v) for n, v in zip(controller.param_names, mid, strict=True)},
        cost_curve=curve,
        wall_s=time.perf_counter() - start,
        steps=steps,
    )
