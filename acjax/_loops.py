"""Metrics of linear loops ``L(s) = num(s) / den(s)`` under unity feedback, batched over
candidates: gain and phase margins (the crossings as polynomial roots, python-control's
method and conventions), closed-loop poles, and the unit-step response with its settling
time, overshoot and steady-state error (python-control's ``step_info`` definitions)."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jax import Array


def polyval(coeffs: Array, s: Array) -> Array:
    """``coeffs`` [..., k] (highest power first) at ``s`` [..., W] (Horner)."""
    out = jnp.zeros(jnp.broadcast_shapes(coeffs.shape[:-1] + (1,), s.shape), s.dtype)
    for i in range(coeffs.shape[-1]):
        out = out * s + coeffs[..., i : i + 1]
    return out


def _iw(p: Array) -> tuple[Array, Array]:
    """Real and imaginary parts of ``p(j w)`` as real polynomials in ``w`` (exact: the powers
    of j are +-1 or +-j)."""
    power = jnp.arange(p.shape[-1] - 1, -1, -1) % 4
    real = jnp.where(power == 0, 1.0, jnp.where(power == 2, -1.0, 0.0))
    imag = jnp.where(power == 1, 1.0, jnp.where(power == 3, -1.0, 0.0))
    return p * real, p * imag


def real_roots(p: Array) -> tuple[Array, Array]:
    """The roots of the polynomials ``p`` [P, k] as ``numpy.roots`` finds them (eigenvalues of
    the companion matrix of the polynomial stripped of leading and trailing zeros, LAPACK's
    ``geev``): roots [P, k - 1] (complex) and which of them are real. The companion of the
    stripped polynomial is the top-left block of a fixed [k - 1, k - 1] matrix whose other
    eigenvalues are -1 (the filler, never flagged real)."""
    k = p.shape[-1]
    n = k - 1
    nonzero = p != 0
    any_nonzero = jnp.any(nonzero, axis=1)
    lead = jnp.argmax(nonzero, axis=1)  # leading zeros
    trail = jnp.argmax(nonzero[:, ::-1], axis=1)  # trailing zeros: roots at 0
    degree = jnp.where(any_nonzero, n - lead - trail, 0)  # of the stripped polynomial
    idx = jnp.arange(k)[None, :] + lead[:, None]
    q = jnp.where(idx < k, jnp.take_along_axis(p, jnp.minimum(idx, k - 1), axis=1), 0.0)
    q0 = jnp.where(any_nonzero[:, None], q[:, :1], 1.0)
    col = jnp.arange(n)[None, :]
    first = jnp.where(col < degree[:, None], -q[:, 1:] / q0, 0.0)
    rows = jnp.arange(n)[:, None]
    sub = (rows == col + 1) & (rows < degree[:, None, None])  # [P, n, n]: the shift
    dummy = (rows == col) & (rows >= degree[:, None, None])
    companion = jnp.where(sub, 1.0, 0.0) + jnp.where(dummy, -1.0, 0.0)
    companion = companion.at[:, 0, :].add(jnp.where(degree[:, None] > 0, first, 0.0))
    roots = jnp.linalg.eigvals(companion)
    # the filler eigenvalues are exactly -1 and real: flagging every real -1 as not a root
    # loses only negative roots, which no caller keeps
    is_real = (jnp.imag(roots) == 0) & (jnp.real(roots) != -1.0)
    return roots, is_real


@jax.jit
def margins(num: Array, den: Array) -> dict[str, Array]:
    """Gain and phase margins of the loops ``num[p] / den[p]`` ([P, k] and [P, m], highest
    power first, zero-padded in front), as ``control.margin`` computes them: the crossings
    are the real positive roots of ``|num(jw)|^2 - |den(jw)|^2`` (|L| = 1) and of
    ``Im(num(jw) conj(den(jw)))`` (L real), found as ``numpy.roots`` finds them; the phase
    margin (degrees) at the gain crossover whose margin is smallest in magnitude, the gain
    margin at the phase crossover (a negative real L, w = 0 included) whose margin is
    closest to 1 in log, +inf where there is no such crossover, and their frequencies (NaN
    where none)."""
    num, den = jnp.asarray(num, jnp.float64), jnp.asarray(den, jnp.float64)
    width = max(num.shape[1], den.shape[1])
    pad = lambda x: jnp.pad(x, ((0, 0), (width - x.shape[1], 0)))  # noqa: E731
    num, den = pad(num), pad(den)
    nr, ni = _iw(num)
    dr, di = _iw(den)
    gain_poly = polymul(nr, nr) + polymul(ni, ni) - polymul(dr, dr) - polymul(di, di)
    phase_poly = polymul(ni, dr) - polymul(nr, di)
    take = functools.partial(jnp.take_along_axis, axis=1)

    def crossings(poly):
        roots, is_real = real_roots(poly)
        w = jnp.real(roots)
        ok = is_real & (w > 0)
        return jnp.where(ok, w, 1.0), ok

    wgc, has_gc = crossings(gain_poly)
    resp = polyval(num, 1j * wgc) / polyval(den, 1j * wgc)
    pm = jnp.remainder(jnp.angle(resp, deg=True), 360.0) - 180.0
    pm_key = jnp.where(has_gc, jnp.abs(pm), jnp.inf)
    i_gc = jnp.argmin(pm_key, axis=1)
    any_gc = jnp.any(has_gc, axis=1)
    phase_margin = jnp.where(any_gc, take(pm, i_gc[:, None])[:, 0], jnp.inf)
    w_gc = jnp.where(any_gc, take(wgc, i_gc[:, None])[:, 0], jnp.nan)

    wpc, has_pc = crossings(phase_poly)
    # L(0) is real: a negative finite DC gain is a phase crossover at w = 0
    dc_num, dc_den = num[:, -1:], den[:, -1:]
    dc_negative = (dc_den != 0) & (dc_num * dc_den < 0)
    wpc = jnp.concatenate([jnp.zeros_like(dc_num), wpc], axis=1)
    has_pc = jnp.concatenate([dc_negative, has_pc], axis=1)
    resp = polyval(num, 1j * wpc) / polyval(den, 1j * wpc)
    negative = has_pc & (jnp.real(resp) <= 0)
    gm = 1.0 / jnp.abs(resp)
    gm_key = jnp.where(negative, jnp.abs(jnp.log(gm)), jnp.inf)
    i_pc = jnp.argmin(gm_key, axis=1)
    any_pc = jnp.any(negative, axis=1)
    gain_margin = jnp.where(any_pc, take(gm, i_pc[:, None])[:, 0], jnp.inf)
    w_pc = jnp.where(any_pc, take(wpc, i_pc[:, None])[:, 0], jnp.nan)
    return {
        "gain_margin": gain_margin,
        "phase_margin": phase_margin,
        "gain_crossover": w_gc,
        "phase_crossover": w_pc,
    }


def closed_loop_poles(num: Array, den: Array) -> Array:
    """Poles of ``feedback(num / den, 1)``: the roots of ``den + num`` ([P, m], highest power
    first), batched through the companion matrix. Every loop of a call has the same order:
    ``den``'s leading coefficients are nonzero."""
    char = jnp.asarray(den, jnp.float64) + jnp.asarray(num, jnp.float64)
    if not isinstance(char, jax.core.Tracer) and bool(jnp.any(char[:, 0] == 0)):
        raise ValueError("closed_loop_poles: every loop of a call must have the same order")
    char = char / char[:, :1]
    m = char.shape[1] - 1
    companion = jnp.zeros((char.shape[0], m, m), jnp.float64)
    companion = companion.at[:, 0, :].set(-char[:, 1:])
    companion = companion.at[:, 1:, :-1].set(
        jnp.broadcast_to(jnp.eye(m - 1), (char.shape[0], m - 1, m - 1))
    )
    return jnp.linalg.eigvals(companion)


