"""Certificates: before a controller family is searched, whether any of its gains can make
the plant's linearised loop Hurwitz at all (and, for a loop family, whether any can give the
gain margin a spec asks for).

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

import functools
import math
from dataclasses import dataclass
from fractions import Fraction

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
    """Why no gains of a family can meet the spec, in one sentence: none makes the
    linearised loop Hurwitz (``kind`` ``not_stabilizable``), or none gives the gain margin
    the spec asks for (``gain_margin``, :func:`certify_gain_margin`)."""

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


def closed_loop_terms(num, den, kind: str, tau: float = 0.0, *,
                      exact: bool = False) -> dict[str, np.ndarray]:  # fmt: skip
    """The coefficients of p(s) = D_c den + N_c num split by gain: ``{"": the part free of
    gains, "Kp": its coefficient polynomial, ...}`` (all of one length, highest power first).
    Round-off of a linearisation is zeroed (:data:`ZERO_TOLERANCE`) unless ``exact``: a
    plant given by its coefficients keeps every one as given."""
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
    clean = (lambda p: p) if exact else _clean
    return {k: clean(np.pad(p, (width - len(p), 0))) for k, p in terms.items()}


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
    loop of ``plant`` Hurwitz: a certificate, or None where the test is inconclusive. Made
    once per plant, controller and precision in a process (every run of a sweep asks it)."""
    import jax

    x64 = bool(jax.config.jax_enable_x64)
    try:
        hash((plant, controller))
    except TypeError:  # a controller holding arrays: not a cache key
        return _certify.__wrapped__(plant, controller, x64)
    return _certify(plant, controller, x64)


@functools.lru_cache(maxsize=256)
def _certify(plant, controller, x64: bool) -> Certificate | None:
    from acjax._controllers import make_controller
    from acjax._lqr import linearize

    del x64  # in the key only: the linearisation is in the process's precision
    if isinstance(controller, str):
        controller = make_controller(controller, plant)
    a, b = linearize(plant)
    if controller.kind == "FSF":
        return certify_state_feedback(a, b)
    num, den = output_transfer_function(a, b, plant.output_index)
    tau = float(getattr(controller, "derivative_filter_tau", 0.0))
    what = f"closed loop's characteristic polynomial under {controller.kind} on {plant.output_name}"
    return certify_polynomial(closed_loop_terms(num, den, controller.kind, tau), what)


class PositivePolynomial:
    """A polynomial in variables that are all positive (a loop family's parameters), as
    ``{exponents: coefficient}`` in exact rational arithmetic (a float is an exact rational,
    so a plant's coefficients enter as given and nothing is rounded): its sign is known
    wherever every term has the same sign."""

    __slots__ = ("terms",)

    def __init__(self, terms: dict[tuple[int, ...], Fraction]) -> None:
        out: dict[tuple[int, ...], Fraction] = {}
        for e, c in terms.items():
            e = tuple(e)
            while e and e[-1] == 0:  # one key per monomial: x^1 is (1,), not (1, 0)
                e = e[:-1]
            out[e] = out.get(e, Fraction(0)) + Fraction(c)
        self.terms = {e: c for e, c in out.items() if c != 0}

    @staticmethod
    def _lift(value) -> PositivePolynomial:
        if isinstance(value, PositivePolynomial):
            return value
        return PositivePolynomial({(): Fraction(value)})

    def __add__(self, other) -> PositivePolynomial:
        out = dict(self.terms)
        for e, c in self._lift(other).terms.items():
            out[e] = out.get(e, Fraction(0)) + c
        return PositivePolynomial(out)

    __radd__ = __add__

    def __mul__(self, other) -> PositivePolynomial:
        out: dict[tuple[int, ...], Fraction] = {}
        for left, c1 in self.terms.items():
            for right, c2 in self._lift(other).terms.items():
                width = max(len(left), len(right))
                e = tuple(a + b for a, b in zip(left + (0,) * (width - len(left)),
                                                right + (0,) * (width - len(right)),
                                                strict=True))  # fmt: skip
                out[e] = out.get(e, Fraction(0)) + c1 * c2
        return PositivePolynomial(out)

    __rmul__ = __mul__

    def sign(self) -> int | None:
        """+1 or -1 where every term has that sign (exactly), 0 where none is left, None
        where the sign depends on the variables."""
        signs = {c > 0 for c in self.terms.values()}
        if not signs:
            return 0
        return (1 if signs.pop() else -1) if len(signs) == 1 else None


def positive_variables(count: int) -> tuple[PositivePolynomial, ...]:
    """``count`` positive variables."""
    return tuple(PositivePolynomial({(0,) * i + (1,): Fraction(1)}) for i in range(count))


def _poly_product(p: list, q: list) -> list:
    """Product of two polynomials given highest power first (exact: Fractions or
    :class:`PositivePolynomial` coefficients)."""
    out: list = [Fraction(0)] * (len(p) + len(q) - 1)
    for i, a in enumerate(p):
        for j, b in enumerate(q):
            out[i + j] = out[i + j] + a * b
    return out


