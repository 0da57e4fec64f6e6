"""Fast random numbers for the Monte Carlo: jax's threefry2x32 bits, bit for bit, lowered as
one fused elementwise kernel; and float32 Gaussians built on them that XLA vectorises fully.

On CPU jax lowers the threefry hash as a rolled loop of five passes over the whole array
(to keep compile times short in programs with many draws); the Monte Carlo draws half a
million numbers at once, and the rolled loop made the bits cost more than the double
pendulum's simulation. :func:`fused_threefry_key` re-wraps a threefry key in an
implementation whose ``random_bits`` computes the same hash unrolled, which XLA fuses and
vectorises: same seed, same numbers (``bench/bench_rng.py`` times both).

:func:`standard_normal` turns jax's uniforms into Gaussians by the same inverse error function
jax uses (Giles 2010, single precision), written without ``log1p``: XLA's ``erf_inv`` expands
``log1p`` with a division, and that division makes LLVM vectorise the whole kernel at half
width (8 float32 lanes instead of 16 on AVX-512). Its numbers are jax's ``normal`` to within a
few float32 roundings, not bit for bit.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array, lax
from jax.extend.random import define_prng_impl, threefry_prng_impl

#: Threefry-2x32 rotation constants (Salmon et al. 2011), alternating per group of 4 rounds.
_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))
#: The key-schedule parity constant of Threefry.
_KEY_PARITY = np.uint32(0x1BD11BDA)
#: Threefry-2x32 with 20 rounds: 5 groups of 4, a key injection after each group.
_GROUPS = 5


def _rotate_left(v: Array, r: int) -> Array:
    return (v << np.uint32(r)) | (v >> np.uint32(32 - r))


def threefry2x32_unrolled(k1: Array, k2: Array, x1: Array, x2: Array) -> tuple[Array, Array]:
    """The Threefry-2x32 hash of the counter pairs (x1, x2) under key (k1, k2), unrolled;
    equal to ``jax.extend.random.threefry_2x32``."""
    schedule = (k1, k2, k1 ^ k2 ^ _KEY_PARITY)
    x1, x2 = x1 + schedule[0], x2 + schedule[1]
    for group in range(_GROUPS):
        for r in _ROTATIONS[group % 2]:
            x1 = x1 + x2
            x2 = x1 ^ _rotate_left(x2, r)
        x1 = x1 + schedule[(group + 1) % 3]
        x2 = x2 + schedule[(group + 2) % 3] + np.uint32(group + 1)
    return x1, x2


def _random_bits(key: Array, bit_width: int, shape: tuple[int, ...]) -> Array:
    """jax's partitionable threefry bits: counter i (a 64-bit index into the flattened shape,
    as two 32-bit words) hashed under the key; both output words XOR-ed for widths up to 32,
    concatenated for 64."""
    size = math.prod(shape)
    if not jax.config.jax_threefry_partitionable or size >= 2**32:
        return threefry_prng_impl.random_bits(key, bit_width, shape)
    low = lax.iota(np.uint32, size).reshape(shape)
    b1, b2 = threefry2x32_unrolled(key[0], key[1], jnp.zeros(shape, np.uint32), low)
    dtype = np.dtype(f"uint{bit_width}")
    if bit_width == 64:
        return (b1.astype(dtype) << np.uint64(32)) | b2.astype(dtype)
    return (b1 ^ b2).astype(dtype)


FUSED_THREEFRY = define_prng_impl(
    key_shape=(2,),
    seed=threefry_prng_impl.seed,
    split=threefry_prng_impl.split,
    random_bits=_random_bits,
    fold_in=threefry_prng_impl.fold_in,
    name="threefry2x32_fused",
    tag="fry_fused",
)


#: Giles (2010), "Approximating the erfinv function" (GPU Computing Gems), single precision:
#: erfinv(x) = x p(w) with w = -log((1 - x)(1 + x)); p a polynomial in w - 2.5 where w < 5
#: (the central region), in sqrt(w) - 3 beyond. Highest power first. The same coefficients
#: as XLA's ``ErfInv32``.
_ERFINV_CENTRAL = (
    2.81022636e-08, 3.43273939e-07, -3.5233877e-06, -4.39150654e-06, 0.00021858087,
    -0.00125372503, -0.00417768164, 0.246640727, 1.50140941,
)  # fmt: skip
_ERFINV_TAIL = (
    -0.000200214257, 0.000100950558, 0.00134934322, -0.00367342844, 0.00573950773,
    -0.0076224613, 0.00943887047, 1.00167406, 2.83297682,
)  # fmt: skip
#: Where the central polynomial hands over to the tail one, in w.
_ERFINV_SPLIT = 5.0


def _horner(coefficients: tuple[float, ...], z: Array) -> Array:
    total = jnp.full_like(z, coefficients[0])
    for c in coefficients[1:]:
        total = total * z + np.float32(c)
    return total


def erfinv_float32(x: Array) -> Array:
    """The inverse error function of float32 ``x`` in (-1, 1), within a few float32 roundings
    of ``lax.erf_inv`` (the same method); ``(1 - x)(1 + x)`` keeps full relative accuracy
    (``1 - |x|`` is exact for ``|x| >= 0.5``) without ``log1p``'s division."""
    w = -jnp.log((1.0 - x) * (1.0 + x))
    central = _horner(_ERFINV_CENTRAL, w - np.float32(2.5))
    tail = _horner(_ERFINV_TAIL, jnp.sqrt(w) - np.float32(3.0))
    return jnp.where(w < _ERFINV_SPLIT, central, tail) * x


#: The lowest uniform jax's ``normal`` maps: just above -1, so the inverse error function stays
#: finite.
_LOWEST = np.nextafter(np.float32(-1.0), np.float32(0.0))


def standard_normal(key: Array, shape: tuple[int, ...]) -> Array:
    """float32 standard normal draws: jax's ``normal`` method (the same uniforms, from
    ``key``'s bits, through sqrt(2) erfinv) with :func:`erfinv_float32`."""
    u = jax.random.uniform(key, shape, jnp.float32, minval=_LOWEST, maxval=1.0)
    return np.float32(np.sqrt(2.0)) * erfinv_float32(u)


def threefry_seed_data(seed: int) -> np.ndarray:
    """The data of ``jax.random.key(seed)`` (threefry2x32, 64-bit seeds: the high and the low
    32 bits), computed on the host without a device call; ``seed`` an int in the int64 range."""
    if not -(2**63) <= seed < 2**63:
        raise OverflowError(f"seed {seed} is outside the int64 range")
    bits = seed % 2**64
    return np.array([bits >> 32, bits & 0xFFFFFFFF], np.uint32)


def fused_threefry_key(key: Array) -> Array:
    """The same threefry key (typed, or legacy raw ``uint32[2]``) in the fused
    implementation; a key of another implementation is returned as it is."""
    if not jax.dtypes.issubdtype(key.dtype, jax.dtypes.prng_key):
        return jax.random.wrap_key_data(key, impl=FUSED_THREEFRY)
    if str(jax.random.key_impl(key)) != threefry_prng_impl.name:
        return key
    return jax.random.wrap_key_data(jax.random.key_data(key), impl=FUSED_THREEFRY)
