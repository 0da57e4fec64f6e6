"""Controllers of a unity-feedback loop on a transfer-function plant, each a transfer function
``C(s) = num / den`` of its parameters, batched: PI, PID with a filtered derivative, the
loop-shaping lead-lag compensator of ControlAgent (crossover, integral boost, lead), and P and
PD (a filtered derivative) for a plant that needs no integrator."""

from __future__ import annotations

import abc
import functools
from typing import ClassVar, final

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from acjax._certify import PositivePolynomial, positive_variables
from acjax._errors import ConfigError
from acjax._loops import FILTER_RATIO, pid_tf, polymul, polyval


class LoopController(abc.ABC):
    """A controller family: ``params`` names its parameters (every one positive, searched on
    a log scale); :meth:`tf` gives ``C(s)`` of a batch ``[P, len(params)]`` of them on a plant
    (some families set their gain from the plant)."""

    name: ClassVar[str]
    params: ClassVar[tuple[str, ...]]
    description: ClassVar[str]
    #: C(s) has a pole at the origin (its denominator's last coefficient zero), the
    #: integrator an anti-windup law acts on
    integrating: ClassVar[bool] = False
    #: the kind (P, PI) whose closed loop is affine in the gains, so that the
    #: stabilisability certificate applies (None: it does not)
    affine_kind: ClassVar[str | None] = None

    @abc.abstractmethod
    def tf(self, values: Array, plant_num: Array, plant_den: Array) -> tuple[Array, Array]:
        """(num, den) [P, k] of the controllers ``values`` [P, n] (highest power first)."""

    @abc.abstractmethod
    def ranges(self, crossover: float, gain: float) -> dict[str, tuple[float, float]]:
        """Default search ranges for a loop meant to cross over near ``crossover`` rad/s on a
        plant of gain ``gain`` = |G(j crossover)| there."""

    def positive_form(self) -> tuple[list[PositivePolynomial], list[PositivePolynomial]] | None:
        """C(s)'s numerator and denominator (highest power first) as polynomials in positive
        variables, covering every member of the family (a family whose parameters are tied,
        as Tf to Kd / Kp, is covered by a larger one with them free), for the gain-margin
        certificate; None where the family has none."""
        return None

    def program_key(self) -> tuple | None:
        """What, beyond its class, a compiled program of this family is built from (``()``:
        nothing, a family with no state of its own), so that the program can be stored
        (:func:`acjax._linear.loop_program`); None: it is never stored."""
        return ()

    def transfer_function(self, params: dict[str, float], plant_num, plant_den):
        """(num, den) of one controller as lists of floats (for reports)."""
        values = np.asarray([[float(params[n]) for n in self.params]], np.float64)
        num, den = _one_tf(self, values, np.asarray(plant_num, np.float64),
                           np.asarray(plant_den, np.float64))  # fmt: skip
        return np.asarray(num[0]).tolist(), np.asarray(den[0]).tolist()


@functools.partial(jax.jit, static_argnums=0)
def _one_tf(family: LoopController, values: Array, plant_num: Array, plant_den: Array):
    """``family.tf`` compiled as one program (run eagerly, its few operations would each
    compile a program of their own)."""
    return family.tf(values, plant_num, plant_den)


@final
class PI(LoopController):
    """``Kp + Ki / s``."""

    name = "PI"
    integrating = True
    affine_kind = "PI"
    params = ("Kp", "Ki")
    description = "C(s) = Kp + Ki/s"

    def positive_form(self):
        kp, ki = positive_variables(2)
        return [kp, ki], [1.0, 0.0]

    def tf(self, values, plant_num, plant_den):
        kp, ki = values[:, 0], values[:, 1]
        num = jnp.stack([kp, ki], axis=-1)
        den = jnp.broadcast_to(jnp.asarray([1.0, 0.0]), num.shape)
        return num, den

    def ranges(self, crossover, gain):
        k = 1.0 / gain
        return {"Kp": (k / 100, k * 100), "Ki": (k * crossover / 1000, k * crossover * 100)}


@final
class PID(LoopController):
    """``Kp + Ki / s + Kd s / (Tf s + 1)``, ``Tf = FILTER_RATIO Kd / Kp``."""

    name = "PID"
    integrating = True
    params = ("Kp", "Ki", "Kd")
    description = f"C(s) = Kp + Ki/s + Kd*s/(Tf*s + 1), Tf = {FILTER_RATIO:g}*Kd/Kp"

    def positive_form(self):
        kp, ki, kd, tf = positive_variables(4)
        return [kp * tf + kd, kp + ki * tf, ki], [tf, 1.0, 0.0]

    def tf(self, values, plant_num, plant_den):
        kp, ki, kd = values[:, 0], values[:, 1], values[:, 2]
        return pid_tf(kp, ki, kd, FILTER_RATIO * kd / kp)

    def ranges(self, crossover, gain):
        k = 1.0 / gain
        return {
            "Kp": (k / 100, k * 100),
            "Ki": (k * crossover / 1000, k * crossover * 100),
            "Kd": (k / crossover / 1000, k / crossover * 10),
        }


