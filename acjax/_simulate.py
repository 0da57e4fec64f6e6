"""Batched closed-loop simulation: ``lax.scan`` over time, ``vmap`` over Monte Carlo samples
and over a population of candidate gains, compiled once per static configuration."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from acjax._controllers import Controller
from acjax._metrics import (
    METRIC_NAMES,
    PROFILES,
    MetricAccumulator,
    accumulate,
    finalize,
    select,
)
from acjax._scenario import SOLVERS, Scenario
from plants import Plant

#: Tolerances of the diffrax reference solver (per zero-order-hold interval).
TSIT5_RTOL = 1e-10
TSIT5_ATOL = 1e-12
TSIT5_MAX_STEPS = 4096


class ScenarioArrays(eqx.Module):
    """The scenario's levels as traced scalars: changing them never recompiles."""

    ic_lo: Array
    ic_hi: Array
    noise_sigma: Array
    disturbance_level: Array
    disturbance_frequency_hz: Array
    sine_weight: Array
    gaussian_weight: Array
    param_uncertainty: Array

    @classmethod
    def from_scenario(cls, scenario: Scenario, dtype=jnp.float64) -> ScenarioArrays:
        model = scenario.disturbance_model
        lo, hi = scenario.initial_condition_range

        def a(v: float) -> Array:
            return jnp.asarray(v, dtype)

        return cls(
            ic_lo=a(lo),
            ic_hi=a(hi),
            noise_sigma=a(scenario.randomness_level),
            disturbance_level=a(scenario.disturbance_level),
            disturbance_frequency_hz=a(scenario.disturbance_frequency_hz),
            sine_weight=a(1.0 if "sine" in model else 0.0),
            gaussian_weight=a(1.0 if "gaussian" in model else 0.0),
            param_uncertainty=a(scenario.param_uncertainty),
        )


StepFn = Callable[[Array, Array, Array, Array, Array], tuple[Array, Array]]


def make_step(plant: Plant, solver: str) -> StepFn:
    """One zero-order-hold step ``(t, x, u, params, dt) -> (x_next, ok)`` of ``solver``."""
    f = plant.vector_field
    if solver == "euler":

        def euler(t, x, u, p, dt):
            return x + dt * f(t, x, u, p), jnp.asarray(True)

        return euler
    if solver == "rk4":

        def rk4(t, x, u, p, dt):
            k1 = f(t, x, u, p)
            k2 = f(t + dt / 2, x + dt / 2 * k1, u, p)
            k3 = f(t + dt / 2, x + dt / 2 * k2, u, p)
            k4 = f(t + dt, x + dt * k3, u, p)
            return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), jnp.asarray(True)

        return rk4
    if solver == "tsit5":
        term = diffrax.ODETerm(lambda t, y, args: f(t, y, args[0], args[1]))
        controller = diffrax.PIDController(rtol=TSIT5_RTOL, atol=TSIT5_ATOL)

        def tsit5(t, x, u, p, dt):
            sol = diffrax.diffeqsolve(
                term,
                diffrax.Tsit5(),
                t0=t,
                t1=t + dt,
                dt0=dt,
                y0=x,
                args=(u, p),
                stepsize_controller=controller,
                saveat=diffrax.SaveAt(t1=True),
                max_steps=TSIT5_MAX_STEPS,
                throw=False,
            )
            return sol.ys[-1], sol.result == diffrax.RESULTS.successful

        return tsit5
    raise ValueError(f"unknown solver {solver!r}; valid: {', '.join(SOLVERS)}")


def draw_samples(
    plant: Plant, scen: ScenarioArrays, key: Array, n_samples: int, n_steps: int, dtype
) -> tuple[Array, Array, Array, Array]:
    """Per-sample initial states, plant parameters, measurement noise and disturbance noise.

    They depend only on ``key`` and the sample index, never on the candidate gains, so every
    candidate of a population sees the same draws (common random numbers). Noise streams
    whose level is zero are not drawn at all (``lax.cond``): on CPU the threefry bits cost
    more than the simulation itself. Gaussian draws are made in float32 and widened, which
    halves the random bits; measurement noise needs no more resolution than that.
    """
    k_ic, k_par, k_noise, k_dist = jax.random.split(key, 4)
    ic = jax.random.uniform(k_ic, (n_samples,), dtype, minval=scen.ic_lo, maxval=scen.ic_hi)
    x0 = jnp.broadcast_to(jnp.asarray(plant.x0, dtype), (n_samples, plant.n_states))
    x0 = x0.at[:, plant.output_index].set(ic)
    spread = jax.random.uniform(k_par, (n_samples, len(plant.param_names)), dtype, -1.0, 1.0)
    mask = plant.uncertain_mask().astype(dtype)
    params = plant.params_array().astype(dtype) * (1.0 + scen.param_uncertainty * mask * spread)

    def gaussian(k: Array, shape: tuple[int, ...], level: Array) -> Array:
        return jax.lax.cond(
            level > 0,
            lambda: jax.random.normal(k, shape, jnp.float32).astype(dtype),
            lambda: jnp.zeros(shape, dtype),
        )

    noise = gaussian(k_noise, (n_samples, n_steps, plant.n_states), scen.noise_sigma)
    dist = gaussian(k_dist, (n_samples, n_steps), scen.disturbance_level * scen.gaussian_weight)
    return x0, params, noise, dist


