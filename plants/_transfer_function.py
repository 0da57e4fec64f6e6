"""Linear plants given as a transfer function ``G(s) = num(s) / den(s)`` (coefficients from
the highest power) with an optional input delay ``e^{-tau s}`` (a Pade approximation),
realised in a balanced observable canonical form whose output is the first state."""

from __future__ import annotations

import json
import math
from typing import final

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from plants._base import Plant

#: Order of the Pade approximation of an input delay.
DEFAULT_PADE_ORDER = 5


def _pade_coefficients(order: int) -> np.ndarray:
    """The coefficients c_k of the Pade denominator sum c_k (tau s)^k (lowest power first)."""
    return np.array([math.factorial(2 * order - i) / (math.factorial(i)
                     * math.factorial(order - i)) for i in range(order + 1)])  # fmt: skip


def pade(tau: float, order: int) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of the order-``order`` Pade approximation of ``e^{-tau s}``."""
    if tau == 0:
        return np.array([1.0]), np.array([1.0])
    k = np.arange(order + 1)
    den = _pade_coefficients(order) * tau**k
    num = den * (-1.0) ** k
    return num[::-1] / den[-1], den[::-1] / den[-1]


def balanced_form(num, den) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(alpha, beta, couplings) of ``num/den`` (strictly proper): ``x_i' = -alpha_i x_1 +
    couplings_i x_{i+1} + beta_i u`` with ``y = x_1``. The observable canonical form, scaled
    by a diagonal similarity (``scipy.linalg.matrix_balance``, the first state unscaled), so
    that a high order (a Pade delay) does not give internal states many orders of magnitude
    above the output."""
    import scipy.linalg

    A, b = observable_form(num, den)
    _, scales = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    t = scales[0] / scales[0][0]  # T = diag(t), x = T z: y = z_1 still
    alpha = -A[:, 0] / t
    couplings = t[1:] / t[:-1]
    return alpha, b / t, couplings


