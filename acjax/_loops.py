"""Metrics of linear loops ``L(s) = num(s) / den(s)`` under unity feedback, batched over
candidates: gain and phase margins (the crossings as polynomial roots, python-control's
method and conventions), closed-loop poles, and the unit-step response with its settling
time, overshoot and steady-state error (python-control's ``step_info`` definitions)."""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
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
def margins(num: Array, den: Array, dt: Array | None = None) -> dict[str, Array]:
    """Gain and phase margins of the loops ``num[p] / den[p]`` ([P, k] and [P, m], highest
    power first, zero-padded in front), as ``control.margin`` computes them: the crossings
    are the real positive roots of ``|num(jw)|^2 - |den(jw)|^2`` (|L| = 1) and of
    ``Im(num(jw) conj(den(jw)))`` (L real), found as ``numpy.roots`` finds them; the phase
    margin (degrees) at the gain crossover whose margin is smallest in magnitude, the gain
    margin at the phase crossover (a negative real L, w = 0 included) whose margin is
    closest to 1 in log, +inf where there is no such crossover, and their frequencies (NaN
    where none); ``delay_margin``, the smallest over the gain crossovers of the phase margin
    there (in [0, 360) degrees) over its frequency, in seconds (+inf where none).

    With a sample time ``dt``, ``num / den`` are polynomials in z (one width) and the
    margins are on the unit circle, through the w-plane: ``z = (1 + w dt / 2) / (1 - w dt /
    2)`` maps it to the imaginary axis with the same gains and phases, at ``w = j (2 / dt)
    tan(omega dt / 2)`` (the frequencies reported as omega, rad/s), and z = -1, where L is
    real, is a phase crossover too (the w-plane's infinity)."""
    num, den = same_width(jnp.asarray(num, jnp.float64), jnp.asarray(den, jnp.float64))
    width = num.shape[1]
    if dt is not None:
        z_num, z_den = num, den
        m = _substitution_matrix(width, (dt / 2.0, 1.0), (-dt / 2.0, 1.0))
        num, den = num @ m, den @ m
        omega = lambda w: 2.0 / dt * jnp.arctan(w * dt / 2.0)  # noqa: E731
    else:
        omega = lambda w: w  # noqa: E731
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
    delays = jnp.deg2rad(jnp.remainder(pm, 360.0)) / omega(wgc)
    delay_margin = jnp.min(jnp.where(has_gc, delays, jnp.inf), axis=1)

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
    w_gc, w_pc = omega(w_gc), omega(w_pc)
    if dt is not None:  # z = -1: L real there, a phase crossover where L(-1) < 0
        nyquist = polyval(z_num, -jnp.ones((1,)))[:, 0] / polyval(z_den, -jnp.ones((1,)))[:, 0]
        gm = 1.0 / jnp.abs(nyquist)
        closer = (nyquist < 0) & jnp.isfinite(gm) & (
            jnp.abs(jnp.log(gm)) < jnp.abs(jnp.log(gain_margin)))
        gain_margin = jnp.where(closer, gm, gain_margin)
        w_pc = jnp.where(closer, jnp.pi / dt, w_pc)
    return {
        "gain_margin": gain_margin,
        "phase_margin": phase_margin,
        "gain_crossover": w_gc,
        "phase_crossover": w_pc,
        "delay_margin": delay_margin,
    }


def closed_loop_poles(num: Array, den: Array) -> Array:
    """Poles of ``feedback(num / den, 1)``: the roots of ``den + num`` ([P, m], highest power
    first), batched through the companion matrix. Every loop of a call has the same order:
    ``den``'s leading coefficients are nonzero."""
    char = jnp.asarray(den, jnp.float64) + jnp.asarray(num, jnp.float64)
    if not isinstance(char, jax.core.Tracer) and bool(np.any(np.asarray(char)[:, 0] == 0)):
        raise ValueError("closed_loop_poles: every loop of a call must have the same order")
    return _companion_roots(char)


