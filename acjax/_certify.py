"""Stabilisability certificates: before a controller family is searched, whether any of its
gains can make the plant's linearised loop Hurwitz at all.

The linearisation is the simulator's own vector field through ``jax.jacfwd`` at the origin
(as the LQR baseline's). For P, PI, PD and PID on the measured output, C(s) = N_c(s) / D_c(s)
with the derivative filtered as the controller is (``Kd s / (tau s + 1)``; tau = 0: a pure
derivative), and G(s) = num(s) / den(s) with den the characteristic polynomial of A (so hidden
modes stay in it), the closed loop's characteristic polynomial

    p(s) = D_c(s) den(s) + N_c(s) num(s)

is affine in the gains. A Hurwitz polynomial has every coefficient nonzero and of one sign.
So when the leading coefficient does not depend on the gains, p is never Hurwitz if a lower
coefficient is zero for every gain, or if no gains make every coefficient positive (a linear
program). For full-state feedback, a mode of A in the closed right half-plane that the input
cannot reach (the PBH test) stays there for every gain. Any other case is inconclusive: the
family is searched. The gains range over all real values, not only the search ranges, so a
certificate never rules out a design the search could find."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Coefficients (and singular values) below this fraction of the polynomial's (the
#: matrix's) largest are zero: exact zeros of the model that round-off left at 1e-17
ZERO_TOLERANCE = 1e-9
#: The linear program certifies only when the best it reaches is this far below zero
LP_MARGIN = 1e-9
#: A mode with a real part above minus this is in the closed right half-plane
MARGINAL_REAL = 1e-9


@dataclass(frozen=True)
class Certificate:
    """Why no gains of a family can make the linearised loop Hurwitz (``kind``
    ``not_stabilizable``), in one sentence."""

    kind: str
    reason: str

    def to_json(self) -> dict:
        return {"kind": self.kind, "reason": self.reason}


def _clean(poly: np.ndarray) -> np.ndarray:
    scale = float(np.max(np.abs(poly))) if poly.size else 0.0
    return np.where(np.abs(poly) <= ZERO_TOLERANCE * max(scale, 1e-300), 0.0, poly)


def output_transfer_function(a, b, output_index: int) -> tuple[np.ndarray, np.ndarray]:
    """num(s), den(s) (highest power first; den monic, the characteristic polynomial of A)
    of the linearised plant from the input to the state ``output_index``."""
    a = np.asarray(a, float)
    b = np.asarray(b, float).reshape(-1)
    n = a.shape[0]
    den = _clean(np.real(np.poly(a))) if n else np.ones(1)
    c = np.zeros(n)
    c[output_index] = 1.0
    # C adj(sI - A) B = det(sI - A + B C) - det(sI - A) (a rank-one update, exact)
    num = _clean(np.real(np.poly(a - np.outer(b, c))) - np.real(np.poly(a)))
    return np.trim_zeros(num, "f") if np.any(num) else np.zeros(1), den


def _padd(*polys: np.ndarray) -> np.ndarray:
    width = max(len(p) for p in polys)
    return sum(np.pad(p, (width - len(p), 0)) for p in polys)


def closed_loop_terms(num, den, kind: str, tau: float = 0.0) -> dict[str, np.ndarray]:
    """The coefficients of p(s) = D_c den + N_c num split by gain: ``{"": the part free of
    gains, "Kp": its coefficient polynomial, ...}`` (all of one length, highest power first)."""
    s, one = np.array([1.0, 0.0]), np.array([1.0])
    filt = np.array([tau, 1.0]) if tau > 0 else one  # tau s + 1
    has_i, has_d = kind in ("PI", "PID"), kind in ("PD", "PID")
    d_c = np.polymul(s if has_i else one, filt if has_d else one)
    terms = {"": np.polymul(d_c, den)}
    # N_c = Kp D_c + Ki D_c / s + Kd s^2 D_c / (s (tau s + 1)), each over the same D_c
    terms["Kp"] = np.polymul(d_c, num)
    if has_i:
        terms["Ki"] = np.polymul(filt if has_d else one, num)
    if has_d:
        terms["Kd"] = np.polymul(np.polymul(s if has_i else one, s), num)
    width = max(len(p) for p in terms.values())
    return {k: _clean(np.pad(p, (width - len(p), 0))) for k, p in terms.items()}


def _power(n: int) -> str:
    return f"s^{n}" if n > 1 else ("s" if n == 1 else "constant")


def _powers(indices, degree: int) -> str:
    names = [_power(degree - i) for i in indices]
    return " and ".join(names) if len(names) <= 2 else ", ".join(names[:-1]) + " and " + names[-1]


def certify_polynomial(terms: dict[str, np.ndarray], what: str) -> Certificate | None:
    """A certificate that p(K) = terms[""] + sum_g K_g terms[g] is Hurwitz for no real gains
    K, or None (inconclusive)."""
    from scipy.optimize import linprog

    const = terms[""]
    gains = [terms[g] for g in terms if g]
    lead = np.flatnonzero(np.abs(const) + sum(np.abs(g) for g in gains))
    if lead.size == 0:
        return None
    top = int(lead[0])
    if any(g[top] != 0 for g in gains) or const[top] == 0:
        return None  # the degree depends on the gains: inconclusive
    degree = len(const) - 1 - top
    sign = math.copysign(1.0, const[top])
    rows = range(top + 1, len(const))
    zero = [i for i in rows if const[i] == 0 and all(g[i] == 0 for g in gains)]
    if zero:
        return Certificate(
            "not_stabilizable",
            f"the {what} has zero {_powers(zero, len(const) - 1)} coefficients for every gain, "
            "and a Hurwitz polynomial has every coefficient of one sign and nonzero",
        )
    fixed = [i for i in rows if all(g[i] == 0 for g in gains) and sign * const[i] < 0]
    if fixed:
        i = fixed[0]
        return Certificate(
            "not_stabilizable",
            f"the {what}'s {_powers([i], len(const) - 1)} coefficient has the sign opposite to "
            f"its s^{degree} coefficient for every gain, so it is never Hurwitz",
        )
    if not gains:
        return None
    # maximise t subject to sign * p_i(K) >= t for every coefficient below the top, t <= 1
    scale = float(np.max(np.abs(np.stack([const, *gains])))) or 1.0
    a_ub = np.array([[-sign * g[i] / scale for g in gains] + [1.0] for i in rows])
    b_ub = np.array([sign * const[i] / scale for i in rows])
    bounds = [(None, None)] * len(gains) + [(None, 1.0)]
    c = np.zeros(len(gains) + 1)
    c[-1] = -1.0
    res = linprog(c, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    if res.status == 0 and -res.fun < -LP_MARGIN:
        return Certificate(
            "not_stabilizable",
            f"no gains make every coefficient of the {what} positive (a linear program over "
            "its coefficients, affine in the gains, is infeasible), so it is never Hurwitz",
        )
    return None


def certify_state_feedback(a, b) -> Certificate | None:
    """PBH: a closed-right-half-plane mode of A that B cannot reach, or None."""
    a = np.asarray(a, float)
    b = np.asarray(b, float).reshape(a.shape[0], -1)
    n = a.shape[0]
    for lam in np.linalg.eigvals(a):
        if lam.real <= -MARGINAL_REAL:
            continue
        pbh = np.hstack([a - lam * np.eye(n), b])
        sv = np.linalg.svd(pbh, compute_uv=False)
        if sv[-1] <= ZERO_TOLERANCE * max(sv[0], 1.0):
            return Certificate(
                "not_stabilizable",
                f"the linearisation's mode at s = {lam.real:.4g}{lam.imag:+.4g}j is not "
                "controllable from the input, so no state feedback moves it into the left "
                "half-plane",
            )
    return None


def certify(plant, controller) -> Certificate | None:
    """Whether no gains of ``controller`` (a Controller, or a kind name) make the linearised
    loop of ``plant`` Hurwitz: a certificate, or None where the test is inconclusive."""
    from acjax._controllers import make_controller
    from acjax._lqr import linearize

    if isinstance(controller, str):
        controller = make_controller(controller, plant)
    a, b = linearize(plant)
    if controller.kind == "FSF":
        return certify_state_feedback(a, b)
    num, den = output_transfer_function(a, b, plant.output_index)
    tau = float(getattr(controller, "derivative_filter_tau", 0.0))
    what = f"closed loop's characteristic polynomial under {controller.kind} on {plant.output_name}"
    return certify_polynomial(closed_loop_terms(num, den, controller.kind, tau), what)
