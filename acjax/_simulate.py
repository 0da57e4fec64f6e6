"""Batched closed-loop simulation: ``lax.scan`` over time, ``vmap`` over Monte Carlo samples
and over a population of candidate gains, compiled once per static configuration."""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import threading
from collections import OrderedDict
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.extend.random import threefry_prng_impl
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from acjax._controllers import Controller
from acjax._metrics import (
    METRIC_NAMES,
    MetricAccumulator,
    MetricProfile,
    accumulate,
    finalize,
    profile_named,
    select,
)
from acjax._programs import StoredProgram, config_key
from acjax._rng import fused_threefry_key, standard_normal, threefry_seed_data
from acjax._scenario import Scenario
from acjax._solvers import Solver, State, StepFn, make_step, solver_named
from plants import Plant

#: Steps per chunk of the time loop; the metrics are folded in once per chunk.
METRIC_CHUNK = 100
#: XLA's CPU runtime runs a loop body of at most this many kernels sequentially on the
#: calling thread (``execute_sequential_num_thunks_threshold`` of its thunk executor, a
#: constant of the runtime, no flag); the time loop's body stays within it.
SEQUENTIAL_MAX_KERNELS = 8


class ScenarioArrays(eqx.Module):
    """The scenario's levels as scalars, traced by the simulator: changing them never
    recompiles. They are NumPy scalars on the host; :class:`BatchSimulator` passes them to its
    compiled functions packed in one array (:func:`pack_levels`)."""

    ic_lo: Array
    ic_hi: Array
    randomness_level: Array
    disturbance_level: Array
    disturbance_frequency_hz: Array
    sine_weight: Array
    gaussian_weight: Array
    param_uncertainty: Array
    load_step: Array
    load_time: Array

    @classmethod
    def from_scenario(cls, scenario: Scenario, dtype=jnp.float64) -> ScenarioArrays:
        model = scenario.disturbance_model
        lo, hi = scenario.initial_condition_range

        def a(v: float) -> Array:
            return np.asarray(v, dtype)

        return cls(
            ic_lo=a(lo),
            ic_hi=a(hi),
            randomness_level=a(scenario.randomness_level),
            disturbance_level=a(scenario.disturbance_level),
            disturbance_frequency_hz=a(scenario.disturbance_frequency_hz),
            sine_weight=a(1.0 if "sine" in model else 0.0),
            gaussian_weight=a(1.0 if "gaussian" in model else 0.0),
            param_uncertainty=a(scenario.param_uncertainty),
            load_step=a(scenario.load_step),
            load_time=a(scenario.load_time),
        )


#: The pytree structure of :class:`ScenarioArrays` (the order :func:`pack_levels` lays the
#: levels out in).
_SCENARIO_TREE = jax.tree_util.tree_structure(
    ScenarioArrays(**{f.name: 0.0 for f in dataclasses.fields(ScenarioArrays)})
)


def pack_levels(scen: ScenarioArrays, dtype, *extra: float) -> np.ndarray:
    """The scenario's levels, then ``extra``, as one host array of ``dtype``: a jit split over
    several devices moves each NumPy argument through Python, so one array moves once. (A
    function, not a method: an equinox method lookup builds a bound-method module.)"""
    return np.array([*jax.tree_util.tree_leaves(scen), *extra], dtype)


def unpack_levels(levels: Array) -> ScenarioArrays:
    """The inverse of :func:`pack_levels` (its leading entries), inside jit."""
    n = _SCENARIO_TREE.num_leaves
    return jax.tree_util.tree_unflatten(_SCENARIO_TREE, [levels[i] for i in range(n)])