@jax.jit
def _companion_roots(char: Array) -> Array:
    """The roots of the polynomials ``char`` [P, m + 1] (leading coefficients nonzero): the
    eigenvalues of their companion matrices, one program (called eagerly, each of its few
    operations would compile one of its own)."""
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
    """The unit-step response of ``feedback(num / den, 1)`` ([P, m] each, a proper loop; one
    loop order per call) at ``t_k = k dt``, k < n_steps, exact for
    the continuous system (the step is held exactly by a zero-order hold), and its settling
    time (2 %, inf if it does not settle within the horizon), overshoot (%) and steady-state
    error ``|1 - T(0)|``, as ``control.step_info`` defines them. Meaningful for stable loops
    (see :func:`closed_loop_poles`)."""
    num, den = jnp.asarray(num, jnp.float64), jnp.asarray(den, jnp.float64)
    char = den + num
    A, b, d = observable_ss(num, char)  # y = x_1 + d u: d != 0 for a biproper loop
    phi, gamma = zero_order_hold(A, b, dt)
    y = held_step_response(phi, gamma, d, n_steps)
    final = num[:, -1] / char[:, -1]
    return {"y": y, **response_metrics(y, final, dt), "steady_state_error": jnp.abs(1.0 - final),
            "final_value": final}


def response_metrics(y: Array, final: Array, dt: Array) -> dict[str, Array]:
    """Settling time (2 %, inf if ``y`` [P, n] has not settled by its last sample) and
    overshoot (%) of step responses sampled every ``dt`` towards ``final`` [P], as
    ``control.step_info`` defines them."""
    n_steps = y.shape[1]
    outside = jnp.abs(y / final[:, None] - 1.0) >= SETTLING_THRESHOLD
    last = jnp.max(jnp.where(outside, jnp.arange(n_steps), -1), axis=1)
    settled = last + 1
    peak = jnp.max(jnp.sign(final)[:, None] * y, axis=1)
    rise = jnp.abs(peak) - jnp.abs(final)
    return {
        "settling_time": jnp.where(settled < n_steps, settled * dt, jnp.inf),
        "overshoot": jnp.where(rise > 0, jnp.abs(100.0 * rise / final), 0.0),
    }