def simulate_one(
    plant: Plant,
    controller: Controller,
    step: StepFn,
    profile: str,
    record: bool,
    gains: Array,
    x0: Array,
    params: Array,
    noise: Array,
    dist: Array,
    scen: ScenarioArrays,
    dt: Array,
    target: Array,
):
    """Simulate one trajectory; returns (metrics, solver_ok, recorded (y, u) or None).

    Per step: measure (state + noise), control law, add the disturbance, saturate, fold the
    sample into the metrics, integrate one step. A sample that leaves the plant's failure
    bounds (or stops being finite) freezes: its metrics cover the samples before failure.
    """
    dtype = x0.dtype
    u_max = jnp.asarray(plant.u_max, dtype)
    two_pi_f = 2.0 * jnp.pi * scen.disturbance_frequency_hz

    def body(carry, inputs):
        x, cstate, acc, alive, solver_ok = carry
        k, noise_k, dist_k = inputs
        t = k.astype(dtype) * dt
        x_meas = x + scen.noise_sigma * noise_k
        error = target - x_meas[plant.output_index]
        u_cmd, cstate_next = controller(gains, cstate, error, x_meas, dt)
        disturbance = scen.disturbance_level * (
            scen.sine_weight * jnp.sin(two_pi_f * t) + scen.gaussian_weight * dist_k
        )
        u = jnp.clip(u_cmd + disturbance, -u_max, u_max)
        acc = accumulate(acc, k, error, u, alive, profile)
        x_next, ok = step(t, x, u, params, dt)
        ok_next = alive & ~plant.failed(x_next)
        x_new = jnp.where(ok_next, x_next, x)
        cstate_new = select(ok_next, cstate_next, cstate)
        out = (x[plant.output_index], u) if record else None
        return (x_new, cstate_new, acc, ok_next, solver_ok & (ok | ~alive)), out

    n_steps = noise.shape[0]
    init = (
        x0,
        controller.init_state().astype(dtype),
        MetricAccumulator.init(dtype),
        jnp.asarray(True),
        jnp.asarray(True),
    )
    steps = jnp.arange(n_steps, dtype=jnp.int32)
    (_, _, acc, alive, solver_ok), recorded = jax.lax.scan(body, init, (steps, noise, dist))
    return finalize(acc, alive, dt, profile), solver_ok, recorded


def shard_samples(arrays, n_samples: int):
    """Spread the sample axis over the host devices (one per core, see acjax/__init__):
    each device then runs its share of the scan on its own thread. Per-sample arithmetic is
    unchanged; measured 1.2-1.5x on 2 cores (bench/)."""
    devices = jax.devices()
    if len(devices) < 2 or n_samples % len(devices):
        return arrays
    mesh = Mesh(np.array(devices), ("samples",))
    sharding = NamedSharding(mesh, PartitionSpec("samples"))
    return jax.tree_util.tree_map(lambda a: jax.lax.with_sharding_constraint(a, sharding), arrays)


_COMPILED: dict[tuple, Callable] = {}
_LOCK = threading.Lock()
_TRACE_COUNT = 0


def trace_count() -> int:
    """How many times a batch simulation has been traced (= compiled) in this process."""
    return _TRACE_COUNT


def batch_simulator(
    plant: Plant,
    controller: Controller,
    *,
    solver: str,
    profile: str,
    n_steps: int,
    n_samples: int,
    record: bool = False,
) -> Callable[..., Any]:
    """The compiled function ``(gains[P, G], scen, key, dt, target) -> results`` for a static
    configuration. Results: ``metrics`` [len(METRIC_NAMES), P, N] (in that order),
    ``solver_ok`` [P, N] and, when
    ``record``, ``y`` and ``u`` [P, N, n_steps]. One compile per configuration and P."""
    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}; valid: {', '.join(PROFILES)}")
    key = (plant, controller, solver, profile, n_steps, n_samples, record)
    with _LOCK:
        fn = _COMPILED.get(key)
        if fn is not None:
            return fn
        step = make_step(plant, solver)

        def run(gains, scen, rng, dt, target):
            global _TRACE_COUNT
            _TRACE_COUNT += 1
            dtype = gains.dtype
            x0, params, noise, dist = draw_samples(plant, scen, rng, n_samples, n_steps, dtype)
            x0, params, noise, dist = shard_samples((x0, params, noise, dist), n_samples)

            def per_sample(g, x0_s, p_s, n_s, d_s):
                return simulate_one(
                    plant,
                    controller,
                    step,
                    profile,
                    record,
                    g,
                    x0_s,
                    p_s,
                    n_s,
                    d_s,
                    scen,
                    dt,
                    target,
                )

            over_samples = jax.vmap(per_sample, in_axes=(None, 0, 0, 0, 0))
            over_population = jax.vmap(over_samples, in_axes=(0, None, None, None, None))
            metrics, solver_ok, recorded = over_population(gains, x0, params, noise, dist)
            # one stacked array: a single device-to-host transfer instead of one per metric
            stacked = jnp.stack([metrics[name].astype(dtype) for name in METRIC_NAMES])
            out = {"metrics": stacked, "solver_ok": solver_ok}
            if record:
                out["y"], out["u"] = recorded
            return out

        fn = jax.jit(run)
        _COMPILED[key] = fn
        return fn
