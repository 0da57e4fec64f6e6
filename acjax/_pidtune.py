"""An open frequency-domain PID tuner in the spirit of MATLAB's ``pidtune``: on the
linearised plant, pick the crossover that gives the target phase margin with a stable
closed loop, with a filtered derivative."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import control
import numpy as np

from acjax._errors import ConfigError
from acjax._lqr import linearize
from plants import Plant

INTEGRAL_TO_DERIVATIVE_RATIO = 4.0  #: Ti = 4 Td (classical Ziegler-Nichols-like shape)
DERIVATIVE_FILTER_N = 10.0  #: derivative filter tau = Td / N
CROSSOVER_GRID = np.logspace(-2, 3, 400)
TD_GRID = np.logspace(-4, 2, 600)


@dataclass(frozen=True)
class PIDTuneResult:
    """The PID tuner's result: the gains, the derivative filter's time constant, the
    crossover, the margins python-control finds on the linearised loop and the closed-loop
    poles."""
    plant: str
    gains: dict[str, float]
    derivative_filter_tau: float
    crossover: float
    phase_margin_deg: float
    gain_margin: float
    closed_loop_poles: np.ndarray

    def to_json(self) -> dict:
        return {
            "plant": self.plant,
            "gains": self.gains,
            "derivative_filter_tau": self.derivative_filter_tau,
            "crossover_rad_s": self.crossover,
            "margins": {
                "phase_margin_deg": self.phase_margin_deg,
                "gain_margin": self.gain_margin if math.isfinite(self.gain_margin) else None,
            },
            "closed_loop_stable": bool(np.all(self.closed_loop_poles.real < 0)),
        }


def plant_tf(plant: Plant) -> control.TransferFunction:
    """Output / input transfer function of the linearised plant."""
    a, b = linearize(plant)
    c = np.zeros((1, plant.n_states))
    c[0, plant.output_index] = 1.0
    with warnings.catch_warnings():  # scipy's ss2tf warns about round-off coefficients
        warnings.simplefilter("ignore")
        return control.tf(control.ss(a, b, c, 0.0))


def high_frequency_sign(g: control.TransferFunction) -> float:
    """Sign of the plant's high-frequency gain (leading coefficients): the sign the
    controller needs for negative feedback, also for unstable or integrating plants."""
    num, den = _clean(g.num[0][0]), _clean(g.den[0][0])
    return 1.0 if num[0] / den[0] > 0 else -1.0


def _clean(coefficients) -> np.ndarray:
    """Polynomial coefficients without round-off terms (|c| < 1e-9 max|c|) in front."""
    c = np.atleast_1d(np.asarray(np.squeeze(coefficients), dtype=float))
    c = np.where(np.abs(c) < 1e-9 * np.max(np.abs(c)), 0.0, c)
    return np.trim_zeros(c, "f")


def pid_tf(kp: float, ki: float, kd: float, tau: float) -> control.TransferFunction:
    s = control.tf("s")
    return kp + ki / s + kd * s / (tau * s + 1)


def _shape(td: np.ndarray, w: float) -> np.ndarray:
    """C(jw) / Kp for Ti = 4 Td, filter Td / N, for every Td."""
    ti = INTEGRAL_TO_DERIVATIVE_RATIO * td
    jw = 1j * w
    return 1 + 1 / (ti * jw) + td * jw / (td / DERIVATIVE_FILTER_N * jw + 1)


def _gains(td: float, w: float, g_jw: complex) -> tuple[float, float, float, float]:
    kp = 1.0 / abs(_shape(np.array([td]), w)[0] * g_jw)
    ti = INTEGRAL_TO_DERIVATIVE_RATIO * td
    return kp, kp / ti, kp * td, td / DERIVATIVE_FILTER_N


def _stable(loop) -> tuple[bool, np.ndarray]:
    with warnings.catch_warnings():  # round-off coefficients in the closed loop's numerator
        warnings.simplefilter("ignore")
        closed = control.feedback(loop, 1)
        poles = np.asarray(control.poles(closed))
    return bool(np.all(poles.real < -1e-9)), poles


def natural_crossover(g: control.TransferFunction) -> float:
    """Where |G(jw)| falls through 1 (the plant's own gain crossover); without one, the
    magnitude of the fastest pole. The tuner's default target bandwidth."""
    mags = np.abs([complex(control.evalfr(g, 1j * w)) for w in CROSSOVER_GRID])
    crossing = np.nonzero((mags[:-1] >= 1.0) & (mags[1:] < 1.0))[0]
    if crossing.size:
        return float(CROSSOVER_GRID[crossing[-1]])
    poles = np.abs(np.asarray(control.poles(g)))
    return float(max(np.max(poles), 1e-2)) if poles.size else 1.0


def pidtune(
    plant: Plant, *, phase_margin: float = 60.0, crossover: float | None = None
) -> PIDTuneResult:
    """PID gains giving ``phase_margin`` degrees at ``crossover`` with a stable closed loop;
    by default at the feasible crossover nearest (in log frequency) to the plant's own gain
    crossover. The gains' sign follows the plant's high-frequency gain (negative feedback
    for integrating and unstable plants too)."""
    g = plant_tf(plant)
    sign = high_frequency_sign(g)
    g_signed = sign * g
    if crossover:
        grid = [crossover]
    else:
        target = natural_crossover(g)
        grid = sorted(CROSSOVER_GRID, key=lambda w: abs(math.log(w / target)))
    for w in grid:
        g_jw = complex(control.evalfr(g_signed, 1j * w))
        needed = -math.pi + math.radians(phase_margin) - np.angle(g_jw)
        needed = (needed + math.pi) % (2 * math.pi) - math.pi
        phases = np.angle(_shape(TD_GRID, w))
        best = int(np.argmin(np.abs(phases - needed)))
        if abs(phases[best] - needed) > math.radians(1.0):
            continue
        kp, ki, kd, tau = _gains(TD_GRID[best], w, g_jw)
        loop = pid_tf(kp, ki, kd, tau) * g_signed
        stable, poles = _stable(loop)
        if not stable:
            continue
        gm, pm, _, wcp = control.margin(loop)
        if not (math.isfinite(pm) and abs(pm - phase_margin) < 5.0):
            continue
        gains = {"Kp": float(sign * kp), "Ki": float(sign * ki), "Kd": float(sign * kd)}
        return PIDTuneResult(plant.name, gains, float(tau), float(wcp), float(pm), float(gm), poles)
    raise ConfigError(
        f"pidtune: no crossover gives {plant.name} a stable loop with a {phase_margin:g} deg "
        "phase margin (a PID on the output alone may not stabilise it); try another "
        "--phase-margin or --crossover"
    )