@final
class LeadLag(LoopController):
    """Loop shaping: ``C(s) = K (beta_b s + w_L) / (s sqrt(1 + beta_b^2)) *
    (beta_l s + w_L) / (s + beta_l w_L)``, ``K = 1 / |G(j w_L)|``: the loop crosses over at
    ``w_L`` (both factors have unit gain there), an integral boost below it (its zero at
    ``w_L / beta_b``) and a lead of ``asin((beta_l^2 - 1) / (beta_l^2 + 1))`` centred on it
    (``beta_l = 1``: none)."""

    name = "LEADLAG"
    integrating = True
    params = ("omega_L", "beta_b", "beta_l")
    description = (
        "C(s) = K*(beta_b*s + omega_L)/(s*sqrt(1 + beta_b^2)) * (beta_l*s + omega_L)/"
        "(s + beta_l*omega_L), K = 1/|G(j*omega_L)|: the loop gain crosses 1 at omega_L"
    )

    def positive_form(self):
        k, bb, bl, w = positive_variables(4)  # K free: every gain, not only 1/|G(j w_L)|
        return [k * bb * bl, k * (bb + bl) * w, k * w * w], [1.0, bl * w, 0.0]

    def tf(self, values, plant_num, plant_den):
        w, bb, bl = values[:, 0], values[:, 1], values[:, 2]
        g = polyval(plant_num, 1j * w[:, None])[:, 0] / polyval(plant_den, 1j * w[:, None])[:, 0]
        k = 1.0 / (jnp.abs(g) * jnp.sqrt(1.0 + bb**2))
        boost = jnp.stack([k * bb, k * w], axis=-1)
        lead = jnp.stack([bl, w], axis=-1)
        num = polymul(boost, lead)
        den = jnp.stack([jnp.ones_like(w), bl * w, jnp.zeros_like(w)], axis=-1)
        return num, den

    def ranges(self, crossover, gain):
        return {
            "omega_L": (crossover / 10, crossover * 100),
            "beta_b": (1.0, 100.0),
            "beta_l": (1.0, 30.0),
        }


@final
class P(LoopController):
    """``Kp``."""

    name = "P"
    affine_kind = "P"
    params = ("Kp",)
    description = "C(s) = Kp"

    def positive_form(self):
        (kp,) = positive_variables(1)
        return [kp], [1.0]

    def tf(self, values, plant_num, plant_den):
        kp = values[:, :1]
        return kp, jnp.ones_like(kp)

    def ranges(self, crossover, gain):
        k = 1.0 / gain
        return {"Kp": (k / 100, k * 100)}


@final
class PD(LoopController):
    """``Kp + Kd s / (Tf s + 1)``, ``Tf = FILTER_RATIO Kd / Kp``."""

    name = "PD"
    params = ("Kp", "Kd")
    description = f"C(s) = Kp + Kd*s/(Tf*s + 1), Tf = {FILTER_RATIO:g}*Kd/Kp"

    def positive_form(self):
        kp, kd, tf = positive_variables(3)
        return [kp * tf + kd, kp], [tf, 1.0]

    def tf(self, values, plant_num, plant_den):
        kp, kd = values[:, 0], values[:, 1]
        tf = FILTER_RATIO * kd / kp
        return jnp.stack([kp * tf + kd, kp], axis=-1), jnp.stack([tf, jnp.ones_like(tf)], -1)

    def ranges(self, crossover, gain):
        k = 1.0 / gain
        return {"Kp": (k / 100, k * 100), "Kd": (k / crossover / 1000, k / crossover * 10)}


@final
class Given(LoopController):
    """Transfer functions ``C(s)`` of ``width`` coefficients given whole: a design's values
    are its numerator's coefficients then its denominator's (highest power first), so one
    compiled program judges any final design on many plants. ``integrating``: each C(s) has
    one pole at the origin (its denominator's last coefficient zero, the one before not)."""

    name = "GIVEN"
    description = "a given C(s)"

    def __init__(self, width: int, integrating: bool) -> None:
        self.width, self.integrating = int(width), bool(integrating)
        self.params = tuple(f"{part}{i}" for part in ("num", "den") for i in range(width))

    @staticmethod
    def values(num, den) -> tuple[Given, np.ndarray]:
        """The family and the values [1, 2 width] of one ``C(s) = num / den``."""
        width = max(len(num), len(den))
        pad = lambda p: np.pad(np.asarray(p, float), (width - len(p), 0))  # noqa: E731
        num, den = pad(num), pad(den)
        integrating = den[-1] == 0.0 and (width < 2 or den[-2] != 0.0)
        return Given(width, integrating), np.concatenate([num, den])[None, :]

    def __hash__(self) -> int:
        return hash((self.width, self.integrating))

    def program_key(self) -> tuple:
        return (self.width, self.integrating)

    def __eq__(self, other) -> bool:
        return isinstance(other, Given) and (self.width, self.integrating) == (
            other.width, other.integrating)  # fmt: skip

    def tf(self, values, plant_num, plant_den):
        return values[:, : self.width], values[:, self.width :]

    def ranges(self, crossover, gain):
        return {}


#: Every loop controller family by name
LOOP_CONTROLLERS: dict[str, LoopController] = {
    c.name: c for c in (PI(), PID(), LeadLag(), P(), PD())
}


def loop_controller_named(name: str) -> LoopController:
    """The loop controller family ``name`` (PI, PID, LEADLAG, P, PD; any case); a ConfigError
    naming the valid ones otherwise."""
    try:
        return LOOP_CONTROLLERS[name.upper()]
    except KeyError:
        raise ConfigError(
            f"unknown loop controller {name!r}; valid: {', '.join(LOOP_CONTROLLERS)}"
        ) from None