def observable_form(num, den) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of ``num/den`` (strictly proper) in observable canonical form: ``y = x_1``."""
    num, den = np.atleast_1d(np.asarray(num, float)), np.atleast_1d(np.asarray(den, float))
    den = np.trim_zeros(den, "f")
    num = np.trim_zeros(num, "f") if np.any(num) else np.array([0.0])
    if den.size < 2 or den[0] == 0:
        raise ValueError("the denominator must have degree >= 1")
    if num.size >= den.size:
        raise ValueError("the transfer function must be strictly proper (deg num < deg den)")
    n = den.size - 1
    a = den[1:] / den[0]
    b = np.concatenate([np.zeros(n - num.size + 1), num / den[0]])[1:]
    A = np.zeros((n, n))
    A[:, 0] = -a
    A[:-1, 1:] = np.eye(n - 1)
    return A, b


def _factors(poly: np.ndarray, what: str) -> tuple[float, int, list[float], list[tuple]]:
    """``poly`` (highest power first) as ``gain * s^m * prod(T s + 1) * prod(s^2 / wn^2 +
    2 zeta s / wn + 1)``: (gain, m, the real roots' T = -1/r, the complex pairs' (wn, zeta))."""
    poly = np.trim_zeros(np.asarray(poly, float), "f")
    roots = np.roots(poly) if poly.size > 1 else np.array([])
    scale = max(1.0, float(np.max(np.abs(roots)))) if roots.size else 1.0
    at_origin = int(np.sum(np.abs(roots) <= 1e-12 * scale))
    rest = roots[np.abs(roots) > 1e-12 * scale]
    real = sorted(-1.0 / float(r.real) for r in rest if abs(r.imag) <= 1e-9 * abs(r))
    pairs = sorted((float(abs(r)), float(-r.real / abs(r))) for r in rest
                   if r.imag > 1e-9 * abs(r))  # fmt: skip
    if len(real) + 2 * len(pairs) + at_origin != poly.size - 1:
        raise ValueError(f"cannot factor the {what} {poly.tolist()}")
    lowest = poly[poly.size - 1 - at_origin]  # the coefficient of s^m: the factors' product
    return float(lowest), at_origin, real, pairs


def _product(gain, real, pairs, at_origin: int):
    """``gain s^m prod(T s + 1) prod(s^2 / wn^2 + 2 zeta s / wn + 1)`` (jax, highest first)."""
    poly = jnp.reshape(jnp.asarray(gain, jnp.result_type(float)), (1,))
    for t in real:
        poly = jnp.convolve(poly, jnp.stack([t, jnp.ones_like(t)]))
    for wn, zeta in pairs:
        poly = jnp.convolve(poly, jnp.stack([1.0 / wn**2, 2.0 * zeta / wn, jnp.ones_like(wn)]))
    if at_origin:
        poly = jnp.concatenate([poly, jnp.zeros((at_origin,), poly.dtype)])
    return poly


def pade_jax(tau, order: int):
    """:func:`pade` with a traced delay (numerator, denominator; highest first, den[0] = 1
    after normalising by the caller)."""
    k = np.arange(order + 1)
    powers = tau ** jnp.asarray(k, jnp.result_type(float))
    den = jnp.asarray(_pade_coefficients(order)) * powers
    num = den * jnp.asarray((-1.0) ** k)
    return num[::-1], den[::-1]


@final
class TransferFunctionPlant(Plant):
    """``x_i' = -a_i x_1 + c_i x_{i+1} + b_i u``, ``y = x_1`` (:func:`balanced_form`), with
    ``a`` and ``b`` made from the plant's physical parameters, which parametric uncertainty
    scales: the gain ``K`` (G's coefficient of its lowest power over den's: its static gain
    where it has no pole at the origin), each real pole's time constant ``T1``, ``T2``, ...
    (a factor ``T s + 1``), each complex pole pair's natural frequency and damping ``wn1``,
    ``zeta1``, ... (``s^2 / wn^2 + 2 zeta s / wn + 1``), the zeros' likewise (``Tz1``,
    ``wnz1``, ``zetaz1``, ...) and the delay ``tau``. A pole or a zero at the origin stays
    there; the couplings ``c`` (the realisation's scaling) are static."""

    couplings: tuple[float, ...] = eqx.field(static=True, default=())
    #: the other states of the plant at rest with output 1 (:func:`rest_state`), per unit
    #: of its initial output; empty where no input holds the output at rest
    rest: tuple[float, ...] = eqx.field(static=True, default=())
    #: (real, complex pairs, at the origin) of the poles, then of the zeros
    structure: tuple[tuple[int, int, int], tuple[int, int, int]] = eqx.field(
        static=True, default=((0, 0, 0), (0, 0, 0)))
    pade_order: int = eqx.field(static=True, default=0)  #: 0: no delay

    def physical_tf(self, params):
        """(num, den, tau) of ``num/den e^{-tau s}`` for the physical parameters ``params``
        (jax arrays, highest power first; tau 0 where the plant has no delay)."""
        (rp, cp, op), (rz, cz, oz) = self.structure
        k = 1
        poles = [params[k + i] for i in range(rp)]
        k += rp
        pole_pairs = [(params[k + 2 * i], params[k + 2 * i + 1]) for i in range(cp)]
        k += 2 * cp
        zeros = [params[k + i] for i in range(rz)]
        k += rz
        zero_pairs = [(params[k + 2 * i], params[k + 2 * i + 1]) for i in range(cz)]
        k += 2 * cz
        den = _product(jnp.ones_like(params[0]), poles, pole_pairs, op)
        num = _product(params[0], zeros, zero_pairs, oz)
        return num, den, (params[k] if self.pade_order else jnp.zeros_like(params[0]))

    def coefficients(self, params):
        """(a, b) of the realisation for the physical parameters ``params``."""
        num, den, tau = self.physical_tf(params)
        if self.pade_order:
            p_num, p_den = pade_jax(tau, self.pade_order)
            num, den = jnp.convolve(num, p_num), jnp.convolve(den, p_den)
        n = den.shape[0] - 1
        num = jnp.concatenate([jnp.zeros((n + 1 - num.shape[0],), num.dtype), num])
        scale = jnp.asarray(np.cumprod((1.0, *self.couplings)), den.dtype)
        return den[1:] / den[0] / scale, num[1:] / den[0] / scale

    def vector_field(self, t, x, u, params):
        a, b = self.coefficients(params)
        c = jnp.asarray((*self.couplings, 0.0), x.dtype)
        shifted = jnp.concatenate([x[1:], jnp.zeros((1,), x.dtype)])
        return c * shifted - a * x[0] + b * u

    def initial_states(self, x0, output):
        """The plant at rest with its output at ``output`` (a transfer function has no other
        initial state): its internal states, the Pade delay's included, where a constant
        input holds that output; the realisation's (output, 0, ..., 0) would give a free
        response that depends on the realisation."""
        x0 = x0.at[self.output_index].set(output)
        if not any(self.rest):  # the output is the only state, or no rest exists
            return x0
        return x0 + jnp.asarray(self.rest, x0.dtype)[:, None] * output[None, :]


def rest_state(alpha, beta, couplings) -> tuple[float, ...]:
    """The states of the realisation at rest with output 1 under a constant input u:
    ``A x + b u = 0``, ``x_1 = 1``, with x_1 itself left out (zero); empty when no such rest
    exists (a zero at the origin: no constant input holds a nonzero output)."""
    n = alpha.size
    A = np.diag(np.asarray(couplings, float), 1)
    A[:, 0] = -alpha
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n], M[n, 0] = A, beta, 1.0
    rhs = np.zeros(n + 1)
    rhs[n] = 1.0
    if np.linalg.matrix_rank(M) < n + 1:
        return ()
    x = np.linalg.solve(M, rhs)[:n]
    x[0] = 0.0
    return tuple(float(v) for v in x)