def draw_samples(
    plant: Plant, scen: ScenarioArrays, key: Array, n_samples: int, n_steps: int, dtype
) -> tuple[Array, Array, Array, Array]:
    """Per-sample initial states [n, N], plant parameters [p, N], measurement noise
    [n_steps, n, N] and disturbance noise [n_steps, N]: samples last (and time first), the
    layout the time loop reads, so nothing is transposed.

    They depend only on ``key`` and the sample index, never on the candidate gains, so every
    candidate of a population sees the same draws (common random numbers). Noise streams
    whose level is zero are not drawn at all (``lax.cond``): on CPU they are a quarter of a
    noisy double-pendulum call. Gaussian draws are made and kept in float32 (widened
    where they are used), which halves the random bits; measurement noise needs no more
    resolution than that. The bits are jax's threefry, computed by one fused kernel, and
    the Gaussians jax's method with a fully vectorised inverse error function
    (:mod:`acjax._rng`).
    """
    k_ic, k_par, k_noise, k_dist = jax.random.split(fused_threefry_key(key), 4)
    ic = jax.random.uniform(k_ic, (n_samples,), dtype, minval=scen.ic_lo, maxval=scen.ic_hi)
    x0 = jnp.broadcast_to(jnp.asarray(plant.x0, dtype)[:, None], (plant.n_states, n_samples))
    x0 = plant.initial_states(x0, ic)
    spread = jax.random.uniform(k_par, (len(plant.param_names), n_samples), dtype, -1.0, 1.0)
    mask = plant.uncertain_mask().astype(dtype)[:, None]
    nominal = plant.params_array().astype(dtype)[:, None]
    params = nominal * (1.0 + scen.param_uncertainty * mask * spread)

    def gaussian(k: Array, shape: tuple[int, ...], level: Array) -> Array:
        return jax.lax.cond(
            level > 0,
            lambda: standard_normal(k, shape),
            lambda: jnp.zeros(shape, jnp.float32),
        )

    noise = gaussian(k_noise, (n_steps, plant.n_states, n_samples), scen.randomness_level)
    dist = gaussian(k_dist, (n_steps, n_samples), scen.disturbance_level * scen.gaussian_weight)
    return x0, params, noise, dist


def closed_loop_input(
    plant: Plant,
    controller: Controller,
    gains: Array,
    x: State,
    cstate: tuple[Array, ...],
    noise_k: Array,
    sine_k: Array,
    dist_k: Array,
    scen: ScenarioArrays,
    dt: Array,
    target: Array,
    t: Array,
) -> tuple[Array, Array, tuple[Array, ...]]:
    """One step's measurement and actuation at time ``t``: (error, applied command u, next
    controller state).

    Measured state = state + noise on every component; the law acts on the measured output's
    error (PID) or the measured state (FSF); the actuator disturbance (sine at this step plus
    Gaussian, plus the load step from its time on) is added before saturation.
    """
    dtype = x[0].dtype
    x_meas = tuple(xi + scen.randomness_level * noise_k[i].astype(dtype) for i, xi in enumerate(x))
    error = target - x_meas[plant.output_index]
    u_cmd, cstate_next = controller(gains, cstate, error, jnp.stack(x_meas), dt, target)
    disturbance = scen.disturbance_level * (
        scen.sine_weight * sine_k + scen.gaussian_weight * dist_k.astype(dtype)
    ) + jnp.where(t >= scen.load_time, scen.load_step, 0.0)
    u_max = jnp.asarray(plant.u_max, dtype)
    return error, jnp.clip(u_cmd + disturbance, -u_max, u_max), cstate_next