def _imaginary_part(num: list, den: list) -> list:
    """The coefficients, in x = w^2 from the constant up, of Im(N(jw) conj(D(jw))) / w: its
    positive roots are the frequencies w > 0 where the loop N / D is real."""
    def parts(p):  # Re and Im of p(jw), each {power of w: coefficient}
        re, im = {}, {}
        for k, c in enumerate(reversed(p)):
            (re if k % 2 == 0 else im)[k] = c * (1 if k % 4 in (0, 1) else -1)
        return re, im

    (nr, ni), (dr, di) = parts(num), parts(den)
    out: dict[int, object] = {}
    for a, b, sign in ((ni, dr, 1), (nr, di, -1)):
        for ka, ca in a.items():
            for kb, cb in b.items():
                j = (ka + kb - 1) // 2  # every power here is odd
                out[j] = out.get(j, Fraction(0)) + sign * ca * cb
    return [PositivePolynomial._lift(out.get(j, Fraction(0)))
            for j in range(max(out, default=0) + 1)]  # fmt: skip


def _most_sign_changes(signs: list[int | None]) -> int:
    """The most sign changes a sequence of signs (None: either) can have, zeros dropped."""
    unknown = [i for i, s in enumerate(signs) if s is None]
    most = 0
    for choice in range(2 ** len(unknown)):
        filled = list(signs)
        for bit, i in enumerate(unknown):
            filled[i] = 1 if choice >> bit & 1 else -1
        seq = [s for s in filled if s]
        most = max(most, sum(a != b for a, b in zip(seq, seq[1:], strict=False)))
    return most


def phase_crossover_bound(plant_num, plant_den, family) -> int | None:
    """The most frequencies w >= 0 at which a loop of ``family`` on the plant can be real,
    over every positive value of the family's parameters (so the most phase crossovers it
    can have); None where nothing bounds them."""
    form = family.positive_form()
    if form is None:
        return None
    num = np.trim_zeros(np.asarray(plant_num, float), "f")
    den = np.trim_zeros(np.asarray(plant_den, float), "f")

    def exact(p):
        return [c if isinstance(c, PositivePolynomial) else Fraction(float(c)) for c in p]

    c_num, c_den = form
    q = _imaginary_part(_poly_product(exact(num), exact(c_num)),
                        _poly_product(exact(den), exact(c_den)))  # fmt: skip
    signs = [c.sign() for c in q]
    if not any(signs):  # no coefficient is nonzero for certain: L may be real everywhere
        return None
    finite_at_zero = not family.integrating and den[-1] != 0.0
    return _most_sign_changes(signs) + int(finite_at_zero)


def certify_gain_margin(plant_num, plant_den, family, minimum: float) -> Certificate | None:
    """A certificate that no controller of the loop family ``family`` on the plant
    ``plant_num / plant_den`` has a gain margin (python-control's, the one nearest 1 on a log
    scale) of at least ``minimum`` > 1, or None (inconclusive).

    The argument, for an open-loop unstable, strictly proper plant: scale a stabilising C by
    k from 1 down to 0; the closed loop's poles move continuously back to the open loop's,
    one of them in the right half-plane, so at some k < 1 a pole lies on the imaginary axis,
    where k L(jw) = -1: a phase crossover whose gain margin is k < 1. When the loop has at
    most one phase crossover, that one is the only margin python-control can report. The
    crossovers lie among the frequencies where L(jw) is real: w = 0 (where L(0) is finite)
    and the positive roots of Im(N(jw) conj D(jw)) / w, a polynomial in w^2 whose
    coefficients are polynomials in the family's positive parameters
    (:meth:`~acjax.loops.LoopController.positive_form`); Descartes' rule of signs bounds its
    positive roots by the sign changes of those coefficients, wherever their signs are
    fixed."""
    if not minimum > 1.0:
        return None
    num = np.trim_zeros(np.asarray(plant_num, float), "f")
    den = np.trim_zeros(np.asarray(plant_den, float), "f")
    poles = np.roots(den)
    if len(num) >= len(den) or not np.any(poles.real > MARGINAL_REAL):
        return None
    crossovers = phase_crossover_bound(num, den, family)
    if crossovers is None or crossovers > 1:
        return None
    unstable = poles[np.argmax(poles.real)]
    return Certificate(
        "gain_margin",
        f"every {family.name} loop on this plant has at most one phase crossover (Descartes' "
        "rule of signs on Im L(jw), over every positive value of its parameters), and the "
        f"plant is open-loop unstable (a pole at {unstable.real:.4g}{unstable.imag:+.4g}j), "
        "so a stabilising design's only crossover is a lower gain margin below 1: python-"
        f"control's gain margin is below 1 < {minimum:.4g} for every design",
    )


def certify_loop(plant_num, plant_den, family, *, gain_margin_min: float = -math.inf
                 ) -> Certificate | None:  # fmt: skip
    """A certificate that no controller of the loop family ``family`` meets a spec on the
    plant ``plant_num / plant_den`` (continuous, without delay): no gains make the loop
    Hurwitz (a family affine in its gains), or no design has a gain margin of
    ``gain_margin_min`` (:func:`certify_gain_margin`); None where neither is proven."""
    if family.affine_kind is not None:
        what = f"closed loop's characteristic polynomial under {family.name}"
        terms = closed_loop_terms(np.asarray(plant_num, float), np.asarray(plant_den, float),
                                  family.affine_kind, exact=True)  # fmt: skip
        certificate = certify_polynomial(terms, what)
        if certificate is not None:
            return certificate
    return certify_gain_margin(plant_num, plant_den, family, gain_margin_min)
