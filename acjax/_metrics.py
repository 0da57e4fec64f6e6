"""Performance metrics accumulated chunk by chunk inside the simulation scan (one pass, no
stored trajectory), under a metric profile: :class:`PaperProfile` (reproduces the paper's
logs) or :class:`StandardProfile` (textbook definitions that agree with
``control.step_info``)."""

from __future__ import annotations

import abc
from typing import ClassVar, final

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array

from acjax._options import by_name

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


class MetricProfile(eqx.Module):
    """How settling, rise time and control effort are defined. Static: a profile is part of
    the simulator's compiled configuration."""

    name: ClassVar[str]
    settling_band: eqx.AbstractVar[float]  #: a fraction of |e0|

    @abc.abstractmethod
    def outside_band(self, abs_e: Array, scale: Array) -> Array:
        """Whether the error is outside the settling band."""

    @abc.abstractmethod
    def rise_flags(self, e: Array, abs_e: Array, direction: Array, scale: Array):
        """(reached the lower rise level, reached the upper one) per sample."""

    @abc.abstractmethod
    def rise_time(self, first_lo: Array, first_hi: Array, dt: Array, inf: Array) -> Array: ...

    @abc.abstractmethod
    def control_effort(self, sum_abs_u: Array, dt: Array) -> Array: ...


@final
class PaperProfile(MetricProfile):
    """The numbers of the paper's logs: a 5 % band of |e0| (its text says 2 %), rise time
    the first time |e| <= 0.039, effort sum |u_k| without dt."""

    name: ClassVar[str] = "paper"
    settling_band: float = eqx.field(default=PAPER_SETTLING_BAND, static=True)
    rise_threshold: float = eqx.field(default=PAPER_RISE_THRESHOLD, static=True)

    def outside_band(self, abs_e, scale):
        return abs_e > self.settling_band * scale

    def rise_flags(self, e, abs_e, direction, scale):
        reached = abs_e <= self.rise_threshold
        return reached, reached

    def rise_time(self, first_lo, first_hi, dt, inf):
        return jnp.where(first_hi >= 0, first_hi * dt, inf)

    def control_effort(self, sum_abs_u, dt):
        return sum_abs_u


@final
class StandardProfile(MetricProfile):
    """Textbook definitions: a 2 % band, 10-90 % rise time, effort the integral of |u|."""

    name: ClassVar[str] = "standard"
    settling_band: float = eqx.field(default=STANDARD_SETTLING_BAND, static=True)
    rise_limits: tuple[float, float] = eqx.field(default=STANDARD_RISE_LIMITS, static=True)

    def outside_band(self, abs_e, scale):
        return abs_e >= self.settling_band * scale

    def rise_flags(self, e, abs_e, direction, scale):
        progress = 1.0 - direction * e / scale
        return progress >= self.rise_limits[0], progress >= self.rise_limits[1]

    def rise_time(self, first_lo, first_hi, dt, inf):
        both = (first_lo >= 0) & (first_hi >= 0)
        return jnp.where(both, (first_hi - first_lo) * dt, inf)

    def control_effort(self, sum_abs_u, dt):
        return sum_abs_u * dt


#: The profiles by the names the CLI and YAML use.
PROFILES: dict[str, MetricProfile] = {"paper": PaperProfile(), "standard": StandardProfile()}


def profile_named(profile: str | MetricProfile) -> MetricProfile:
    """A profile object from its name (an object is returned as it is)."""
    return by_name(PROFILES, profile, MetricProfile, "profile")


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
    acc: MetricAccumulator, k: Array, e: Array, u: Array, valid: Array, profile: MetricProfile
) -> MetricAccumulator:
    """Fold a chunk of consecutive samples into ``acc``: step indices ``k``, errors ``e``,
    applied commands ``u`` and ``valid`` (all [C]); ``valid`` must be a prefix of the chunk
    (a sample is valid until its trajectory fails), and chunks must arrive in order.

    Folding a chunk at a time instead of a step at a time keeps the accumulator out of the
    time loop's carry: every carried value would cost XLA a kernel per step, and the loop body
    must stay within 8 kernels (see ``acjax._simulate.simulate_batch``).
    """
    first = k[0] == 0
    e0 = jnp.where(first, e[0], acc.e0)
    scale = _scale(e0)
    direction = jnp.sign(e0)
    abs_e = jnp.abs(e)
    outside = profile.outside_band(abs_e, scale)
    rise_lo, rise_hi = profile.rise_flags(e, abs_e, direction, scale)
    previous_e = jnp.concatenate([acc.prev_e[None], e[:-1]])
    previous_u = jnp.concatenate([acc.prev_u[None], u[:-1]])
    counted = valid & (k > 0)
    zc = counted & (jnp.sign(e) != jnp.sign(previous_e))
    czc = counted & (jnp.sign(u) != jnp.sign(previous_u))
    zero = jnp.zeros_like(e)
    never = jnp.iinfo(jnp.int32).max

    def first_index(so_far: Array, hit: Array) -> Array:
        found = jnp.min(jnp.where(valid & hit, k, never))
        return jnp.where(so_far >= 0, so_far, jnp.where(found < never, found, -1))

    n_new = jnp.sum(valid, dtype=jnp.int32)
    last = jnp.maximum(n_new - 1, 0)
    return MetricAccumulator(
        e0=e0,
        n_valid=acc.n_valid + n_new,
        sum_e2=acc.sum_e2 + jnp.sum(jnp.where(valid, e * e, zero)),
        sum_abs_u=acc.sum_abs_u + jnp.sum(jnp.where(valid, jnp.abs(u), zero)),
        last_outside=jnp.maximum(acc.last_outside, jnp.max(jnp.where(valid & outside, k, -1))),
        max_past_target=jnp.maximum(
            acc.max_past_target, jnp.max(jnp.where(valid, -direction * e, acc.max_past_target))
        ),
        first_rise_lo=first_index(acc.first_rise_lo, rise_lo),
        first_rise_hi=first_index(acc.first_rise_hi, rise_hi),
        zero_crossings=acc.zero_crossings + jnp.sum(zc, dtype=jnp.int32),
        control_zero_crossings=acc.control_zero_crossings + jnp.sum(czc, dtype=jnp.int32),
        prev_e=jnp.where(n_new > 0, e[last], acc.prev_e),
        prev_u=jnp.where(n_new > 0, u[last], acc.prev_u),
    )


def select(pred: Array, on_true, on_false):
    """Leaf-wise ``where`` over two PyTrees of the same structure."""
    return jax.tree_util.tree_map(lambda a, b: jnp.where(pred, a, b), on_true, on_false)


def finalize(
    acc: MetricAccumulator, alive: Array, dt: Array, profile: MetricProfile
) -> dict[str, Array]:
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
    rise_time = profile.rise_time(acc.first_rise_lo, acc.first_rise_hi, dt, inf)
    effort = profile.control_effort(acc.sum_abs_u, dt)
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