def transfer_function(
    num, den, *, tau: float = 0.0, pade_order: int = DEFAULT_PADE_ORDER, name: str | None = None,
    u_max: float = 1e6, horizon: float | None = None, dt: float | None = None,
) -> TransferFunctionPlant:  # fmt: skip
    """The plant ``num/den * e^{-tau s}`` (the delay by a Pade approximation of
    ``pade_order``). Default horizon and step: 10 time constants of the slowest pole (at
    most 200 s), and 1/50 of the fastest."""
    num, den = np.atleast_1d(np.asarray(num, float)), np.atleast_1d(np.asarray(den, float))
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
        raise ValueError("num and den must be finite")
    if tau < 0 or not math.isfinite(tau):
        raise ValueError("the delay tau must be finite and >= 0")
    pnum, pden = pade(tau, pade_order)
    alpha, beta, couplings = balanced_form(np.polymul(num, pnum), np.polymul(den, pden))
    n = alpha.size
    names, values, structure = _physical(num, den, tau)
    poles = np.abs(np.roots(np.trim_zeros(den, "f")).real)
    poles = poles[poles > 1e-6]
    slowest = poles.min() if poles.size else 1.0
    fastest = max(poles.max() if poles.size else 1.0, 1.0 / tau if tau > 0 else 0.0)
    horizon = horizon or float(min(200.0, 10.0 / slowest))
    dt = dt or float(min(0.01, 1.0 / (50.0 * fastest)))
    text = f"G(s) = {json.dumps(num.tolist())}/{json.dumps(den.tolist())}"
    if tau:
        text += f" e^(-{tau:g} s) (Pade order {pade_order})"
    return TransferFunctionPlant(
        name=name or "tf:" + text.removeprefix("G(s) = ").replace(" ", ""),
        title="Transfer-function plant",
        description=f"A linear plant {text}, realised in observable canonical form.",
        state_names=tuple(f"x{i + 1}" for i in range(n)),
        state_labels=("output y", *(f"internal state x{i + 1}" for i in range(1, n))),
        input_name="u",
        param_names=names,
        nominal_params=values,
        u_max=float(u_max),
        output_index=0,
        x0=(0.0,) * n,
        fsf_signs=(1.0,) * n,
        failure_bounds=(1e6,) * n,
        # no declared ranges: the designer derives them from the plant (acjax.problem)
        controller_ranges={},
        horizon=horizon,
        dt=dt,
        couplings=tuple(couplings.tolist()),
        rest=rest_state(alpha, beta, couplings),
        structure=structure,
        pade_order=pade_order if tau else 0,
    )


def _physical(num, den, tau: float) -> tuple[tuple[str, ...], tuple[float, ...], tuple]:
    """The physical parameters of ``num/den e^{-tau s}``: names, values and the structure
    (:class:`TransferFunctionPlant`)."""
    k_num, oz, zeros, zero_pairs = _factors(num, "numerator")
    k_den, op, poles, pole_pairs = _factors(den, "denominator")
    names = ["K", *(f"T{i + 1}" for i in range(len(poles)))]
    values = [k_num / k_den, *poles]
    for i, (wn, zeta) in enumerate(pole_pairs):
        names += [f"wn{i + 1}", f"zeta{i + 1}"]
        values += [wn, zeta]
    names += [f"Tz{i + 1}" for i in range(len(zeros))]
    values += zeros
    for i, (wn, zeta) in enumerate(zero_pairs):
        names += [f"wnz{i + 1}", f"zetaz{i + 1}"]
        values += [wn, zeta]
    if tau:
        names.append("tau")
        values.append(float(tau))
    structure = ((len(poles), len(pole_pairs), op), (len(zeros), len(zero_pairs), oz))
    return tuple(names), tuple(float(v) for v in values), structure


def parse_transfer_function(spec: str) -> TransferFunctionPlant:
    """``tf:[NUM]/[DEN]`` or ``tf:[NUM]/[DEN]@TAU`` (coefficients from the highest power)."""
    num, den, delay = parse_transfer_function_text(spec)
    return transfer_function(num, den, tau=delay)


def parse_transfer_function_text(spec: str) -> tuple[list[float], list[float], float]:
    """(num, den, tau) of ``tf:[NUM]/[DEN][@TAU]``."""
    body = spec.removeprefix("tf:")
    body, _, tau = body.partition("@")
    num_text, sep, den_text = body.partition("]/[")
    if not sep:
        raise ValueError(f"transfer function {spec!r}: write tf:[b0,b1,...]/[a0,a1,...][@tau]")
    try:
        num = json.loads(num_text + "]")
        den = json.loads("[" + den_text)
        delay = float(tau) if tau else 0.0
    except ValueError:
        raise ValueError(
            f"transfer function {spec!r}: coefficients must be numbers, e.g. tf:[19.95]/[1,0.39]"
        ) from None
    return num, den, delay
