"""Performance metrics accumulated step by step inside the simulation scan (one pass, no
stored trajectory), in two profiles: ``paper`` (reproduces the paper's logs) and
``standard`` (textbook definitions that agree with ``control.step_info``)."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array

PROFILES = ("paper", "standard")
METRIC_NAMES = (
    "mse",
    "rmse",
    "settling_time",
    "overshoot",
    "rise_time",
    "zero_crossings",
    "control_zero_crossings",
    "control_effort",
    "steady_state_error",
    "stable",
)
#: Metrics where larger is better (the others: smaller is better).
HIGHER_IS_BETTER = frozenset({"stable"})

PAPER_SETTLING_BAND = 0.05  # fraction of |e0|; the paper's text says 2 %, its numbers use 5 %
STANDARD_SETTLING_BAND = 0.02
#: The paper's rise time is the first time |e| <= this (absolute, output units). The paper's
#: definition is not recoverable; this threshold reproduces every logged Tr within 0.01 s.
PAPER_RISE_THRESHOLD = 0.039
STANDARD_RISE_LIMITS = (0.1, 0.9)
#: |e0| below this is treated as 1 (scale for the band and the overshoot percentage).
MIN_ERROR_SCALE = 1e-9


class MetricAccumulator(eqx.Module):
    """Running sums and indices over the valid (pre-failure) samples of one trajectory."""

    e0: Array
    n_valid: Array
    sum_e2: Array
    sum_abs_u: Array
    last_outside: Array
    max_past_target: Array
    first_rise_lo: Array
    first_rise_hi: Array
    zero_crossings: Array
    control_zero_crossings: Array
    prev_e: Array
    prev_u: Array

    @staticmethod
    def init(dtype) -> MetricAccumulator:
        z = jnp.zeros((), dtype)
        i = jnp.zeros((), jnp.int32)
        return MetricAccumulator(z, i, z, z, i - 1, z, i - 1, i - 1, i, i, z, z)


def _scale(e0: Array) -> Array:
    a = jnp.abs(e0)
    return jnp.where(a > MIN_ERROR_SCALE, a, jnp.ones_like(a))


def accumulate(
    acc: MetricAccumulator, k: Array, e: Array, u: Array, alive: Array, profile: str
) -> MetricAccumulator:
    """Fold sample ``k`` (error ``e``, applied command ``u``) into ``acc`` if ``alive``."""
    first = k == 0
    e0 = jnp.where(first, e, acc.e0)
    scale = _scale(e0)
    direction = jnp.sign(e0)
    if profile == "paper":
        outside = jnp.abs(e) > PAPER_SETTLING_BAND * scale
        rise_lo = jnp.abs(e) <= PAPER_RISE_THRESHOLD
        rise_hi = rise_lo
    else:
        outside = jnp.abs(e) >= STANDARD_SETTLING_BAND * scale
        progress = 1.0 - direction * e / scale
        rise_lo = progress >= STANDARD_RISE_LIMITS[0]
        rise_hi = progress >= STANDARD_RISE_LIMITS[1]
    zc = (~first) & (jnp.sign(e) != jnp.sign(acc.prev_e))
    czc = (~first) & (jnp.sign(u) != jnp.sign(acc.prev_u))
    new = MetricAccumulator(
        e0=e0,
        n_valid=acc.n_valid + 1,
        sum_e2=acc.sum_e2 + e * e,
        sum_abs_u=acc.sum_abs_u + jnp.abs(u),
        last_outside=jnp.where(outside, k, acc.last_outside),
        max_past_target=jnp.maximum(acc.max_past_target, -direction * e),
        first_rise_lo=jnp.where((acc.first_rise_lo < 0) & rise_lo, k, acc.first_rise_lo),
        first_rise_hi=jnp.where((acc.first_rise_hi < 0) & rise_hi, k, acc.first_rise_hi),
        zero_crossings=acc.zero_crossings + zc.astype(jnp.int32),
        control_zero_crossings=acc.control_zero_crossings + czc.astype(jnp.int32),
        prev_e=e,
        prev_u=u,
    )
    return select(alive, new, acc)


def select(pred: Array, on_true, on_false):
    """Leaf-wise ``where`` over two PyTrees of the same structure."""
    return jax.tree_util.tree_map(lambda a, b: jnp.where(pred, a, b), on_true, on_false)


def finalize(acc: MetricAccumulator, alive: Array, dt: Array, profile: str) -> dict[str, Array]:
    """Turn the accumulator into metric values; ``alive`` is False if the sample failed.

    Times that never happen (settling, rise) are +inf; everything else is finite, computed
    over the valid prefix of a failed sample (the paper's rule).
    """
    n = jnp.maximum(acc.n_valid, 1)
    dtype = acc.sum_e2.dtype
    inf = jnp.asarray(jnp.inf, dtype)
    mse = acc.sum_e2 / n
    settled_index = acc.last_outside + 1
    settled = alive & (settled_index < acc.n_valid)
    settling_time = jnp.where(settled, settled_index * dt, inf)
    overshoot = jnp.maximum(acc.max_past_target, 0.0) / _scale(acc.e0) * 100.0
    if profile == "paper":
        rise_time = jnp.where(acc.first_rise_hi >= 0, acc.first_rise_hi * dt, inf)
        effort = acc.sum_abs_u
    else:
        both = (acc.first_rise_lo >= 0) & (acc.first_rise_hi >= 0)
        rise_time = jnp.where(both, (acc.first_rise_hi - acc.first_rise_lo) * dt, inf)
        effort = acc.sum_abs_u * dt
    return {
        "mse": mse,
        "rmse": jnp.sqrt(mse),
        "settling_time": settling_time,
        "overshoot": overshoot,
        "rise_time": rise_time,
        "zero_crossings": acc.zero_crossings.astype(dtype),
        "control_zero_crossings": acc.control_zero_crossings.astype(dtype),
        "control_effort": effort,
        "steady_state_error": jnp.abs(acc.prev_e),
        "stable": (alive & settled).astype(dtype),
    }
