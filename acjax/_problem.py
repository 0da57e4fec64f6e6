"""The design problem of any plant: the search ranges of a controller family (declared, or
derived from the linearisation at the operating point) and, for a plant with no shipped
ladder, a three-rung ladder built from a spec.

The rule for a family without declared ranges:

- FSF: each gain within [K_i / 10, 10 K_i] of LQR's gain K (the plant's default weights, in
  its sign convention), [0, 1] where LQR's is zero;
- P, PI, PD, PID on the measured output: with G the linearised plant from the input to the
  output and w = 10 / horizon (a loop that settles within the first scenario's horizon),
  k = 1 / |G(j w)| makes the loop gain one at w; Kp within [k / 100, 10 k], Ki within
  [k w / 100, 10 k w] and Kd within [k / (100 w), 10 k / w].

The spec-built ladder (:func:`spec_ladder`) poses the problem engineers pose, a set-point
step: the plant at rest at its operating point, the reference stepped at t = 0 to A (the
``step`` given, else the size of the plant's initial output, 1 where that is 0, as for every
``tf:`` plant). I is nominal; II adds measurement noise (default 1 % of A) and a sine
disturbance at w on the input (default 5 % of the input scale: u_max, or for an unbounded
input the input k A that moves the output by A at w);
III adds uncertainty on the plant's uncertain parameters (default +-20 %) to II. The
horizon is three times the spec's longest settling time, at most the plant's; the crossover
w of the rule above is taken at that horizon too."""

from __future__ import annotations

import math

import numpy as np

from acjax._errors import AcjaxError, ConfigError
from acjax._names import MAX_ABS_GAIN
from acjax._plants import plant_ranges
from acjax._scenario import Scenario
from acjax._spec import Spec

#: How far the derived ranges reach below and above the gain of the rule
BELOW, ABOVE = 0.01, 10.0
#: The derived output loop crosses over at this many radians per horizon
CROSSOVER_PER_HORIZON = 10.0

#: The spec-built ladder's default levels
NOISE_FRACTION = 0.01  #: of the step A
DISTURBANCE_FRACTION = 0.05  #: of the input scale
UNCERTAINTY = 0.2  #: the spec-built ladder's rung III: +-20 % on the uncertain parameters
#: A spec-built ladder's horizon: this many times the spec's longest settling time (at most
#: the plant's own horizon)
HORIZON_PER_SETTLING = 3.0
#: An actuator limit at least this large counts as unbounded
UNBOUNDED_INPUT = 1e5

Ranges = dict[str, tuple[float, float]]


def search_ranges(plant, controller: str, *, horizon: float | None = None) -> Ranges:
    """``controller``'s search ranges on ``plant``: declared, else derived (the module's
    rule, for a loop that settles within ``horizon``, by default the plant's); a
    ConfigError where neither exists (no linearisation, or an unknown family)."""
    controller = controller.upper()
    if controller in plant.controllers():
        declared = dict(plant_ranges(plant, controller))
        for name, (lo, hi) in declared.items():
            if not (-MAX_ABS_GAIN <= lo < hi <= MAX_ABS_GAIN):
                raise ConfigError(
                    f"{plant.name} declares {controller} range {name} [{lo:g}, {hi:g}]: a "
                    f"range is [min, max] with min < max, within +-{MAX_ABS_GAIN:g}"
                )
        return declared
    if controller == "FSF":
        return _within_gain_limit(_fsf_ranges(plant))
    if controller in ("P", "PI", "PD", "PID"):
        return _within_gain_limit(_output_ranges(plant, controller, horizon))
    raise ConfigError(f"unknown controller {controller!r}; valid: P, PI, PD, PID, FSF")


def _within_gain_limit(ranges: Ranges) -> Ranges:
    """Derived ranges (never negative) cut to the gains the simulator takes: at most
    MAX_ABS_GAIN, a range wholly beyond it its top decade."""
    out = {}
    for name, (lo, hi) in ranges.items():
        hi = min(hi, MAX_ABS_GAIN)
        out[name] = (lo, hi) if lo < hi else (MAX_ABS_GAIN / 10, MAX_ABS_GAIN)
    return out


def _fsf_ranges(plant) -> Ranges:
    from acjax._lqr import lqr

    try:
        gains = lqr(plant).gains
    except AcjaxError as exc:
        raise ConfigError(f"{plant.name} declares no FSF ranges and none follow from LQR: "
                          f"{exc}") from None  # fmt: skip
    return {
        name: (abs(k) / 10.0, abs(k) * 10.0) if abs(k) > 1e-12 else (0.0, 1.0)
        for name, k in gains.items()
    }


def crossover(plant, horizon: float | None = None) -> tuple[float, float]:
    """(w, |G(j w)|): the rule's crossover for ``horizon`` (by default the plant's) and the
    linearised plant's gain there (from the input to the measured output); a ConfigError
    where there is no finite, nonzero gain."""
    from acjax._certify import output_transfer_function
    from acjax._lqr import linearize

    a, b = linearize(plant)
    num, den = output_transfer_function(a, b, plant.output_index)
    w = CROSSOVER_PER_HORIZON / (horizon or plant.horizon)
    gain = abs(np.polyval(num, 1j * w) / np.polyval(den, 1j * w))
    if not (math.isfinite(gain) and gain > 0):
        raise ConfigError(
            f"the linearisation of {plant.name} has no gain from the input to "
            f"{plant.output_name} at {w:g} rad/s (is the output reachable from the input?)"
        )
    return w, float(gain)