# The layout of simulate_batch, for XLA's CPU backend (see bench/README.md): time is the
# outer ``lax.scan`` and one step is the per-trajectory code ``vmap``-ed over samples and
# candidates, so every row of the carry is one contiguous [P, N] array and the step fuses
# into loops vectorised across samples. The loop runs in chunks of ``metric_chunk`` steps
# and each chunk's errors and commands are folded into the metrics at once.
#
# The loop body is kept to at most 8 kernels (SEQUENTIAL_MAX_KERNELS): XLA's CPU runtime
# runs a body that small one kernel after another on the calling thread, and a larger one
# through its concurrent scheduler, at a fixed cost per step (tests/test_compile.py checks
# the count). Hence:
# - the carry is two stacks, each updated by one kernel: the state, and the rest (the
#   controller's memory, alive, and this step's error and command, plus the output
#   entering it when recording);
# - the time loop's only output is that second stack as carried, so its rows are not
#   computed a second time in kernels of their own;
# - a state is checked against the failure bounds at the step after the one that reached
#   it, so the alive flag depends on the carried state only and does not pull the whole
#   next state into its row.
def simulate_batch(
    plant: Plant,
    controller: Controller,
    step: StepFn,
    profile: MetricProfile,
    record: bool,
    gains: Array,
    x0: Array,
    params: Array,
    noise: Array,
    dist: Array,
    scen: ScenarioArrays,
    dt: Array,
    target: Array,
    metric_chunk: int = METRIC_CHUNK,
    paired: bool = False,
):
    """Simulate P candidates x N samples (draws as :func:`draw_samples`, gains [P, G], or
    ``paired`` [P, N, G]: each sample its own gains); returns (metrics [P, N] each,
    solver_ok [P, N], recorded (y, u) [P, N, n_steps] or None).

    Per step: measure (state + noise), control law, add the disturbance, saturate,
    integrate one step. A sample that leaves the plant's failure bounds (or stops being
    finite) freezes at its first failing state, and its metrics cover the samples before
    failure; recorded outputs hold their last valid values from there on. The layout is
    the one the comment above explains.
    """
    dtype = x0.dtype
    n_steps = noise.shape[0]
    n_candidates = gains.shape[0]
    n_x = plant.n_states
    n_c = len(controller.init_state(dtype))
    # rows of the second stack, after the controller's memory
    i_alive, i_error, i_u, i_y = n_c, n_c + 1, n_c + 2, n_c + 3

    def still_alive(x: Array, aux: Array, k: Array) -> Array:
        # the state reached by step k - 1 is checked at step k; neither the initial state
        # nor one held after the horizon is
        state = tuple(x[i] for i in range(n_x))
        return (aux[i_alive] > 0) & ((k == 0) | (k > n_steps) | ~plant.failed(state))

    def trajectory_step(g, carry, p, noise_k, dist_k, k, sine_k):
        s_x, s_aux, solver_ok = carry
        x, cstate = tuple(s_x[i] for i in range(n_x)), tuple(s_aux[j] for j in range(n_c))
        alive = still_alive(s_x, s_aux, k)
        t = k.astype(dtype) * dt
        error, u, cstate_next = closed_loop_input(
            plant, controller, g, x, cstate, noise_k, sine_k, dist_k, scen, dt, target, t
        )
        x_next, ok = step(t, x, u, p, dt)
        # a step the adaptive solver could not finish ends its sample (the next check fails)
        x_next = tuple(jnp.where(ok, xi, jnp.nan) for xi in x_next)
        x_new = select(alive, x_next, x)
        cstate_new = select(alive, cstate_next, cstate)
        solver_ok = solver_ok & (ok | ~alive | (k >= n_steps))
        y = [x[plant.output_index]] if record else []
        s_aux = jnp.stack([*cstate_new, alive.astype(dtype), error, u, *y])
        return (jnp.stack(x_new), s_aux, solver_ok), s_aux

    carry_axes = (1, 1, 0)  # stacks [rows, P, N], solver_ok [P, N]
    per_sample = 0 if paired else None  # the gains' axis over samples, if any
    over_samples = jax.vmap(trajectory_step, (per_sample, carry_axes, 1, 1, 0, None, None),
                            (carry_axes, 1))  # fmt: skip
    batched_step = jax.vmap(
        over_samples, (0, carry_axes, None, None, None, None, None), (carry_axes, 1)
    )
    h_e, h_u = noise_bands(controller, profile, gains, scen, dt, dtype, paired)

    def fold(acc, k, e, u, valid, h_e, h_u):
        return accumulate(acc, k, e, u, valid, profile, h_e, h_u)

    fold_all = jax.vmap(jax.vmap(fold, in_axes=(0, None, 1, 1, 1, None, per_sample)),
                        in_axes=(0, None, 1, 1, 1, None, 0))  # fmt: skip

    def step_body(carry, inputs):
        k, sine_k, noise_k, dist_k = inputs
        return batched_step(gains, carry, params, noise_k, dist_k, k, sine_k)

    def chunk_body(carry, inputs):
        sim, acc = carry
        k = inputs[0]
        sim, rows = jax.lax.scan(step_body, sim, inputs)  # rows: the second stack per step
        valid = (rows[:, i_alive] > 0) & (k < n_steps)[:, None, None]
        acc = fold_all(acc, k, rows[:, i_error], rows[:, i_u], valid, h_e, h_u)
        return (sim, acc), ((rows[:, i_y], rows[:, i_u]) if record else None)

    inputs = chunked_inputs(noise, dist, scen, dt, metric_chunk)
    n_looped = inputs[0].size  # the steps run, the horizon padded to whole chunks
    init = initial_carry(controller, x0, n_candidates, record)
    ((s_x, s_aux, solver_ok), acc), recorded = jax.lax.scan(chunk_body, init, inputs)
    # the state after the last step, which the loop would check a step later
    check = jax.vmap(jax.vmap(still_alive, in_axes=(1, 1, None)), in_axes=(1, 1, None))
    alive = check(s_x, s_aux, jnp.asarray(n_looped))
    if record:
        last_valid = jnp.maximum(acc.n_valid - 1, 0)
        recorded = tuple(
            hold_after(jnp.moveaxis(r.reshape(-1, *r.shape[2:])[:n_steps], 0, -1), last_valid)
            for r in recorded
        )
    return finalize(acc, alive, dt, profile, h_e), solver_ok, recorded


