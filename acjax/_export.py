"""A designed controller handed over: C(s) of an output family (P, PI, PD, PID on the error
e = target - y, u = C(s) e), the gain vector of state feedback (u = -K x), and C(s)'s Tustin
discretisation as difference-equation coefficients."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from acjax._errors import ConfigError

#: The families whose design is a transfer function C(s) (FSF's is a gain vector)
OUTPUT_FAMILIES = ("P", "PI", "PD", "PID")


def controller_tf(
    family: str, params: Mapping[str, float], derivative_filter_tau: float = 0.0
) -> tuple[list[float], list[float]]:
    """(num, den) of C(s) = Kp + Ki / s + Kd s / (tau s + 1), highest power first, for the
    gains ``family`` has (a pure derivative, as the simulator's, where ``tau`` is 0)."""
    family = family.upper()
    if family not in OUTPUT_FAMILIES:
        raise ConfigError(f"{family} has no transfer function; families with one: "
                          f"{', '.join(OUTPUT_FAMILIES)}")  # fmt: skip
    kp, ki, kd = (float(params.get(n, 0.0)) for n in ("Kp", "Ki", "Kd"))
    s, one, tau = np.array([1.0, 0.0]), np.array([1.0]), float(derivative_filter_tau)
    filt = np.array([tau, 1.0]) if tau > 0 and "D" in family[1:] else one
    den = np.polymul(s if "I" in family[1:] else one, filt)
    num = kp * den
    if "I" in family[1:]:
        num = np.polyadd(num, ki * filt)
    if "D" in family[1:]:
        num = np.polyadd(num, kd * np.polymul(s, s if "I" in family[1:] else one))
    return np.trim_zeros(num, "f").tolist() or [0.0], den.tolist()


def controller_design(family: str, params: Mapping[str, float], plant,
                      derivative_filter_tau: float = 0.0, *, dt: float | None = None,
                      anti_windup: str = "none", compute_delay: bool = False) -> dict:
    """The design as the next tool takes it: ``{"family", "params", "num", "den"}`` (C(s)),
    or for FSF ``{"family", "params", "K", "states"}`` (u = -K x, K in the order of the
    plant's states, its sign convention applied: K_i = s_i K_i of the params). With ``dt``,
    the law the simulator ran at that step: ``law`` (:func:`discrete_law`), and C(s) the
    proper approximation of it (a derivative filtered with ``tau = max(tau, dt)``)."""
    family = family.upper()
    law = None if dt is None else discrete_law(family, params, plant, dt=dt,
                                               derivative_filter_tau=derivative_filter_tau,
                                               anti_windup=anti_windup,
                                               compute_delay=compute_delay)  # fmt: skip
    if family == "FSF":
        design = {"family": family, "params": dict(params), "K": _fsf_gains(params, plant),
                  "states": list(plant.state_names)}  # fmt: skip
    else:
        tau = derivative_filter_tau if law is None else max(derivative_filter_tau, dt)
        num, den = controller_tf(family, params, tau if "D" in family[1:] else 0.0)
        design = {"family": family, "params": dict(params), "num": num, "den": den}
    return design if law is None else {**design, "law": law}


def _check_dt(dt: float) -> None:
    if not (math.isfinite(dt) and dt > 0):
        raise ConfigError(f"the sample time dt must be a positive number of seconds, got {dt}")


def _fsf_gains(params: Mapping[str, float], plant) -> list[float]:
    """K of u = -K x in the plant's state order, its sign convention applied."""
    return [sign * float(params[f"K{i + 1}"]) for i, sign in enumerate(plant.fsf_signs)]


def tustin(num: Sequence[float], den: Sequence[float], dt: float) -> tuple[list, list]:
    """(b, a) of C(z) from C(s) by the bilinear transform s = (2 / dt) (z - 1) / (z + 1), in
    powers of z^-1 with a[0] = 1 (an improper C(s), a pure derivative, gives a C(z) whose
    pole sits at z = -1)."""
    _check_dt(dt)
    num = np.trim_zeros(np.asarray(num, float), "f")
    den = np.trim_zeros(np.asarray(den, float), "f")
    if den.size == 0:
        raise ConfigError("the controller's denominator is zero")
    n = max(num.size, den.size) - 1
    c = 2.0 / dt

    def mapped(poly: np.ndarray) -> np.ndarray:
        out = np.zeros(n + 1)
        degree = poly.size - 1
        for i, coeff in enumerate(poly):  # coeff of s^(degree - i)
            k = degree - i
            term = np.polymul(np.poly(np.ones(k)) if k else [1.0],
                              np.poly(-np.ones(n - k)) if n - k else [1.0])  # fmt: skip
            out += coeff * c**k * np.asarray(term)
        return out

    b, a = mapped(num), mapped(den)
    return (b / a[0]).tolist(), (a / a[0]).tolist()


def difference_equation(b: Sequence[float], a: Sequence[float]) -> str:
    """``u[k] = -a1 u[k-1] - ... + b0 e[k] + b1 e[k-1] + ...`` (a[0] = 1)."""
    terms = [(-coeff, f"u[k-{i}]") for i, coeff in enumerate(a) if i > 0]
    terms += [(coeff, "e[k]" if i == 0 else f"e[k-{i}]") for i, coeff in enumerate(b)]
    text = " ".join(f"{'-' if v < 0 else '+'} {abs(v):.10g} {x}" for v, x in terms if v != 0)
    return "u[k] = " + (text.removeprefix("+ ") if text else "0")


def pid_discrete_tf(family: str, params: Mapping[str, float], dt: float,
                    derivative_filter_tau: float = 0.0) -> tuple[list, list]:  # fmt: skip
    """(num, den) in powers of z, highest first (den[0] = 1), of the simulator's own law at
    the step ``dt`` (:class:`acjax.PIDController`): u_k = C(z) e_k with
    ``C(z) = Kp + Ki dt z / (z - 1) + Kd (z - 1) / ((tau + dt) z - tau)`` (the integral a
    rectangle sum that includes e_k, the derivative a backward difference, filtered by
    backward Euler where ``tau`` > 0)."""
    family = family.upper()
    if family not in OUTPUT_FAMILIES:
        raise ConfigError(f"{family} has no transfer function; families with one: "
                          f"{', '.join(OUTPUT_FAMILIES)}")  # fmt: skip
    kp, ki, kd = (float(params.get(n, 0.0)) for n in ("Kp", "Ki", "Kd"))
    tau = float(derivative_filter_tau)
    integ, deriv = "I" in family[1:], "D" in family[1:]
    d_den = np.array([tau + dt, -tau]) if deriv else np.array([1.0])
    i_den = np.array([1.0, -1.0]) if integ else np.array([1.0])
    den = np.polymul(i_den, d_den)
    num = kp * den
    if integ:
        num = np.polyadd(num, ki * dt * np.polymul([1.0, 0.0], d_den))
    if deriv:
        num = np.polyadd(num, kd * np.polymul([1.0, -1.0], i_den))
    num = np.concatenate([np.zeros(den.size - num.size), num])  # proper: as long as den
    return (num / den[0]).tolist(), (den / den[0]).tolist()


#: How each law's state starts (the Monte Carlo's start; a reset controller starts so too)
PID_START = {"integral": 0.0, "derivative": 0.0,
             "previous_error": "the first error e_0 (no derivative kick at the first step)"}
PID_UPDATE = ("e_k = target - y_k; I_k = I_(k-1) + dt e_k; "
              "D_k = (tau D_(k-1) + Kd (e_k - e_(k-1))) / (tau + dt); "
              "u_k = clip(Kp e_k + Ki I_k + D_k, -u_max, u_max)")  # fmt: skip


#: What a law's update says of one sample of computation delay
DELAY_TEXT = "; applied one sample later (0 until then)"


def delayed(num: Sequence[float], den: Sequence[float]) -> tuple[list, list]:
    """C(z) z^-1 (powers of z, highest first): the command of e_(k-1) applied at sample k."""
    return [0.0, *num], [*den, 0.0]


#: What each anti-windup law does to the integral (acjax.PIDController)
ANTI_WINDUP_TEXT = {
    "none": "none (the integral keeps summing while the command is clipped)",
    "clamp": "clamp (I_k = I_(k-1) when the command is beyond u_max and Ki e_k drives it "
             "further; u_k then recomputed)",
    "back-calculation": "back-calculation (after u_k, I_k += min(1, dt Ki / Kp) "
                        "(clip(u_k) - u_k) / Ki: the tracking time Tt = Kp / Ki, at least dt)",
}  # fmt: skip


def discrete_law(family: str, params: Mapping[str, float], plant, *, dt: float,
                 derivative_filter_tau: float = 0.0, anti_windup: str = "none",
                 compute_delay: bool = False) -> dict:  # fmt: skip
    """The law the Monte Carlo ran, at its sample time ``dt`` (the simulation step: the
    command computed from the measurement at t = k dt and held until the next step), as the
    next tool takes it: its update, its state's start, the saturation at the plant's
    actuator limit with its ``anti_windup`` (for a family with an integral; see
    :class:`acjax.PIDController`), and for the output families its linear part ``discrete``
    (C(z), powers of z) and ``continuous``, a proper C(s) that approximates it (the
    derivative filtered with ``tau = max(tau, dt)``), which is not what was checked."""
    family = family.upper()
    _check_dt(dt)
    if anti_windup not in ANTI_WINDUP_TEXT:
        raise ConfigError(f"unknown anti-windup {anti_windup!r}; valid: "
                          f"{', '.join(ANTI_WINDUP_TEXT)}")  # fmt: skip
    if "I" not in family[1:]:
        anti_windup = "none"  # nothing winds up
    common = {"dt": float(dt), "u_max": float(plant.u_max), "anti_windup": anti_windup,
              "anti_windup_law": ANTI_WINDUP_TEXT[anti_windup],
              "compute_delay": bool(compute_delay)}  # fmt: skip
    if family == "FSF":
        from acjax._lqr import rest_point

        rest_state, rest_input = rest_point(plant)  # the simulator's FSFController's
        update = ("u_k = clip(-K (x_k - r x_rest) + r u_rest, -u_max, u_max), x_k the measured "
                  "state, r the set-point (0: regulation)" if rest_state else
                  "u_k = clip(-K x_k, -u_max, u_max), x_k the measured state")  # fmt: skip
        update += DELAY_TEXT if compute_delay else ""
        return {"form": "state feedback", **common, "K": _fsf_gains(params, plant),
                "states": list(plant.state_names), "rest_state": list(rest_state),
                "rest_input": rest_input, "update": update, "start": {}}  # fmt: skip
    tau = float(derivative_filter_tau)
    num, den = pid_discrete_tf(family, params, dt, tau)
    update = PID_UPDATE + (DELAY_TEXT if compute_delay else "")
    if compute_delay:
        num, den = delayed(num, den)
    gains = {n: float(params.get(n, 0.0)) for n in ("Kp", "Ki", "Kd")}
    c_num, c_den = controller_tf(family, params, max(tau, dt) if "D" in family[1:] else tau)
    return {"form": "PID", **common, "gains": gains, "derivative_filter_tau": tau,
            "discrete": {"num": num, "den": den, "dt": float(dt)},
            "continuous": {"num": c_num, "den": c_den,
                           "note": "a proper approximation of the law (not what was checked)"},
            "update": update, "start": PID_START}  # fmt: skip


def split_integrator(num, den, xp=np):
    """``C(s) = Ki / s + C0(s)`` of the controllers ``num / den`` ([P, k] each, one width)
    with one pole at the origin (den's last coefficient zero): (Ki [P], C0's num and den
    [P, k - 1]), C0 proper (num - Ki den / s vanishes at s = 0, so it divides by s).
    ``xp``: numpy, or jax.numpy inside a compiled function."""
    rest = den[:, :-1]
    ki = num[:, -1] / rest[:, -1]
    c0 = num - ki[:, None] * xp.pad(rest, ((0, 0), (1, 0)))
    return ki, c0[:, :-1], rest


def tracking_rate(ki, c0_num, c0_den, xp=np):
    """1 / Tt of back-calculation on C(s) = Ki / s + C0(s) ([P] from :func:`split_integrator`):
    Tt = C0(0) / Ki, the integral time Kp / Ki of PI and PID; 0 (no tracking) where C0(0)
    or Ki is not positive."""
    c0_zero = c0_num[:, -1] / c0_den[:, -1]
    tracks = (c0_zero > 0) & (ki > 0)
    return xp.where(tracks, ki / xp.where(tracks, c0_zero, 1.0), 0.0)


def integrator_split(num: Sequence[float], den: Sequence[float]):
    """:func:`split_integrator` of one controller, with its tracking rate: (Ki, C0's num,
    C0's den, 1 / Tt); None for a controller without exactly one pole at the origin."""
    den = np.asarray(den, float)
    if den.size < 2 or den[-1] != 0.0 or (den.size > 2 and den[-2] == 0.0):
        return None  # no pole at the origin, or more than one
    num = np.pad(np.asarray(num, float), (max(0, den.size - len(num)), 0))
    ki, c0_num, c0_den = split_integrator(num[None], den[None])
    rate = tracking_rate(ki, c0_num, c0_den)
    return float(ki[0]), c0_num[0], c0_den[0], float(rate[0])


#: What each anti-windup law does to the integrator of C(z) = C0(z) + R / (z - 1)
LOOP_ANTI_WINDUP_TEXT = {
    "none": "none (C(z) is run as judged: the integral keeps summing while clipped)",
    "clamp": "clamp (I_(k+1) = I_k when v_k is beyond u_max and R e_k drives it further)",
    "back-calculation": "back-calculation (I_(k+1) gains f (clip(v_k) - v_k), f = min(1, "
                        "dt / Tt), the tracking time Tt = C0(0) / Ki of C(s) = Ki / s + "
                        "C0(s), Kp / Ki for PI and PID)",
}  # fmt: skip


def loop_law(num: Sequence[float], den: Sequence[float], *, dt: float,
             u_max: float | None = None, anti_windup: str = "none") -> dict:  # fmt: skip
    """A loop design's law at its controller sample time ``dt``, as ``acjax design`` judged
    it: C(z), the Tustin form of C(s) = ``num / den`` (powers of z, highest first), on the
    error e_k = target - y_k sampled every ``dt`` and held, the command clipped at
    ``u_max`` (None: no limit), the controller's state starting at zero. With an
    ``anti_windup`` law, a limit and an integrator in C(s) = Ki / s + C0(s), the law is
    C0(z) (the Tustin form of C0, plus Ki dt / 2) and the integral I_k of R / (z - 1),
    R = Ki dt, that the law acts on (``proportional`` and ``integrator``)."""
    if anti_windup not in LOOP_ANTI_WINDUP_TEXT:
        raise ConfigError(f"unknown anti-windup {anti_windup!r}; valid: "
                          f"{', '.join(LOOP_ANTI_WINDUP_TEXT)}")  # fmt: skip
    b, a = tustin(num, den, dt)
    limit = math.inf if u_max is None else float(u_max)
    split = integrator_split(num, den) if math.isfinite(limit) else None
    if split is None:
        anti_windup = "none"  # nothing winds up
    law = {"form": "transfer function", "dt": float(dt), "u_max": limit,
           "anti_windup": anti_windup, "anti_windup_law": LOOP_ANTI_WINDUP_TEXT[anti_windup],
           "compute_delay": False, "discrete": {"num": b, "den": a, "dt": float(dt)},
           "update": "e_k = target - y_k; v_k = C(z) e_k, the direct form II transposed "
                     "state s: v_k = b0 e_k + s_1, s_i = b_i e_k - a_i v_k + s_(i+1); "
                     "u_k = clip(v_k, -u_max, u_max)",
           "start": {"state": "zero (the controller at rest)"}}  # fmt: skip
    if anti_windup == "none":
        return law
    ki, c0_num, c0_den, rate = split
    p_num, p_den = tustin(c0_num, c0_den, dt)
    p_num = (np.asarray(p_num) + 0.5 * ki * dt * np.asarray(p_den)).tolist()
    tracking = min(1.0, dt * rate)
    update = {"clamp": "; I_(k+1) = I_k if (v_k > u_max and R e_k > 0) or (v_k < -u_max and "
                       "R e_k < 0), else I_k + R e_k",
              "back-calculation": "; I_(k+1) = I_k + R e_k + f (u_k - v_k)"}[anti_windup]
    return {**law, "proportional": {"num": p_num, "den": p_den},
            "integrator": {"gain": ki * dt, "tracking": tracking},
            "update": "e_k = target - y_k; w_k = C0(z) e_k, the direct form II transposed "
                      "state s: w_k = b0 e_k + s_1, s_i = b_i e_k - a_i w_k + s_(i+1); "
                      "v_k = w_k + I_k; u_k = clip(v_k, -u_max, u_max)" + update,
            "start": {"state": "zero (the controller at rest)", "integral": 0.0}}  # fmt: skip
