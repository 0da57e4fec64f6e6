"""The fused threefry implementation gives jax's threefry numbers, bit for bit; the host-side
seed gives jax's keys; the vectorised Gaussians are jax's method, as accurate as its."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.extend.random import threefry_2x32

from acjax._rng import (
    erfinv_float32,
    fused_threefry_key,
    standard_normal,
    threefry2x32_unrolled,
    threefry_seed_data,
)

SHAPES = [(), (1,), (7,), (3, 5), (1000, 4, 100)]


def test_hash_equals_jax_threefry_2x32() -> None:
    rng = np.random.default_rng(0)
    keypair = rng.integers(0, 2**32, 2, dtype=np.uint32)
    count = rng.integers(0, 2**32, 1000, dtype=np.uint32)
    expected = threefry_2x32(jnp.asarray(keypair), jnp.asarray(count))
    # jax hashes the two halves of ``count`` as the counter pairs
    half = count.size // 2
    x1, x2 = threefry2x32_unrolled(
        jnp.uint32(keypair[0]), jnp.uint32(keypair[1]), count[:half], count[half:]
    )
    np.testing.assert_array_equal(np.concatenate([x1, x2]), expected)


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("dtype", [jnp.uint8, jnp.uint16, jnp.uint32, jnp.uint64])
def test_bits_equal_jax(shape, dtype) -> None:
    for seed in (0, 12345):
        key = jax.random.key(seed)
        expected = jax.random.bits(key, shape, dtype)
        got = jax.random.bits(fused_threefry_key(key), shape, dtype)
        assert got.dtype == expected.dtype
        np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
def test_draws_split_and_fold_in_equal_jax(dtype) -> None:
    key = jax.random.key(3)
    fused = fused_threefry_key(key)
    for a, b in [
        (jax.random.normal(key, (50, 3), dtype), jax.random.normal(fused, (50, 3), dtype)),
        (
            jax.random.uniform(key, (9,), dtype, -2, 5),
            jax.random.uniform(fused, (9,), dtype, -2, 5),
        ),
        (
            jax.random.normal(jax.random.split(key, 4)[2], (8,), dtype),
            jax.random.normal(jax.random.split(fused, 4)[2], (8,), dtype),
        ),
        (
            jax.random.normal(jax.random.fold_in(key, 17), (8,), dtype),
            jax.random.normal(jax.random.fold_in(fused, 17), (8,), dtype),
        ),
    ]:
        np.testing.assert_array_equal(a, b)
    # inside jit as well
    draw = jax.jit(lambda k: jax.random.normal(fused_threefry_key(k), (64, 5), dtype))
    np.testing.assert_array_equal(draw(key), jax.random.normal(key, (64, 5), dtype))


def test_legacy_and_foreign_keys() -> None:
    raw = jax.random.PRNGKey(5)
    np.testing.assert_array_equal(
        jax.random.normal(fused_threefry_key(raw), (10,)), jax.random.normal(raw, (10,))
    )
    rbg = jax.random.key(5, impl="rbg")
    assert fused_threefry_key(rbg) is rbg


@pytest.mark.perf
def test_fused_bits_lower_without_a_loop() -> None:
    """The point of the module: jax's CPU lowering is a rolled ``while`` loop, ours is not."""
    key = jax.random.key(0)

    def hlo(fn):
        return jax.jit(fn).lower(key).as_text()

    if jax.default_backend() == "cpu":
        assert "while" in hlo(lambda k: jax.random.bits(k, (1000, 4, 100), jnp.uint32))
    assert "while" not in hlo(
        lambda k: jax.random.bits(fused_threefry_key(k), (1000, 4, 100), jnp.uint32)
    )


@pytest.mark.parametrize(
    "seed", [0, 1, 12345, 2**31 - 1, 2**31, 2**32 + 5, 2**63 - 1, -1, -(2**63)]
)
def test_host_seed_data_is_jax_key_data(seed) -> None:
    expected = np.asarray(jax.random.key_data(jax.random.key(seed)))
    got = threefry_seed_data(seed)
    assert got.dtype == np.uint32
    np.testing.assert_array_equal(got, expected)


def test_host_seed_rejects_what_jax_rejects() -> None:
    for seed in (2**63, -(2**63) - 1):
        with pytest.raises(OverflowError):
            jax.random.key(seed)
        with pytest.raises(OverflowError):
            threefry_seed_data(seed)


def _float32_grid() -> np.ndarray:
    """Every 1024th float32 in [1e-37, 1) (XLA flushes subnormal results to zero), zero, and
    the extremes the uniforms reach, with their negatives."""
    start = np.float32(1e-37).view(np.int32)
    stop = np.float32(1.0).view(np.int32)
    positive = np.arange(start, stop, 1024, dtype=np.int32).view(np.float32)
    edges = np.float32([0.0, 1 - 2**-23, 1 - 2**-22, 1 - 2**-20, 1e-30, 1e-7, 0.5, 0.9])
    x = np.concatenate(
        [positive, edges, np.nextafter(np.float32(1), np.float32(0), dtype=np.float32)[None]]
    )
    return np.concatenate([x, -x])


def test_erfinv_float32_is_within_4_ulp_of_the_exact_value() -> None:
    scipy_special = pytest.importorskip("scipy.special")
    x = _float32_grid()
    exact = scipy_special.erfinv(x.astype(np.float64))
    got = np.asarray(jax.jit(erfinv_float32)(x)).astype(np.float64)
    ulp = np.spacing(np.abs(exact).astype(np.float32)).astype(np.float64)
    ulps = np.abs(got - exact) / np.maximum(ulp, np.spacing(np.float32(0)))
    assert np.all(np.isfinite(got))
    assert ulps.max() <= 4.0, (x[np.argmax(ulps)], ulps.max())


def test_standard_normal_is_jax_normal_to_float32_rounding() -> None:
    for seed, shape in [(0, (1000, 4, 100)), (7, (3, 5)), (9, ())]:
        key = jax.random.key(seed)
        expected = np.asarray(jax.random.normal(key, shape, jnp.float32))
        draw = jax.jit(standard_normal, static_argnums=1)
        got = np.asarray(draw(fused_threefry_key(key), shape))
        assert got.dtype == np.float32 and got.shape == shape
        np.testing.assert_allclose(got, expected, rtol=2e-5, atol=1e-6)
        # jax's threefry key and the fused one: the same bits, so the same numbers
        np.testing.assert_array_equal(got, np.asarray(draw(key, shape)))
    z = np.asarray(standard_normal(jax.random.key(1), (200_000,)))
    assert abs(z.mean()) < 0.01 and abs(z.std() - 1.0) < 0.01
    assert abs(np.mean(np.abs(z) > 3.0) - 0.0027) < 0.0008


@pytest.mark.perf
def test_standard_normal_compiles_without_log1p_or_a_division() -> None:
    """The point of erfinv_float32: XLA computes jax's erf_inv through log1p, whose division
    halves the kernel's vector width on CPU; ours has no log1p and no division."""
    key = jax.random.key(0)

    def hlo(fn):
        return jax.jit(fn).lower(key).compile().as_text()

    assert "log-plus-one" in hlo(lambda k: jax.random.normal(k, (64,), jnp.float32))
    ours = hlo(lambda k: standard_normal(k, (64,)))
    assert "log-plus-one" not in ours and " divide(" not in ours and "erf-inv" not in ours