def _output_ranges(plant, controller: str, horizon: float | None) -> Ranges:
    w, gain = crossover(plant, horizon)
    k = 1.0 / gain
    out = {"Kp": (BELOW * k, ABOVE * k)}
    if "I" in controller[1:]:
        out["Ki"] = (BELOW * k * w, ABOVE * k * w)
    if controller.endswith("D"):
        out["Kd"] = (BELOW * k / w, ABOVE * k / w)
    return out


def spec_ladder(
    plant, spec: Spec, *, noise: float | None = None, disturbance: float | None = None,
    uncertainty: float | None = None, step: float | None = None,
    notes: list[str] | None = None,
) -> list[Scenario]:  # fmt: skip
    """Three rungs for ``plant`` under ``spec``, by the module's rule (``noise``: the
    measurement noise's standard deviation; ``disturbance``: the sine's amplitude on the
    input; ``uncertainty``: the fraction each uncertain parameter may be off; ``step``: the
    set-point step's size). A rung that would perturb nothing its predecessor does not (no
    noise and no disturbance; no uncertain parameter, or no uncertainty) is left out, and
    why is appended to ``notes``."""
    if step is not None and not (math.isfinite(step) and step != 0):
        raise ConfigError(f"--step must be a finite number other than 0, got {step}")
    y0 = step if step is not None else abs(float(plant.x0[plant.output_index])) or 1.0
    # long enough for the slowest settling the spec allows, and no longer than the plant's
    horizon = plant.horizon
    settling = min((b.upper for b in spec.bounds if b.metric == "settling_time"
                    and b.upper is not None), default=math.inf)  # a chance bound's too
    if math.isfinite(settling):
        horizon = min(horizon, HORIZON_PER_SETTLING * settling)
    w, gain = crossover(plant, horizon)
    scale = plant.u_max if plant.u_max < UNBOUNDED_INPUT else abs(y0) / gain
    noise = NOISE_FRACTION * abs(y0) if noise is None else noise
    disturbance = DISTURBANCE_FRACTION * scale if disturbance is None else disturbance
    uncertainty = UNCERTAINTY if uncertainty is None else uncertainty
    for name, value in (("noise", noise), ("disturbance", disturbance),
                        ("uncertainty", uncertainty)):  # fmt: skip
        if not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"--{name} must be a finite number >= 0, got {value}")
    if uncertainty >= 1:
        raise ConfigError(f"--uncertainty is a fraction below 1, got {uncertainty}")
    common = {"initial_condition_range": (0.0, 0.0), "reference": y0, "targets": spec,
              "horizon": horizon, "dt": plant.dt}  # fmt: skip
    noisy = {"randomness_level": noise, "disturbance_level": disturbance,
             "disturbance_model": "sine", "disturbance_frequency_hz": w / (2 * math.pi)}
    uncertain = ", ".join(plant.uncertain_params)
    ladder = [Scenario(id="I", description=f"nominal: a set-point step of {plant.output_name} "
                       f"from 0 to {y0:g}", **common)]  # fmt: skip
    dropped = []
    if noise > 0 or disturbance > 0:
        ladder.append(Scenario(id="II", description=f"measurement noise {noise:.3g} and a "
                               f"{w / (2 * math.pi):.3g} Hz disturbance {disturbance:.3g} on "
                               "the input", **common, **noisy))  # fmt: skip
    else:
        dropped.append("rung II left out: no noise and no disturbance, so it would be rung I")
    if uncertain and uncertainty > 0:
        ladder.append(Scenario(id="III", description=f"II and +-{uncertainty:.0%} on the "
                               f"uncertain parameters ({uncertain})", **common, **noisy,
                               param_uncertainty=uncertainty))  # fmt: skip
    else:
        why = "the plant declares no uncertain parameter" if not uncertain else "no uncertainty"
        dropped.append(f"rung III left out: {why}, so it would be rung II again (no robustness "
                       "is checked)")  # fmt: skip
    if notes is not None:
        notes.extend(dropped)
    return ladder




def loop_margins(plant, family: str, gains: np.ndarray) -> dict[str, np.ndarray]:
    """The :data:`MARGIN_METRICS` [P] of the loops of ``gains`` [P, G] linearised at the
    operating point (:class:`acjax._robust.RobustLoops`: L = C G at the measured output,
    K (sI - A)^-1 B at the input for FSF), python-control's conventions: the margins of
    :func:`acjax.loops.margins` and the peaks of S = 1 / (1 + L) and T = L S on the grid
    around the crossover a loop settling within the plant's horizon has."""
    from acjax._robust import uncertainty_loops

    return {name: spread.nominal
            for name, spread in uncertainty_loops(plant).spread(family, gains).items()}
