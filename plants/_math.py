"""``sin`` and ``cos`` for plant vector fields, written in plain arithmetic so that XLA's CPU
backend vectorises them across Monte Carlo samples.

Why: XLA lowers ``jnp.sin``/``jnp.cos`` on CPU to one scalar libm call per element, which
does not vectorise, and the trig dominated the double pendulum's step.

Method (fdlibm's): reduce ``x = q pi/2 + r`` with |r| <= pi/4 by a three-part Cody-Waite
split of pi/2, evaluate fdlibm's minimax kernels for sin and cos on ``r`` and pick by
quadrant ``q mod 4``. Always computed in float64 (float32 inputs are widened and the result
narrowed). Accuracy (``tests/test_plants.py``): within 2 ulp of NumPy's ``sin``/``cos`` for
|x| <= 1e9, or 1e-31 |x| near their zeros (the simulator freezes states beyond 1e8); larger
arguments lose accuracy gradually. NaN and inf give NaN. Derivatives: d sin = cos, d cos =
-sin.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array

_TWO_OVER_PI = 6.36619772367581382433e-01
# pi/2 = _PIO2[0] + _PIO2[1] + _PIO2[2] (+ 8.5e-32); the first two have 33 significant bits,
# so q * _PIO2[0] and q * _PIO2[1] are exact for |q| < 2**20.
_PIO2 = (1.57079632673412561417e00, 6.07710050630396597660e-11, 2.02226624871116645580e-21)
# fdlibm __kernel_sin / __kernel_cos coefficients on [-pi/4, pi/4]
_SIN = (
    -1.66666666666666324348e-01,
    8.33333333332248946124e-03,
    -1.98412698298579493134e-04,
    2.75573137070700676789e-06,
    -2.50507602534068634195e-08,
    1.58969099521155010221e-10,
)
_COS = (
    4.16666666666666019037e-02,
    -1.38888888888741095749e-03,
    2.48015872894767294178e-05,
    -2.75573143513906633035e-07,
    2.08757232129817482790e-09,
    -1.13596475577881948265e-11,
)


def _horner(z: Array, coefficients: tuple[float, ...]) -> Array:
    acc = coefficients[-1]
    for c in reversed(coefficients[:-1]):
        acc = c + z * acc
    return acc


def _sincos(x: Array) -> tuple[Array, Array]:
    x = jnp.asarray(x)
    out_dtype = x.dtype if jnp.issubdtype(x.dtype, jnp.floating) else jnp.result_type(float)
    x = x.astype(jnp.float64)
    p1, p2, p3 = _PIO2
    q = jnp.round(x * _TWO_OVER_PI)
    r = ((x - q * p1) - q * p2) - q * p3
    z = r * r
    s = r + r * z * _horner(z, _SIN)
    half_z = 0.5 * z
    w = 1.0 - half_z
    c = w + (((1.0 - w) - half_z) + z * z * _horner(z, _COS))
    quadrant = q - 4.0 * jnp.floor(q * 0.25)
    sin = jnp.where(quadrant == 0, s, jnp.where(quadrant == 1, c, jnp.where(quadrant == 2, -s, -c)))
    cos = jnp.where(quadrant == 0, c, jnp.where(quadrant == 1, -s, jnp.where(quadrant == 2, -c, s)))
    return sin.astype(out_dtype), cos.astype(out_dtype)


@jax.custom_jvp
def sin(x: Array) -> Array:
    """Elementwise sine (see the module docstring for accuracy and domain)."""
    return _sincos(x)[0]


@jax.custom_jvp
def cos(x: Array) -> Array:
    """Elementwise cosine (see the module docstring for accuracy and domain)."""
    return _sincos(x)[1]


@sin.defjvp
def _sin_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    s, c = _sincos(x)
    return s, c * dx


@cos.defjvp
def _cos_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    s, c = _sincos(x)
    return c, -s * dx