def noise_bands(controller: Controller, profile: MetricProfile, gains: Array,
                scen: ScenarioArrays, dt: Array, dtype,
                paired: bool = False) -> tuple[Array, Array]:  # fmt: skip
    """The noise bands of the error (one for all) and of each candidate's command [P] (of
    each candidate's sample [P, N], ``paired``), as the profile's ``noise_sigmas`` asks
    (zero bands without)."""
    k_noise = profile.noise_sigmas
    h_e = k_noise * scen.randomness_level
    if k_noise > 0:
        disturbance = scen.disturbance_level * (scen.sine_weight + k_noise * scen.gaussian_weight)
        noise_gain = jax.vmap(controller.noise_gain, in_axes=(0, None))
        if paired:
            noise_gain = jax.vmap(noise_gain, in_axes=(0, None))
        return h_e, h_e * noise_gain(gains, dt) + disturbance
    return h_e, jnp.zeros(gains.shape[:-1], dtype)


def chunked_inputs(noise: Array, dist: Array, scen: ScenarioArrays, dt: Array,
                   metric_chunk: int) -> tuple[Array, Array, Array, Array]:  # fmt: skip
    """The time loop's inputs in chunks of ``metric_chunk`` steps [chunks, chunk, ...]: the
    step numbers, the sine disturbance (the same for every sample: computed once, not per
    element), the noise and the disturbance draws, padded to whole chunks."""
    n_steps, n_samples = noise.shape[0], dist.shape[1]
    chunk = min(metric_chunk, n_steps)
    n_chunks = -(-n_steps // chunk)
    pad = n_chunks * chunk - n_steps
    steps = jnp.arange(n_chunks * chunk, dtype=jnp.int32).reshape(n_chunks, chunk)
    two_pi_f = 2.0 * jnp.pi * scen.disturbance_frequency_hz
    sine = jnp.sin(two_pi_f * steps.astype(noise.dtype) * dt)
    noise = jnp.pad(noise, ((0, pad), (0, 0), (0, 0))).reshape(n_chunks, chunk, *noise.shape[1:])
    dist = jnp.pad(dist, ((0, pad), (0, 0))).reshape(n_chunks, chunk, n_samples)
    return steps, sine, noise, dist


def initial_carry(controller: Controller, x0: Array, n_candidates: int, record: bool):
    """The time loop's carry at step 0, every row [P, N]: the state stack, the second stack
    (the controller's memory, alive, error, command, and the output when recording), the
    solver's flag and the metric accumulators."""
    dtype, n_samples = x0.dtype, x0.shape[1]

    def batch(a: Array) -> Array:
        return jnp.broadcast_to(a, (n_candidates, n_samples))

    zero, one = jnp.zeros((), dtype), jnp.ones((), dtype)
    aux = [*controller.init_state(dtype), one, zero, zero] + [zero] * record
    sim = (jnp.stack([batch(r) for r in x0]), jnp.stack([batch(r) for r in aux]))
    return (
        (*sim, batch(jnp.asarray(True))),
        jax.tree_util.tree_map(batch, MetricAccumulator.init(dtype)),
    )


def hold_after(series: Array, last: Array) -> Array:
    """``series`` [..., T] with every value after index ``last`` [...] replaced by the value
    at ``last``."""
    held = jnp.take_along_axis(series, last[..., None], axis=-1)
    return jnp.where(jnp.arange(series.shape[-1]) <= last[..., None], series, held)


#: A call with at least this many samples has its sample axis split over the host devices,
#: its draws too (made where they are used).
SHARD_MIN_SAMPLES = 100
#: So does a batch of at least this many trajectories (candidates x samples).
SHARD_MIN_TRAJECTORIES = 1000


def sample_mesh(n_samples: int, n_candidates: int = 1) -> Mesh | None:
    """The host devices (one per core, see acjax.configure) to spread the sample axis over,
    or None to stay on one device: for calls of at least :data:`SHARD_MIN_SAMPLES` samples
    or :data:`SHARD_MIN_TRAJECTORIES` trajectories, when the samples divide evenly. Each
    device then runs its share of the time loop on its own thread. Small calls stay on one
    device: several of them run concurrently (the runs of a sweep, each on a simulation
    worker thread of the orchestrator)."""
    devices = jax.devices()
    n = len(devices)
    if n < 2 or n_samples % n:
        return None
    if n_samples < SHARD_MIN_SAMPLES and n_candidates * n_samples < SHARD_MIN_TRAJECTORIES:
        return None
    return Mesh(np.array(devices), ("samples",))


def _sample_sharding(mesh: Mesh, ndim: int) -> NamedSharding:
    return NamedSharding(mesh, PartitionSpec(*([None] * (ndim - 1)), "samples"))


def shard_samples(arrays, n_samples: int, n_candidates: int = 1):
    """Constrain the sample axis (the last one of each array) as :func:`sample_mesh` says."""
    mesh = sample_mesh(n_samples, n_candidates)
    if mesh is None:
        return arrays
    return jax.tree_util.tree_map(
        lambda a: jax.lax.with_sharding_constraint(a, _sample_sharding(mesh, a.ndim)), arrays
    )


#: XLA options for the simulator only (options this XLA does not know are all dropped). On
#: CPU, XLA's older elemental emitters compile the time loop's small fused kernels to faster
#: code than the default fusion emitters; 512-bit vectors where the CPU has them (AVX-512;
#: elsewhere a no-op) give the same numbers to the last bit (bench/README.md).
CPU_COMPILER_OPTIONS: dict[str, object] = {
    "xla_cpu_use_fusion_emitters": False,
    "xla_cpu_prefer_vector_width": 512,
}


@functools.cache
def compiler_options() -> dict[str, object] | None:
    """:data:`CPU_COMPILER_OPTIONS` if the default backend is the CPU and accepts them."""
    if jax.default_backend() != "cpu":
        return None
    try:
        jax.jit(lambda x: x + 1, compiler_options=CPU_COMPILER_OPTIONS)(0.0).block_until_ready()
    except Exception:  # an XLA that renamed or dropped the option: run with the defaults
        return None
    return dict(CPU_COMPILER_OPTIONS)


#: Memory the cached Monte Carlo draws may hold, all simulators together (least recently
#: used first out). A double-pendulum scenario's 100 x 1000-step draws take 2 MB.
DRAW_CACHE_BYTES = 256 * 2**20
#: Compiled simulators (and draw functions) kept, least recently used first out: a
#: configuration evicted is traced again when it is next asked for
MAX_COMPILED = 512


class LruCache:
    """A thread-safe map of at most ``max_items`` entries, and with ``size_of`` at most
    ``max_bytes`` of them, that forgets the least recently used first."""

    def __init__(self, max_items: int, *, max_bytes: int | None = None,
                 size_of: Callable[[object], int] | None = None) -> None:  # fmt: skip
        self.max_items, self.max_bytes, self.size_of = max_items, max_bytes, size_of
        self._items: OrderedDict = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()

    def get(self, key, default=None):
        with self._lock:
            if key not in self._items:
                return default
            self._items.move_to_end(key)
            return self._items[key]

    def setdefault(self, key, make: Callable[[], object]):
        """The entry of ``key``, made by ``make()`` (under the lock) where there is none."""
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                return self._items[key]
            value = make()
            self._put(key, value)
            return value

    def put(self, key, value) -> None:
        with self._lock:
            if key not in self._items:
                self._put(key, value)

    def _put(self, key, value) -> None:
        size = self.size_of(value) if self.size_of else 0
        if self.max_bytes is not None and size > self.max_bytes:
            return  # larger than the whole cache: not kept
        self._items[key] = value
        self._bytes += size
        while len(self._items) > self.max_items or (
            self.max_bytes is not None and self._bytes > self.max_bytes
        ):
            _, old = self._items.popitem(last=False)
            self._bytes -= self.size_of(old) if self.size_of else 0

    def clear(self) -> None:
        with self._lock:
            self._items.clear()
            self._bytes = 0

    def __len__(self) -> int:
        return len(self._items)

    @property
    def nbytes(self) -> int:
        return self._bytes


def _nbytes(draws: tuple[Array, ...]) -> int:
    """Bytes held by a set of draws, from their shapes."""
    return sum(math.prod(a.shape) * a.dtype.itemsize for a in draws)


class SimulatorCache:
    """Everything the simulator keeps between calls, each part bounded: the compiled
    simulators, draw functions and draw configurations (:data:`MAX_COMPILED` each), the Monte
    Carlo draws (:data:`DRAW_CACHE_BYTES`), and the count of traces (compilations) so far."""

    def __init__(self) -> None:
        self.compiled = LruCache(MAX_COMPILED)
        self.draw_fns = LruCache(MAX_COMPILED)
        self.draws = LruCache(2**31, max_bytes=DRAW_CACHE_BYTES, size_of=_nbytes)
        #: (plant, N, horizon) -> the number that stands for it in the draws' keys (never
        #: reused: a configuration evicted and met again gets a new one)
        self.draw_configs = LruCache(MAX_COMPILED)
        self._traces = 0
        self._lock = threading.Lock()

    def count_trace(self) -> None:
        with self._lock:
            self._traces += 1

    @property
    def traces(self) -> int:
        return self._traces

    def reset(self) -> None:
        """Forget every compiled simulator and every draw (the trace count stays: it counts
        the process's compilations)."""
        for part in (self.compiled, self.draw_fns, self.draws, self.draw_configs):
            part.clear()

    def stats(self) -> dict[str, int]:
        return {"compiled": len(self.compiled), "draw_functions": len(self.draw_fns),
                "draws": len(self.draws), "draw_bytes": self.draws.nbytes,
                "traces": self.traces}  # fmt: skip


#: The process's simulator cache
CACHE = SimulatorCache()
_NUMBERS = itertools.count()


def trace_count() -> int:
    """How many times a batch simulation or its draws have been traced (= compiled) in this
    process."""
    return CACHE.traces


def _count_trace() -> None:
    CACHE.count_trace()


def clear_draw_cache() -> None:
    """Forget every cached draw (they are recomputed on demand)."""
    CACHE.draws.clear()


class BatchSimulator:
    """The compiled Monte Carlo for one static configuration (see :func:`batch_simulator`).

    Calling it is ``simulate(gains, draws(scen, key))``. The draws (initial states,
    parameters, noise) depend only on the key, the scenario's levels and the configuration,
    never on the gains, so they are cached: every proposal of a design run (one seed, one
    scenario) after the first skips the random number generation.
    """

    def __init__(self, plant: Plant, n_samples: int, n_steps: int, simulate: Callable) -> None:
        self._plant = plant
        self._n_samples = n_samples
        self._n_steps = n_steps
        self._simulate = simulate
        # the draws are shared by every simulator of a (plant, N, horizon); a number stands
        # for that triple in their keys, so the plant is hashed once here, not per call (an
        # equinox module's hash walks its fields)
        self._draws_of = CACHE.draw_configs.setdefault((plant, n_samples, n_steps),
                                                       lambda: next(_NUMBERS))  # fmt: skip
        self._drawers: dict[str, Callable] = {}

    def draws(self, scen: ScenarioArrays, key: Array | int, dtype) -> tuple[Array, ...]:
        """(x0, params, noise, dist) for ``scen`` and ``key`` (a jax key, or an int seed
        standing for ``jax.random.key(seed)``), from the cache if there."""
        dtype = np.dtype(dtype)
        levels = pack_levels(scen, dtype)
        key = _host_key(key)
        seed = key.tobytes() if isinstance(key, np.ndarray) else _key_bytes(key)
        cache_key = (self._draws_of, dtype.str, seed, levels.tobytes())
        hit = CACHE.draws.get(cache_key)
        if hit is not None:
            return hit
        draw = self._drawers.get(dtype.str)
        if draw is None:
            draw = self._drawers[dtype.str] = _draw_fn(
                self._plant, self._n_samples, self._n_steps, dtype
            )
        draws = draw(levels, key)
        CACHE.draws.put(cache_key, draws)
        return draws

    def simulate(self, gains, scen: ScenarioArrays, draws, dt, target) -> dict[str, Array]:
        """The results for ``gains`` under given ``draws`` (see :meth:`draws`)."""
        gains = gains if hasattr(gains, "dtype") else np.asarray(gains)
        return self._simulate(gains, pack_levels(scen, gains.dtype, dt, target), draws)

    def __call__(
        self, gains, scen: ScenarioArrays, key: Array | int, dt, target
    ) -> dict[str, Array]:
        gains = gains if hasattr(gains, "dtype") else np.asarray(gains)
        draws = self.draws(scen, key, gains.dtype)
        return self._simulate(gains, pack_levels(scen, gains.dtype, dt, target), draws)


def sample_draws(plant: Plant, scen: ScenarioArrays, key: Array | int, n_samples: int,
                 n_steps: int, dtype) -> tuple[Array, ...]:  # fmt: skip
    """(x0, params, noise, dist) of every Monte Carlo of (``plant``, N, horizon) under
    ``scen`` and ``key``: the very draws its simulators use (the cached ones where made)."""
    return BatchSimulator(plant, n_samples, n_steps, simulate=None).draws(scen, key, dtype)


def _host_key(key: Array | int) -> np.ndarray | Array:
    """A threefry key as its uint32[2] data on the host (an int seed, a raw key or a typed
    threefry key): the draws' jit takes it with the levels, no device transfer of its own.
    A key of another implementation is returned as it is."""
    if isinstance(key, (int, np.integer)):
        return threefry_seed_data(int(key))
    if not jax.dtypes.issubdtype(key.dtype, jax.dtypes.prng_key):
        return np.asarray(key, np.uint32)
    if str(jax.random.key_impl(key)) == threefry_prng_impl.name:
        return np.asarray(jax.random.key_data(key))
    return key


def _key_bytes(key: Array) -> bytes:
    return str(jax.random.key_impl(key)).encode() + np.asarray(jax.random.key_data(key)).tobytes()


def _draw_fn(plant: Plant, n_samples: int, n_steps: int, dtype: np.dtype) -> Callable:
    """The compiled draws of a (plant, N, horizon, dtype), from :data:`CACHE`."""
    return CACHE.draw_fns.setdefault((plant, n_samples, n_steps, np.dtype(dtype).str),
                                     lambda: _make_draw_fn(plant, n_samples, n_steps, dtype))


def _make_draw_fn(plant: Plant, n_samples: int, n_steps: int, dtype: np.dtype) -> Callable:
    def draw(levels, key):
        _count_trace()
        scen = unpack_levels(levels)
        return draw_samples(plant, scen, key, n_samples, n_steps, dtype)

    # where the simulation splits the samples over the host devices, the draws are made
    # split the same way: each device draws its own share (the same numbers, since the
    # random bits are a function of the position) and nothing moves between devices
    mesh = sample_mesh(n_samples)
    shardings = None if mesh is None else tuple(_sample_sharding(mesh, d) for d in (2, 2, 3, 2))
    return jax.jit(draw, out_shardings=shardings, compiler_options=compiler_options())


def batch_simulator(
    plant: Plant,
    controller: Controller,
    *,
    solver: Solver | str,
    profile: MetricProfile | str,
    n_steps: int,
    n_samples: int,
    record: bool = False,
    metric_chunk: int = METRIC_CHUNK,
    paired: bool = False,
) -> BatchSimulator:
    """The compiled Monte Carlo ``(gains[P, G], scen, key, dt, target) -> results`` for a
    static configuration (``key`` a jax key, or an int seed for ``jax.random.key(seed)``;
    host inputs are fastest; ``paired``: gains [P, N, G], each sample simulated with its own
    row, N trajectories a candidate instead of a row's N). Results: ``metrics``
    [len(METRIC_NAMES), P, N] (in that order), ``solver_ok`` [P, N] and, when ``record``,
    ``y`` and ``u`` [P, N, n_steps]. One compile per configuration and P (plus one of the
    draws per plant, N, horizon and dtype)."""
    solver, profile = solver_named(solver), profile_named(profile)
    if metric_chunk < 1:
        raise ValueError("metric_chunk must be >= 1")
    key = (plant, controller, solver, profile, n_steps, n_samples, record, metric_chunk,
           paired)  # fmt: skip
    fn = CACHE.compiled.get(key)
    if fn is not None:
        return fn
    return CACHE.compiled.setdefault(key, lambda: _make_simulator(
        plant, controller, solver, profile, n_steps, n_samples, record, metric_chunk, paired))


def _make_simulator(plant: Plant, controller: Controller, solver: Solver,
                    profile: MetricProfile, n_steps: int, n_samples: int, record: bool,
                    metric_chunk: int, paired: bool) -> BatchSimulator:  # fmt: skip
    """A new :class:`BatchSimulator` (jitted, compiled on its first call)."""
    step = make_step(plant, solver)

    def run(gains, levels, draws):
        _count_trace()
        dtype = gains.dtype
        scen = unpack_levels(levels)
        dt, target = levels[-2], levels[-1]
        x0, params, noise, dist = shard_samples(draws, n_samples, gains.shape[0])
        metrics, solver_ok, recorded = simulate_batch(
            plant, controller, step, profile, record, gains, x0, params, noise, dist,
            scen, dt, target, metric_chunk, paired,
        )  # fmt: skip

        # one stacked array: a single device-to-host transfer instead of one per metric
        stacked = jnp.stack([metrics[name].astype(dtype) for name in METRIC_NAMES])
        out = {"metrics": stacked, "solver_ok": solver_ok}
        if record:
            out["y"], out["u"] = recorded
        return out

    options = compiler_options()
    key = config_key("batch simulator", plant, controller, solver, profile, n_steps, n_samples,
                     record, metric_chunk, paired, repr(options))  # fmt: skip
    return BatchSimulator(plant, n_samples, n_steps, StoredProgram(run, options, key))
