"""Performance metrics accumulated chunk by chunk inside the simulation scan (one pass, no
stored trajectory), under a metric profile: :class:`PaperProfile` (reproduces the paper's
logs) or :class:`StandardProfile` (textbook definitions that agree with
``control.step_info``)."""

from __future__ import annotations

import abc
import dataclasses
from typing import ClassVar, final

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import Array

from acjax._names import METRIC_NAMES  # noqa: F401  (defined there, light; used here by many)
from acjax._options import by_name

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


#: Measurement noise judged as noise: this many standard deviations (a normal sample lies
#: within 3 sigma 99.7 % of the time).
NOISE_BAND_SIGMAS = 3.0


class MetricProfile(eqx.Module):
    """How settling, rise time and control effort are defined, and how measurement noise is
    told apart from the response. Static: a profile is part of the simulator's compiled
    configuration.

    ``noise_sigmas`` k sets a noise band ``h = k sigma`` from the scenario's measurement-noise
    level sigma (``h = 0`` in a noise-free scenario, so noise-free numbers never depend on k):

    - a zero crossing of the error counts only when it passes from below -h to above +h or
      back (hysteresis), and one of the command likewise with its own band: k sigma times
      the controller's noise gain (:meth:`acjax.Controller.noise_gain`) plus the actuator
      disturbance's amplitude;
    - the settling band is widened by h, and the overshoot is what the output goes past the
      target beyond h.

    So noise alone fails no design. The metrics are computed on the measured error (the
    paper's convention), which noise moves by up to about 3 sigma.
    """

    name: ClassVar[str]
    settling_band: eqx.AbstractVar[float]  #: a fraction of |e0|
    noise_sigmas: eqx.AbstractVar[float]

    def noise_robust(self) -> MetricProfile:
        """This profile with the noise band the agents judge by (:data:`NOISE_BAND_SIGMAS`)."""
        if self.noise_sigmas > 0:
            return self
        return dataclasses.replace(self, noise_sigmas=NOISE_BAND_SIGMAS)

    @abc.abstractmethod
    def outside_band(self, abs_e: Array, band: Array) -> Array:
        """Whether the error is outside the settling band of half-width ``band``."""

    @abc.abstractmethod
    def rise_flags(self, e: Array, abs_e: Array, direction: Array, scale: Array):
        """(reached the lower rise level, reached the upper one) per sample."""

    @abc.abstractmethod
    def rise_time(self, first_lo: Array, first_hi: Array, dt: Array, inf: Array) -> Array: ...

    @abc.abstractmethod
    def control_effort(self, sum_abs_u: Array, dt: Array) -> Array: ...


@final
class PaperProfile(MetricProfile):
    """The numbers of the paper's logs and tables: a 5 % band of |e0| (its text says 2 %),
    rise time the first time |e| <= 0.039, effort sum |u_k| without dt, and no noise band
    (``noise_sigmas=0``; design runs judge with :meth:`noise_robust`)."""

    name: ClassVar[str] = "paper"
    settling_band: float = eqx.field(default=PAPER_SETTLING_BAND, static=True)
    noise_sigmas: float = eqx.field(default=0.0, static=True)
    rise_threshold: float = eqx.field(default=PAPER_RISE_THRESHOLD, static=True)

    def outside_band(self, abs_e, band):
        return abs_e > band

    def rise_flags(self, e, abs_e, direction, scale):
        reached = abs_e <= self.rise_threshold
        return reached, reached

    def rise_time(self, first_lo, first_hi, dt, inf):
        return jnp.where(first_hi >= 0, first_hi * dt, inf)

    def control_effort(self, sum_abs_u, dt):
        return sum_abs_u


@final
class StandardProfile(MetricProfile):
    """Textbook definitions: a 2 % band, 10-90 % rise time, effort the integral of |u|, and
    the 3-sigma noise band."""

    name: ClassVar[str] = "standard"
    settling_band: float = eqx.field(default=STANDARD_SETTLING_BAND, static=True)
    noise_sigmas: float = eqx.field(default=NOISE_BAND_SIGMAS, static=True)
    rise_limits: tuple[float, float] = eqx.field(default=STANDARD_RISE_LIMITS, static=True)

    def outside_band(self, abs_e, band):
        return abs_e >= band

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
    #: the error's last side outside the noise band: -1, +1, or 0 (none yet); without a
    #: noise band, the sign of the last valid error
    side_e: Array
    side_u: Array  #: the command's, likewise

    @staticmethod
    def init(dtype) -> MetricAccumulator:
        z = jnp.zeros((), dtype)
        i = jnp.zeros((), jnp.int32)
        return MetricAccumulator(z, i, z, z, i - 1, z, i - 1, i - 1, i, i, z, i, i)