def held_step_response(phi: Array, gamma: Array, d: Array, n_steps: int) -> Array:
    """y [P, n_steps] of ``x_{k+1} = phi x_k + gamma``, ``y_k = x_1 + d``, from x_0 = 0
    (``phi`` [P, m, m], ``gamma`` [P, m], ``d`` [P]): a unit step through a sampled system.

    Computed in blocks of B = 2^i ~ sqrt(n_steps) samples, ``y_{cB + j} = e_1' phi^j x_{cB}
    + y^0_j``: a scan of B steps makes the first rows of the powers phi^j and the response
    from rest ``x^0_j``, i squarings phi^B, and a scan of n_steps / B steps the block starts
    ``x_{cB} = phi^B x_{(c-1)B} + x^0_B``. The same sums as a step a sample, to rounding, in
    about 2 sqrt(n_steps) sequential steps instead of n_steps: a step of a loop costs XLA's
    CPU runtime a few microseconds whatever its size."""
    squarings = max(0, round(math.log2(max(n_steps, 1)) / 2))
    block = 1 << squarings
    zeros = jnp.zeros(gamma.shape, jnp.float64)

    def within(carry, _):  # e_1' phi^j and x^0_j
        row, x = carry
        return ((jnp.einsum("pj,pjk->pk", row, phi), jnp.einsum("pij,pj->pi", phi, x) + gamma),
                (row, x[:, 0]))  # fmt: skip

    first = zeros.at[:, 0].set(1.0)
    (_, x_block), (rows, rest) = jax.lax.scan(within, (first, zeros), None, length=block)
    phi_block = phi
    for _ in range(squarings):
        phi_block = jnp.einsum("pij,pjk->pik", phi_block, phi_block)

    def across(x, _):
        return jnp.einsum("pij,pj->pi", phi_block, x) + x_block, x

    _, starts = jax.lax.scan(across, zeros, None, length=-(-n_steps // block))
    y = jnp.einsum("jpm,cpm->pcj", rows, starts) + rest.T[:, None, :] + d[:, None, None]
    return y.reshape(y.shape[0], -1)[:, :n_steps]


def observable_ss(num: Array, den: Array) -> tuple[Array, Array, Array]:
    """(A [P, m, m], b [P, m], d [P]) of the proper ``num / den`` ([P, m + 1] each, den's
    leading coefficient nonzero) in observable canonical form: ``x' = A x + b u`` (or
    ``x_{k+1}`` for a polynomial in z), ``y = x_1 + d u``."""
    num, den = jnp.asarray(num, jnp.float64), jnp.asarray(den, jnp.float64)
    d = num[:, 0] / den[:, 0]
    rest = num - d[:, None] * den  # strictly proper remainder
    a = den[:, 1:] / den[:, :1]
    m = a.shape[1]
    A = jnp.zeros((num.shape[0], m, m), jnp.float64)
    A = A.at[:, :, 0].set(-a)
    A = A.at[:, : m - 1, 1:].add(jnp.eye(m - 1))
    return A, rest[:, 1:] / den[:, :1], d


#: :func:`expm` scales its matrix to a 1-norm of at most this, ...
EXPM_NORM = 0.5
#: ... sums this many Taylor terms (the remainder below 1e-19 relative there) ...
EXPM_TERMS = 18
#: ... and squares back at most this many times (a 1-norm up to 2^60)
EXPM_MAX_SQUARINGS = 60


def expm(a: Array) -> Array:
    """The matrix exponentials of ``a`` [P, m, m], by scaling and squaring a Taylor sum:
    matrix products only. ``jax.scipy.linalg.expm`` solves with LAPACK's LU, whose batched
    kernel shares XLA's CPU thread pool: two of them scheduled side by side in one compiled
    program (a loop's modes) can wait on each other forever."""
    norm = jnp.max(jnp.sum(jnp.abs(a), axis=-2), axis=-1)
    squarings = jnp.clip(jnp.ceil(jnp.log2(jnp.maximum(norm, 1e-300) / EXPM_NORM)), 0,
                         EXPM_MAX_SQUARINGS)  # fmt: skip
    squarings = jnp.where(jnp.isfinite(squarings), squarings, EXPM_MAX_SQUARINGS)
    x = a / (2.0 ** squarings)[:, None, None]
    eye = jnp.broadcast_to(jnp.eye(a.shape[-1], dtype=a.dtype), a.shape)

    def horner(i, out):  # I + x/1 (I + x/2 (I + ...)): a loop, not unrolled, compiles faster
        return eye + x @ out / (EXPM_TERMS - i)

    out = jax.lax.fori_loop(0, EXPM_TERMS, horner, eye)

    # as many squarings as the batch's largest matrix needs (each is a batched product); a
    # fixed trip count keeps the loop differentiable
    most = jnp.max(squarings, initial=0.0)

    def square(i, e):
        return jax.lax.cond(i < most, lambda e: jnp.where((i < squarings)[:, None, None],
                                                          e @ e, e), lambda e: e, e)  # fmt: skip

    return jax.lax.fori_loop(0, EXPM_MAX_SQUARINGS, square, out)


def zero_order_hold(A: Array, b: Array, dt: Array) -> tuple[Array, Array]:
    """(Phi, Gamma) of ``x' = A x + b u`` with ``u`` held over each step ``dt``, exact (the
    matrix exponential of the augmented matrix, on a balanced realisation whose first state
    is unscaled, so that a high order gives no entries it overflows on)."""
    m = A.shape[-1]
    scale = _balancing(A)
    A = A * scale[:, None, :] / scale[:, :, None]
    aug = jnp.zeros((A.shape[0], m + 1, m + 1), jnp.float64)
    aug = aug.at[:, :m, :m].set(A)
    aug = aug.at[:, :m, m].set(b / scale)
    phi_gamma = expm(aug * dt)
    return phi_gamma[:, :m, :m], phi_gamma[:, :m, m]


def integrator_ss(num: Array, den: Array, gain: Array, pole: float) -> tuple:
    """(A, b, c, d) of ``C0(x) + gain / (x - pole)`` (C0 = ``num / den`` [P, m + 1],
    proper; x is s with pole 0, z with pole 1) with the integrator as its last state:
    ``x' = A x + b e`` (or ``x_{k+1}``), ``u = c . x + d e``; the integrator's input is
    ``gain e``, its output the integral itself."""
    batch = num.shape[0]
    if num.shape[-1] == 1:  # C0 a gain: the integrator is the only state
        return (jnp.full((batch, 1, 1), pole), gain[:, None], jnp.ones((batch, 1)),
                num[:, 0] / den[:, 0])  # fmt: skip
    a, b, d = observable_ss(num, den)
    m = a.shape[-1]
    big = jnp.zeros((batch, m + 1, m + 1), jnp.float64).at[:, :m, :m].set(a)
    row = jnp.zeros((batch, m + 1), jnp.float64).at[:, 0].set(1.0).at[:, m].set(1.0)
    return (big.at[:, m, m].set(pole), jnp.concatenate([b, gain[:, None]], axis=1), row, d)


def output_ss(num: Array, den: Array) -> tuple:
    """(A, b, c, d) of :func:`observable_ss` with its output row: ``u = c . x + d e``."""
    a, b, d = observable_ss(num, den)
    return a, b, jnp.zeros(b.shape, jnp.float64).at[:, 0].set(1.0), d


def _winding(law: str, demand: Array, u_limit: Array, push: Array) -> Array:
    """Where the clamp stops the integral: the command beyond the limit and the
    integrator's input ``push`` driving it further."""
    if law != "clamp":
        return jnp.zeros(demand.shape, bool)
    return ((demand > u_limit) & (push > 0)) | ((demand < -u_limit) & (push < 0))


def clipped_loop_response(plant: tuple, controller: tuple, u_limit: Array, n_steps: int, *,
                          anti_windup: str = "none", tracking: Array = 0.0):  # fmt: skip
    """The unit-step response of a sampled loop with the command clipped to ``+-u_limit``
    ([P] or a scalar; inf: no limit): the plant ``x_{k+1} = Phi x_k + Gamma u_k``,
    ``y_k = x_1 + d u_k`` and the controller ``z_{k+1} = F z_k + g e_k``, ``u_k = clip(c .
    z_k + h e_k)``, ``e_k = 1 - y_k`` (``plant = (Phi, Gamma, d)``, ``controller = (F, g, c,
    h)``, batched over P). A plant with a direct term closes an algebraic loop: its exact
    solution is the unclipped solution clipped. With an ``anti_windup`` law the controller's
    last state is its integrator (:func:`integrator_ss`): ``clamp`` holds it while the command
    is beyond the limit and ``g_last e_k`` drives it further; ``back-calculation`` adds
    ``tracking (u_k - v_k)`` to it, v_k the command before the clip. Returns y [P, n_steps]
    and the command before the clip [P, n_steps]."""
    phi, gamma, d = plant
    f, g, c, h = controller
    lift = 1.0 + h * d  # nonzero for a well-posed loop

    def step(carry, _):
        x, z = carry
        demand = (jnp.sum(c * z, axis=1) + h * (1.0 - x[:, 0])) / lift
        u = jnp.clip(demand, -u_limit, u_limit)
        y = x[:, 0] + d * u
        e = 1.0 - y
        x = jnp.einsum("pij,pj->pi", phi, x) + gamma * u[:, None]
        last = jnp.where(_winding(anti_windup, demand, u_limit, g[:, -1] * e), z[:, -1],
                         jnp.einsum("pj,pj->p", f[:, -1], z) + g[:, -1] * e)  # fmt: skip
        if anti_windup == "back-calculation":
            last = last + tracking * (u - demand)
        z = (jnp.einsum("pij,pj->pi", f, z) + g * e[:, None]).at[:, -1].set(last)
        return (x, z), (y, demand)

    start = (jnp.zeros(phi.shape[:2], jnp.float64), jnp.zeros(f.shape[:2], jnp.float64))
    _, (y, demand) = jax.lax.scan(step, start, None, length=n_steps)
    return y.T, demand.T


def clipped_continuous_response(plant: tuple, controller: tuple, u_limit: Array, dt: Array,
                                n_steps: int, *, anti_windup: str = "none",
                                tracking: Array = 0.0):  # fmt: skip
    """The unit-step response at ``t_k = k dt`` of the continuous loop whose command is
    clipped to ``+-u_limit`` ([P] or a scalar; inf: none): the plant ``(A, b, d)`` of
    :func:`observable_ss` (``y = x_1 + d u``) and the controller ``(A, b, c, d)``
    (``u = c . x + d e``), batched over P. Between two samples the loop is linear in each of
    its modes (unclipped, clipped at +u_limit, at -u_limit; with ``anti_windup`` acting on
    the controller's last state, its integrator: ``clamp`` holds it while the command is
    beyond the limit and its input drives it further, two modes more; ``back-calculation``
    adds ``tracking (u - v)`` to its rate, v the command before the clip), each step exact
    for the mode the loop is in at its start (the matrix exponential of the whole loop's
    affine dynamics): exact while the mode holds, and late by less than ``dt`` where it
    switches. Returns y and the command before the clip, [P, n_steps] each."""
    ap, bp, dp = plant
    ac, bc, cc, dc = controller
    batch, n, m = ap.shape[0], ap.shape[-1], ac.shape[-1]
    size = n + m + 1  # the plant's states, the controller's, and the constant reference
    lift = 1.0 + dc * dp
    e_p = jnp.zeros(n).at[0].set(1.0)
    limit = jnp.broadcast_to(jnp.where(jnp.isfinite(u_limit), u_limit, 0.0), (batch,))
    tracking = jnp.broadcast_to(jnp.asarray(tracking, jnp.float64), (batch,))

    def affine(u_row, u_const):
        """The loop's matrix [P, size, size] when u = u_row . (xp, xc) + u_const."""
        y_row = jnp.concatenate([jnp.broadcast_to(e_p, (batch, n)), jnp.zeros((batch, m))],
                                axis=1) + dp[:, None] * u_row  # fmt: skip
        y_const = dp * u_const
        top = jnp.concatenate([ap, jnp.zeros((batch, n, m))], axis=2)
        top = top + bp[:, :, None] * u_row[:, None, :]
        bottom = jnp.concatenate([jnp.zeros((batch, m, n)), ac], axis=2)
        bottom = bottom - bc[:, :, None] * y_row[:, None, :]
        column = jnp.concatenate([bp * u_const[:, None], bc * (1.0 - y_const)[:, None]], axis=1)
        out = jnp.zeros((batch, size, size), jnp.float64)
        out = out.at[:, : n + m, : n + m].set(jnp.concatenate([top, bottom], axis=1))
        return out.at[:, : n + m, -1].set(column)

    free_row = jnp.concatenate([-(dc / lift)[:, None] * e_p, cc / lift[:, None]], axis=1)
    free_const = dc / lift
    clipped = jnp.zeros((batch, n + m))
    modes = [affine(free_row, free_const), affine(clipped, limit), affine(clipped, -limit)]
    last = n + m - 1  # the integrator's row
    if anti_windup == "back-calculation":  # its rate gains tracking (u - v) while clipped
        for i, bound in ((1, limit), (2, -limit)):
            modes[i] = modes[i].at[:, last, :-1].add(-tracking[:, None] * free_row)
            modes[i] = modes[i].at[:, last, -1].add(tracking * (bound - free_const))
    if anti_windup == "clamp":  # held at +limit and at -limit
        modes += [modes[1].at[:, last, :].set(0.0), modes[2].at[:, last, :].set(0.0)]
    scale = _balancing(modes[0][:, :-1, :-1])  # one similarity for every mode
    scale = jnp.concatenate([scale, jnp.ones((batch, 1))], axis=1)
    phis = jnp.stack([expm(mode * scale[:, None, :] / scale[:, :, None] * dt)
                      for mode in modes])  # fmt: skip

    def step(z, _):
        x = z * scale  # the states in the realisation's own coordinates
        demand = (jnp.sum(cc * x[:, n:-1], axis=1) + dc * (1.0 - x[:, 0])) / lift
        u = jnp.clip(demand, -u_limit, u_limit)
        y = x[:, 0] + dp * u
        mode = jnp.where(demand > u_limit, 1, jnp.where(demand < -u_limit, 2, 0))
        held = _winding(anti_windup, demand, u_limit, bc[:, -1] * (1.0 - y))
        mode = jnp.where(held, mode + 2, mode)
        phi = jnp.take_along_axis(phis, mode[None, :, None, None], axis=0)[0]
        return jnp.einsum("pij,pj->pi", phi, z), (y, demand)

    start = jnp.zeros((batch, size), jnp.float64).at[:, -1].set(1.0)
    _, (y, demand) = jax.lax.scan(step, start, None, length=n_steps)
    return y.T, demand.T


def _substitution_matrix(width: int, a: tuple, b: tuple) -> Array:
    """M [width, width] with ``p @ M`` the coefficients of ``sum_i p_i (a0 x + a1)^(n - i)
    (b0 x + b1)^i`` (n = width - 1, highest power first): a polynomial of degree n under the
    Moebius map ``(a0 x + a1) / (b0 x + b1)``, times ``(b0 x + b1)^n``."""
    a, b = (jnp.asarray(jnp.stack(f), jnp.float64) for f in (a, b))
    rows = []
    for i in range(width):
        poly = jnp.ones(1, jnp.float64)
        for factor in [a] * (width - 1 - i) + [b] * i:
            poly = polymul(poly, factor)
        rows.append(poly)
    return jnp.stack(rows)


def tustin_tf(num: Array, den: Array, dt: float) -> tuple[Array, Array]:
    """C(z) of the batch C(s) = num / den ([P, k] each, one width) by the bilinear transform
    ``s = (2 / dt) (z - 1) / (z + 1)`` (``scipy.signal.cont2discrete``'s ``bilinear``), as
    (num, den) in powers of z, den's leading coefficient 1."""
    m = _substitution_matrix(num.shape[-1], (2.0 / dt, -2.0 / dt), (1.0, 1.0))
    num_z, den_z = num @ m, den @ m
    return num_z / den_z[:, :1], den_z / den_z[:, :1]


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


#: A loop meant to settle within a horizon H crosses over near this many radians per second
#: over H (about a 2 % settling time for good damping): the default search ranges aim there,
#: and the robustness metrics' frequencies are swept around it
CROSSOVER_TIMES_SETTLING = 4.0
#: The frequency grid of a loop's robustness metrics: log-spaced from this many decades below
#: the crossover the search aims at to this many above (a sampled loop's stops at pi / dt) ...
FREQUENCY_DECADES = (4.0, 5.0)
FREQUENCY_POINTS = 512
#: ... each peak refined on this many points between its neighbours, this many times, and a
#: bandwidth by this many bisections
REFINE_POINTS, REFINE_ROUNDS, BISECTIONS = 33, 3, 50
#: python-control's bandwidth: the first frequency where |T| is this far below |T(0)|
BANDWIDTH_DROP_DB = -3.0


def frequency_grid(crossover: float, dt: float | None = None) -> np.ndarray:
    """The robustness metrics' frequencies (rad/s) around ``crossover``: see
    :data:`FREQUENCY_DECADES`."""
    low, high = FREQUENCY_DECADES
    w = np.logspace(np.log10(crossover) - low, np.log10(crossover) + high, FREQUENCY_POINTS)
    if dt is not None:
        w = np.append(w[w < np.pi / dt], np.pi / dt)
    return w


@jax.jit
def frequency_metrics(c_num: Array, c_den: Array, g_num: Array, g_den: Array, w: Array,
                      dt: Array | None = None) -> dict[str, Array]:  # fmt: skip
    """The loops' frequency-domain robustness metrics, C = ``c_num / c_den`` on the plant
    G = ``g_num / g_den`` ([P, *] each, in powers of s, or of z where the sample time ``dt``
    is given), on the grid ``w`` [W] (:func:`frequency_grid`) with each peak refined:
    ``sensitivity_peak`` max |S| (S = 1 / (1 + C G)), ``complementary_peak`` max |T|,
    ``disk_margin`` the balanced disk margin 1 / max |S - 1/2| (``control.disk_margins``,
    skew 0), ``noise_gain`` max |C S| (its limit at infinite frequency included) and
    ``bandwidth`` the first frequency where |T| is ``BANDWIDTH_DROP_DB`` below |T(0)|
    (``control.bandwidth``: inf where it never drops, NaN where T(0) is infinite)."""
    c_num, c_den, g_num, g_den = (jnp.asarray(x, jnp.float64) for x in (c_num, c_den, g_num, g_den))
    n = c_num.shape[0]

    def responses(points):
        x = 1j * points if dt is None else jnp.exp(1j * points * dt)
        c = polyval(c_num, x) / polyval(c_den, x)
        loop = c * polyval(g_num, x) / polyval(g_den, x)
        s = 1.0 / (1.0 + loop)
        return s, loop * s, c * s

    grid = jnp.broadcast_to(jnp.asarray(w, jnp.float64), (n, w.shape[0]))
    last = w.shape[0] - 1

    def peak(magnitude):
        values = magnitude(grid)
        best = jnp.max(values, axis=1)
        i = jnp.argmax(values, axis=1)
        lo, hi = w[jnp.maximum(i - 1, 0)], w[jnp.minimum(i + 1, last)]

        def refine(_, state):  # a loop, not unrolled: fewer operations to compile
            best, lo, hi = state
            local = jnp.exp(jnp.linspace(jnp.log(lo), jnp.log(hi), REFINE_POINTS, axis=1))
            values = magnitude(local)
            best = jnp.maximum(best, jnp.max(values, axis=1))
            j = jnp.argmax(values, axis=1)[:, None]
            lo = jnp.take_along_axis(local, jnp.maximum(j - 1, 0), axis=1)[:, 0]
            hi = jnp.take_along_axis(local, jnp.minimum(j + 1, REFINE_POINTS - 1), axis=1)[:, 0]
            return best, lo, hi

        return jax.lax.fori_loop(0, REFINE_ROUNDS, refine, (best, lo, hi))[0]

    out = {
        "sensitivity_peak": peak(lambda p: jnp.abs(responses(p)[0])),
        "complementary_peak": peak(lambda p: jnp.abs(responses(p)[1])),
        "disk_margin": 1.0 / peak(lambda p: jnp.abs(responses(p)[0] - 0.5)),
        "noise_gain": peak(lambda p: jnp.abs(responses(p)[2])),
    }
    if dt is None:  # C S = C / (1 + C G) at infinite frequency
        cs_num, cs_den = polymul(c_num, g_den), polymul(c_den, g_den)
        cs_den = polyadd(cs_den, polymul(c_num, g_num))
        out["noise_gain"] = jnp.maximum(out["noise_gain"], jnp.abs(at_infinity(cs_num, cs_den)))
    # |T(0)| from the coefficients (T(0) = 1 where the loop has an integrator)
    loop_num, loop_den = polymul(c_num, g_num), polymul(c_den, g_den)
    if dt is None:
        at_zero_num, at_zero_den = loop_num[:, -1], loop_den[:, -1]
    else:
        at_zero_num, at_zero_den = jnp.sum(loop_num, axis=1), jnp.sum(loop_den, axis=1)
    t0 = jnp.abs(at_zero_num / (at_zero_den + at_zero_num))
    threshold = t0 * 10.0 ** (BANDWIDTH_DROP_DB / 20.0)
    below = jnp.abs(responses(grid)[1]) < threshold[:, None]
    first = jnp.argmax(below, axis=1)
    lo = jnp.where(first > 0, w[jnp.maximum(first - 1, 0)], w[0] * 1e-6)
    hi = w[first]

    def bisect(_, bounds):
        lo, hi = bounds
        mid = jnp.sqrt(lo * hi)
        under = jnp.abs(responses(mid[:, None])[1][:, 0]) < threshold
        return jnp.where(under, lo, mid), jnp.where(under, mid, hi)

    _, hi = jax.lax.fori_loop(0, BISECTIONS, bisect, (lo, hi))
    out["bandwidth"] = jnp.where(jnp.isfinite(t0), jnp.where(jnp.any(below, axis=1), hi, jnp.inf),
                                 jnp.nan)  # fmt: skip
    return out


def step_response(num: Array, den: Array, dt: Array, n_steps: int,
                  sampled: bool = False) -> Array:  # fmt: skip
    """The unit-step response y [P, n_steps] of ``num / den`` ([P, *], proper) at ``t_k = k
    dt``: exact for a transfer function in s (the step held by a zero-order hold), or the
    sampled system's own for one in z (``sampled``)."""
    num, den = same_width(jnp.asarray(num, jnp.float64), jnp.asarray(den, jnp.float64))
    a, b, d = observable_ss(num, den)
    if not sampled:
        a, b = zero_order_hold(a, b, dt)
    return held_step_response(a, b, d, n_steps)


def load_iae(c_num: Array, c_den: Array, g_num: Array, g_den: Array, dt: Array, n_steps: int,
             sampled: bool = False) -> Array:  # fmt: skip
    """The integral of |y| (trapezoidal, over ``n_steps`` samples ``dt`` apart) after a unit
    step load disturbance at the plant input: the step response of G S = G / (1 + C G)."""
    num = polymul(g_num, c_den)
    den = polymul(g_den, c_den)
    loop = polymul(g_num, c_num)
    y = jnp.abs(step_response(num, polyadd(den, loop), dt, n_steps, sampled))
    return dt * (jnp.sum(y, axis=1) - 0.5 * (y[:, 0] + y[:, -1]))


#: The derivative filter's time constant, relative to Kd / Kp (``Tf = FILTER_RATIO Kd / Kp``).
FILTER_RATIO = 0.1


def pid_tf(kp: Array, ki: Array, kd: Array, tf: Array) -> tuple[Array, Array]:
    """``Kp + Ki / s + Kd s / (Tf s + 1)`` as (num, den) [P, 3] (PI: ``kd = 0``; ``tf > 0``)."""
    kp, ki, kd, tf = (jnp.asarray(v, jnp.float64) for v in (kp, ki, kd, tf))
    num = jnp.stack([kp * tf + kd, kp + ki * tf, ki], axis=-1)
    den = jnp.stack([tf, jnp.ones_like(tf), jnp.zeros_like(tf)], axis=-1)
    return num, den


def at_infinity(num: Array, den: Array) -> Array:
    """``num(s) / den(s)`` [P] as s goes to infinity (either zero-padded in front): the ratio
    of the coefficients of den's highest power, 0 where num's degree is lower, inf where it
    is higher."""
    num, den = same_width(num, den)
    lead = jnp.argmax(den != 0, axis=1)[:, None]
    higher = jnp.any((num != 0) & (jnp.arange(num.shape[-1])[None, :] < lead), axis=1)
    at = functools.partial(jnp.take_along_axis, indices=lead, axis=1)
    return jnp.where(higher, jnp.inf, at(num)[:, 0] / at(den)[:, 0])


def same_width(*polys: Array) -> tuple[Array, ...]:
    """Polynomials [P, *] (highest power first) padded in front with zeros to one width."""
    width = max(p.shape[-1] for p in polys)
    return tuple(jnp.pad(p, ((0, 0), (width - p.shape[-1], 0))) for p in polys)


def polyadd(p: Array, q: Array) -> Array:
    """Sums of polynomials [P, k] + [P, m] -> [P, max(k, m)] (highest power first)."""
    p, q = same_width(p, q)
    return p + q


def polymul(p: Array, q: Array) -> Array:
    """Products of polynomials [P, k] x [P, m] -> [P, k + m - 1] (highest power first)."""
    k, m = p.shape[-1], q.shape[-1]
    # row i of the outer product p_i q shifted right by i (a flat reshape with k zeros after
    # each row), then the rows summed: as many operations whatever k, and no product with a
    # placement zero (inf * 0 would make every coefficient NaN)
    outer = p[..., :, None] * q[..., None, :]
    rows = jnp.pad(outer, [(0, 0)] * (outer.ndim - 1) + [(0, k)])
    flat = rows.reshape(rows.shape[:-2] + (k * (m + k),))[..., : k * (k + m - 1)]
    return flat.reshape(flat.shape[:-1] + (k, k + m - 1)).sum(axis=-2)


def loop_tf(plant_num, plant_den, ctrl_num: Array, ctrl_den: Array) -> tuple[Array, Array]:
    """``L = C G`` for a batch of controllers [P, k] on one plant (1-D coefficients), as
    (num, den) of equal width, the numerator padded in front."""
    g_num = jnp.broadcast_to(
        jnp.asarray(plant_num, jnp.float64), (ctrl_num.shape[0], len(plant_num))
    )
    g_den = jnp.broadcast_to(
        jnp.asarray(plant_den, jnp.float64), (ctrl_den.shape[0], len(plant_den))
    )
    return same_width(polymul(ctrl_num, g_num), polymul(ctrl_den, g_den))
