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
                      derivative_filter_tau: float = 0.0) -> dict:  # fmt: skip
    """The design as the next tool takes it: ``{"family", "params", "num", "den"}`` (C(s)),
    or for FSF ``{"family", "params", "K", "states"}`` (u = -K x, K in the order of the
    plant's states, its sign convention applied: K_i = s_i K_i of the params)."""
    family = family.upper()
    state_names = plant.state_names
    if family == "FSF":
        gains = [sign * float(params[f"K{i + 1}"]) for i, sign in enumerate(plant.fsf_signs)]
        return {"family": family, "params": dict(params), "K": gains,
                "states": list(state_names)}  # fmt: skip
    num, den = controller_tf(family, params, derivative_filter_tau)
    return {"family": family, "params": dict(params), "num": num, "den": den}


def tustin(num: Sequence[float], den: Sequence[float], dt: float) -> tuple[list, list]:
    """(b, a) of C(z) from C(s) by the bilinear transform s = (2 / dt) (z - 1) / (z + 1), in
    powers of z^-1 with a[0] = 1 (an improper C(s), a pure derivative, gives a C(z) whose
    pole sits at z = -1)."""
    if not (math.isfinite(dt) and dt > 0):
        raise ConfigError(f"the sample time dt must be a positive number of seconds, got {dt}")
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