def _balancing(A: Array, sweeps: int = 30) -> Array:
    """Diagonal scales d [P, m] (``d[:, 0] = 1``) with ``D^-1 A D`` of balanced row and
    column norms (Osborne's iteration, all rows at once)."""
    m = A.shape[-1]
    off = 1.0 - jnp.eye(m)

    def sweep(_, d):
        B = jnp.abs(A) * d[:, None, :] / d[:, :, None] * off
        rows, cols = jnp.sum(B, axis=2), jnp.sum(B, axis=1)
        f = jnp.where((rows > 0) & (cols > 0), jnp.sqrt(rows / jnp.where(cols > 0, cols, 1.0)), 1.0)
        d = d * f
        return d / d[:, :1]

    return jax.lax.fori_loop(0, sweeps, sweep, jnp.ones(A.shape[:2], A.dtype))


#: The 2 % settling band of ``control.step_info``.
SETTLING_THRESHOLD = 0.02


@functools.partial(jax.jit, static_argnames=("n_steps",))
def step_metrics(num: Array, den: Array, dt: Array, *, n_steps: int) -> dict[str, Array]:
    """The unit-step response of ``feedback(num / den, 1)`` ([P, m] each, ``num[:, 0] == 0``:
    a strictly proper loop; one loop order per call) at ``t_k = k dt``, k < n_steps, exact for
    the continuous system (the step is held exactly by a zero-order hold), and its settling
    time (2 %, inf if it does not settle within the horizon), overshoot (%) and steady-state
    error ``|1 - T(0)|``, as ``control.step_info`` defines them. Meaningful for stable loops
    (see :func:`closed_loop_poles`)."""
    num, den = jnp.asarray(num, jnp.float64), jnp.asarray(den, jnp.float64)
    char = den + num
    a = char[:, 1:] / char[:, :1]
    b = num[:, 1:] / char[:, :1]
    m = a.shape[1]
    # observable canonical form (y = x_1), balanced by a diagonal similarity (Osborne) so
    # that a high order (a Pade delay) gives no entries the matrix exponential overflows on,
    # and its input column, in one augmented matrix
    A = jnp.zeros((num.shape[0], m, m), jnp.float64)
    A = A.at[:, :, 0].set(-a)
    A = A.at[:, : m - 1, 1:].add(jnp.eye(m - 1))
    scale = _balancing(A)
    A = A * scale[:, None, :] / scale[:, :, None]
    aug = jnp.zeros((num.shape[0], m + 1, m + 1), jnp.float64)
    aug = aug.at[:, :m, :m].set(A)
    aug = aug.at[:, :m, m].set(b / scale)
    phi_gamma = jax.vmap(jax.scipy.linalg.expm)(aug * dt)
    phi, gamma = phi_gamma[:, :m, :m], phi_gamma[:, :m, m]

    def step(x, _):
        return jnp.einsum("pij,pj->pi", phi, x) + gamma, x[:, 0]

    _, y = jax.lax.scan(step, jnp.zeros((num.shape[0], m), jnp.float64), None, length=n_steps)
    y = y.T  # [P, n_steps]
    final = num[:, -1] / char[:, -1]
    outside = jnp.abs(y / final[:, None] - 1.0) >= SETTLING_THRESHOLD
    last = jnp.max(jnp.where(outside, jnp.arange(n_steps), -1), axis=1)
    settled = last + 1
    settling_time = jnp.where(settled < n_steps, settled * dt, jnp.inf)
    peak = jnp.max(jnp.sign(final)[:, None] * y, axis=1)
    rise = jnp.abs(peak) - jnp.abs(final)
    overshoot = jnp.where(rise > 0, jnp.abs(100.0 * rise / final), 0.0)
    return {
        "y": y,
        "settling_time": settling_time,
        "overshoot": overshoot,
        "steady_state_error": jnp.abs(1.0 - final),
        "final_value": final,
    }