def _scale(e0: Array) -> Array:
    a = jnp.abs(e0)
    return jnp.where(a > MIN_ERROR_SCALE, a, jnp.ones_like(a))


def sign_changes(x: Array, counted: Array, valid: Array, side: Array) -> tuple[Array, Array]:
    """Sign changes of a chunk ``x`` [C] (0 is a sign of its own), the sign before it being
    ``side``; only samples where ``counted`` is set count. Returns (count, the sign of the
    last valid sample)."""
    s = jnp.sign(x).astype(jnp.int32)
    before = jnp.concatenate([side[None], s[:-1]])
    n_valid = jnp.sum(valid, dtype=jnp.int32)
    last = jnp.where(n_valid > 0, s[jnp.maximum(n_valid - 1, 0)], side)
    return jnp.sum(counted & (s != before), dtype=jnp.int32), last


def crossings(x: Array, counted: Array, h: Array, side: Array) -> tuple[Array, Array]:
    """Zero crossings of a chunk ``x`` [C] with hysteresis ``h``: a crossing is a sample
    beyond +-h on the other side from the last one beyond it (``side``, carried between
    chunks: -1, +1, or 0 before any). Only samples where ``counted`` is set count; the
    others (the first step, failed steps) only set the side. Returns (count, side after the
    chunk). With ``h = 0`` these are the sign changes of ``x`` except at exact zeros."""
    s = jnp.where(x > h, 1, jnp.where(x < -h, -1, 0)).astype(jnp.int32)
    # the side after each sample: the last nonzero s so far (a running max of position and
    # side packed in one integer), else the carried side
    packed = jnp.where(s != 0, jnp.arange(x.shape[0], dtype=jnp.int32) * 4 + s + 1, -1)
    last = jax.lax.cummax(packed, axis=0)
    after = jnp.where(last >= 0, last % 4 - 1, side)
    before = jnp.concatenate([side[None], after[:-1]])
    crossed = counted & (s != 0) & (before != 0) & (s != before)
    return jnp.sum(crossed, dtype=jnp.int32), after[-1]


def accumulate(
    acc: MetricAccumulator,
    k: Array,
    e: Array,
    u: Array,
    valid: Array,
    profile: MetricProfile,
    h_e: Array,
    h_u: Array,
) -> MetricAccumulator:
    """Fold a chunk of consecutive samples into ``acc``: step indices ``k``, errors ``e``,
    applied commands ``u`` and ``valid`` (all [C]); ``valid`` must be a prefix of the chunk
    (a sample is valid until its trajectory fails), and chunks must arrive in order. ``h_e``
    and ``h_u`` are the noise bands of the error and the command (see
    :class:`MetricProfile`).

    Folding a chunk at a time instead of a step at a time keeps the accumulator out of the
    time loop's carry: every carried value would cost XLA a kernel per step, and the loop body
    must stay within 8 kernels (see ``acjax._simulate.simulate_batch``).
    """
    first = k[0] == 0
    e0 = jnp.where(first, e[0], acc.e0)
    scale = _scale(e0)
    direction = jnp.sign(e0)
    abs_e = jnp.abs(e)
    outside = profile.outside_band(abs_e, profile.settling_band * scale + h_e)
    rise_lo, rise_hi = profile.rise_flags(e, abs_e, direction, scale)
    counted = valid & (k > 0)
    if profile.noise_sigmas > 0:
        # failed samples must not move the side: they are beyond the valid prefix
        zc, side_e = crossings(jnp.where(valid, e, 0.0), counted, h_e, acc.side_e)
        czc, side_u = crossings(jnp.where(valid, u, 0.0), counted, h_u, acc.side_u)
    else:  # no noise band: plain sign changes, the paper's count (and cheaper)
        zc, side_e = sign_changes(e, counted, valid, acc.side_e)
        czc, side_u = sign_changes(u, counted, valid, acc.side_u)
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
        zero_crossings=acc.zero_crossings + zc,
        control_zero_crossings=acc.control_zero_crossings + czc,
        prev_e=jnp.where(n_new > 0, e[last], acc.prev_e),
        side_e=side_e,
        side_u=side_u,
    )


def select(pred: Array, on_true, on_false):
    """Leaf-wise ``where`` over two PyTrees of the same structure."""
    return jax.tree_util.tree_map(lambda a, b: jnp.where(pred, a, b), on_true, on_false)


def finalize(
    acc: MetricAccumulator, alive: Array, dt: Array, profile: MetricProfile, h_e: Array
) -> dict[str, Array]:
    """Turn the accumulator into metric values; ``alive`` is False if the sample failed;
    ``h_e`` is the error's noise band.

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
    overshoot = jnp.maximum(acc.max_past_target - h_e, 0.0) / _scale(acc.e0) * 100.0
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