@functools.partial(jax.jit, static_argnames=("n_steps",))
def loop_metrics(num: Array, den: Array, dt: Array, *, n_steps: int) -> dict[str, Array]:
    """Everything ControlEval judges of the loops ``num / den`` in one compiled call: the
    :func:`margins`, the closed-loop pole with the largest real part (``max_pole_real``) and
    the :func:`step_metrics` (settling time and overshoot +inf where the loop is unstable)."""
    out = margins(num, den)
    out["max_pole_real"] = jnp.max(closed_loop_poles(num, den).real, axis=1)
    step = step_metrics(num, den, dt, n_steps=n_steps)
    stable = out["max_pole_real"] < 0
    out["settling_time"] = jnp.where(stable, step["settling_time"], jnp.inf)
    out["overshoot"] = jnp.where(stable, step["overshoot"], jnp.inf)
    out["steady_state_error"] = step["steady_state_error"]
    return out


#: The derivative filter's time constant, relative to Kd / Kp (``Tf = FILTER_RATIO Kd / Kp``).
FILTER_RATIO = 0.1


def pid_tf(kp: Array, ki: Array, kd: Array, tf: Array) -> tuple[Array, Array]:
    """``Kp + Ki / s + Kd s / (Tf s + 1)`` as (num, den) [P, 3] (PI: ``kd = 0``; ``tf > 0``)."""
    kp, ki, kd, tf = (jnp.asarray(v, jnp.float64) for v in (kp, ki, kd, tf))
    num = jnp.stack([kp * tf + kd, kp + ki * tf, ki], axis=-1)
    den = jnp.stack([tf, jnp.ones_like(tf), jnp.zeros_like(tf)], axis=-1)
    return num, den


def polymul(p: Array, q: Array) -> Array:
    """Products of polynomials [P, k] x [P, m] -> [P, k + m - 1] (highest power first)."""
    k, m = p.shape[-1], q.shape[-1]
    out = jnp.zeros(p.shape[:-1] + (k + m - 1,), jnp.result_type(p, q))
    for i in range(k):
        out = out.at[..., i : i + m].add(p[..., i : i + 1] * q)
    return out


def loop_tf(plant_num, plant_den, ctrl_num: Array, ctrl_den: Array) -> tuple[Array, Array]:
    """``L = C G`` for a batch of controllers [P, k] on one plant (1-D coefficients), as
    (num, den) of equal width, the numerator padded in front."""
    g_num = jnp.broadcast_to(
        jnp.asarray(plant_num, jnp.float64), (ctrl_num.shape[0], len(plant_num))
    )
    g_den = jnp.broadcast_to(
        jnp.asarray(plant_den, jnp.float64), (ctrl_den.shape[0], len(plant_den))
    )
    num, den = polymul(ctrl_num, g_num), polymul(ctrl_den, g_den)
    width = max(num.shape[-1], den.shape[-1])
    pad = lambda x: jnp.pad(x, ((0, 0), (width - x.shape[-1], 0)))  # noqa: E731
    return pad(num), pad(den)
