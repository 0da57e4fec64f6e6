"""Controller laws (P, PI, PD, PID, FSF) as pure functions of (gains, state, measurement)."""

from __future__ import annotations

import abc
import math
from typing import final

import equinox as eqx
import jax.numpy as jnp
from jax import Array

from acjax._errors import ConfigError
from acjax._names import ANTI_WINDUP, CONTROLLER_KINDS  # noqa: F401  (re-exported)

_PID_PARAMS = {"P": ("Kp",), "PI": ("Kp", "Ki"), "PD": ("Kp", "Kd"), "PID": ("Kp", "Ki", "Kd")}


class Controller(eqx.Module):
    """A discrete-time control law evaluated once per simulation step.

    ``gains`` is a 1-D array ordered as :attr:`param_names` (traced: new gains never
    recompile); the controller's memory is a tuple of scalars created by :meth:`init_state`
    (a tuple, not an array, for the reason the simulator keeps the plant state as one: see
    :mod:`acjax._simulate`).
    """

    kind: eqx.AbstractVar[str]

    @property
    @abc.abstractmethod
    def param_names(self) -> tuple[str, ...]: ...

    @abc.abstractmethod
    def init_state(self, dtype=jnp.float64) -> tuple[Array, ...]: ...

    @abc.abstractmethod
    def __call__(
        self, gains: Array, state: tuple[Array, ...], error: Array, x_meas: Array, dt: Array,
        target: Array | float = 0.0,
    ) -> tuple[Array, tuple[Array, ...]]:
        """Return (unsaturated command, new state) for one step; ``error`` = ``target`` - the
        measured output."""

    def for_reference(self, reference: float) -> Controller:
        """The law as it runs for the set-point ``reference`` (the same law; one that needs
        nothing for regulation, ``reference`` 0, drops it there, so as not to compute it)."""
        return self

    @abc.abstractmethod
    def noise_gain(self, gains: Array, dt: Array) -> Array:
        """The standard deviation of the command per unit of measurement-noise standard
        deviation (independent white noise on every measured state), or an upper bound."""


@final
class PIDController(Controller):
    """Output-error PID family acting on e = target - measured output.

    u = Kp e + Ki * integral(e) + D, with the integral by the rectangle rule (current error
    included) and D a first-order filtered derivative
    ``D_k = (tau D_{k-1} + Kd (e_k - e_{k-1})) / (tau + dt)`` (backward Euler of
    Kd s / (tau s + 1)); ``tau = 0`` gives the paper's raw ``Kd (e_k - e_{k-1}) / dt``.
    The first step has no derivative kick (e_{-1} = e_0). State: (integral, e_prev, D, started).

    ``anti_windup`` against a command beyond ``u_max`` (the actuator limit): ``none`` (the
    paper's law: the integral keeps summing), ``clamp`` (conditional integration: the step's
    error is not integrated when the command is beyond the limit and the integral term
    ``Ki e`` drives it further) or ``back-calculation`` (the integral term tracks the
    saturated command with the tracking time Tt = Ti = Kp / Ki, at least one sample: the
    integral gains ``min(1, dt Ki / Kp) (u_sat - u) / Ki``, which at most removes the excess).
    """

    kind: str = eqx.field(static=True)
    derivative_filter_tau: float = eqx.field(static=True, default=0.0)
    anti_windup: str = eqx.field(static=True, default="none", kw_only=True)
    u_max: float = eqx.field(static=True, default=math.inf, kw_only=True)

    def __check_init__(self) -> None:
        if self.kind not in _PID_PARAMS:
            raise ValueError(f"PIDController kind must be one of {tuple(_PID_PARAMS)}")
        if self.derivative_filter_tau < 0:
            raise ValueError("derivative_filter_tau must be >= 0")
        if self.anti_windup not in ANTI_WINDUP:
            raise ValueError(f"anti_windup must be one of {', '.join(ANTI_WINDUP)}")

    @property
    def param_names(self) -> tuple[str, ...]:
        return _PID_PARAMS[self.kind]

    def init_state(self, dtype=jnp.float64) -> tuple[Array, ...]:
        zero = jnp.zeros((), dtype)
        return (zero, zero, zero, zero)

    def __call__(self, gains, state, error, x_meas, dt, target=0.0):
        names = self.param_names
        kp = gains[0]
        ki = gains[names.index("Ki")] if "Ki" in names else 0.0
        kd = gains[names.index("Kd")] if "Kd" in names else 0.0
        previous, e_prev, deriv, started = state
        e_prev = jnp.where(started > 0, e_prev, error)
        integral = previous + error * dt
        deriv = (self.derivative_filter_tau * deriv + kd * (error - e_prev)) / (
            self.derivative_filter_tau + dt
        )
        u = kp * error + ki * integral + deriv
        if "I" in self.kind[1:] and self.anti_windup == "clamp":
            push = ki * error
            winding = ((u > self.u_max) & (push > 0)) | ((u < -self.u_max) & (push < 0))
            integral = jnp.where(winding, previous, integral)
            u = kp * error + ki * integral + deriv
        elif "I" in self.kind[1:] and self.anti_windup == "back-calculation":
            u_sat = jnp.clip(u, -self.u_max, self.u_max)
            frac = jnp.minimum(1.0, jnp.where(kp > 0, dt * ki / jnp.where(kp > 0, kp, 1.0), 1.0))
            step = frac * (u_sat - u) / jnp.where(ki != 0, ki, 1.0)
            integral = integral + jnp.where(ki != 0, step, 0.0)
        return u, (integral, error, deriv, jnp.ones_like(error))

    def noise_gain(self, gains, dt):
        # white noise n_k on the error: Kp n_k, the derivative's Kd (n_k - n_{k-1}) / (tau + dt)
        # (at most; the filter only lowers it) and one step of the integral
        names = self.param_names
        kp = gains[0]
        ki = gains[names.index("Ki")] if "Ki" in names else 0.0
        kd = gains[names.index("Kd")] if "Kd" in names else 0.0
        kd_step = kd / (self.derivative_filter_tau + dt)
        return jnp.sqrt(kp**2 + 2.0 * kd_step**2 + (ki * dt) ** 2)


@final
class FSFController(Controller):
    """Full-state feedback u = -sum_i s_i K_i (x_i - r x_ref_i) + r u_ref on the measured
    state, r the set-point (0 in regulation: u = -sum_i s_i K_i x_i).

    ``signs`` is the plant's convention that lets all gains be positive magnitudes (ball and
    beam: u = K1 r + K2 r' - K3 alpha - K4 alpha'). ``rest_state`` and ``rest_input``: the
    state and the input that hold the output at 1 at rest, by the linearisation at the
    origin (exact for a linear plant; empty where none exists: the reference is then the
    origin).
    """

    signs: tuple[float, ...] = eqx.field(static=True)
    kind: str = eqx.field(static=True, default="FSF", kw_only=True)
    rest_state: tuple[float, ...] = eqx.field(static=True, default=(), kw_only=True)
    rest_input: float = eqx.field(static=True, default=0.0, kw_only=True)

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(f"K{i + 1}" for i in range(len(self.signs)))

    def init_state(self, dtype=jnp.float64) -> tuple[Array, ...]:
        return ()

    def for_reference(self, reference: float) -> Controller:
        if reference == 0.0 and self.rest_state:  # regulation: x - 0 x_rest is x
            return FSFController(signs=self.signs, kind=self.kind)
        return self

    def __call__(self, gains, state, error, x_meas, dt, target=0.0):
        # an explicit sum: XLA fuses it with its neighbours, a 4-element reduce it does not
        if not self.rest_state:
            return -sum(sign * gains[i] * x_meas[i] for i, sign in enumerate(self.signs)), state
        u = -sum(sign * gains[i] * (x_meas[i] - target * self.rest_state[i])
                 for i, sign in enumerate(self.signs))  # fmt: skip
        return u + target * self.rest_input, state

    def noise_gain(self, gains, dt):
        return jnp.sqrt(sum(gains[i] ** 2 for i in range(len(self.signs))))


@final
class SampledController(Controller):
    """``inner`` run every ``every`` simulation steps, its sample time ``every`` dt: it reads
    the measurement at those steps only and its command is held in between (a zero-order
    hold). With ``compute_delay`` the command computed at a sample is applied from the next
    one (one sample of computation delay; until then the command is 0, the input at rest);
    without, at once. State: the inner law's, the phase, the held command and the pending one.
    """

    inner: Controller
    every: int = eqx.field(static=True)
    compute_delay: bool = eqx.field(static=True, default=False, kw_only=True)
    kind: str = eqx.field(static=True, init=False)

    def __post_init__(self) -> None:
        self.kind = self.inner.kind

    def __check_init__(self) -> None:
        if self.every < 1:
            raise ValueError("a sampled controller runs every >= 1 steps")

    @property
    def param_names(self) -> tuple[str, ...]:
        return self.inner.param_names

    def init_state(self, dtype=jnp.float64) -> tuple[Array, ...]:
        zero = jnp.zeros((), dtype)
        return (*self.inner.init_state(dtype), zero, zero, zero)

    def __call__(self, gains, state, error, x_meas, dt, target=0.0):
        inner_state, phase, held, pending = state[:-3], state[-3], state[-2], state[-1]
        u_new, inner_next = self.inner(gains, inner_state, error, x_meas, dt * self.every,
                                       target)  # fmt: skip
        now = phase == 0
        u = jnp.where(now, pending if self.compute_delay else u_new, held)
        pending = jnp.where(now, u_new, pending)
        kept = tuple(jnp.where(now, a, b) for a, b in zip(inner_next, inner_state, strict=True))
        phase = jnp.where(phase + 1 >= self.every, jnp.zeros_like(phase), phase + 1)
        return u, (*kept, phase, u, pending)

    def for_reference(self, reference: float) -> Controller:
        inner = self.inner.for_reference(reference)
        if inner is self.inner:
            return self
        return SampledController(inner, self.every, compute_delay=self.compute_delay)

    def noise_gain(self, gains, dt):
        return self.inner.noise_gain(gains, dt * self.every)


def sample_steps(controller_dt: float | None, dt: float) -> int:
    """How many integration steps of ``dt`` one controller sample time ``controller_dt`` is
    (1 where None: the controller runs every step); a ConfigError unless it is a whole
    number of them."""
    if controller_dt is None:
        return 1
    every = round(controller_dt / dt)
    if every < 1 or abs(every * dt - controller_dt) > 1e-9 * controller_dt:
        raise ConfigError(f"the controller's sample time {controller_dt:g} s must be a whole "
                          f"number of integration steps dt = {dt:g} s")  # fmt: skip
    return every


def make_controller(kind: str, plant, *, derivative_filter_tau: float = 0.0,
                    anti_windup: str = "none", every: int = 1,
                    compute_delay: bool = False) -> Controller:  # fmt: skip
    """Build the controller ``kind`` (P, PI, PD, PID or FSF) for ``plant`` (its actuator
    limit the one ``anti_windup`` acts against), run ``every`` simulation steps, with one
    sample of computation delay if ``compute_delay`` (:class:`SampledController`; every
    step and no delay: the law itself)."""
    law = _make_law(kind, plant, derivative_filter_tau, anti_windup)
    if every == 1 and not compute_delay:
        return law
    return SampledController(law, every, compute_delay=compute_delay)


def _make_law(kind: str, plant, derivative_filter_tau: float, anti_windup: str) -> Controller:
    kind = kind.upper()
    if kind == "FSF":
        from acjax._lqr import rest_point

        state, u = rest_point(plant)
        return FSFController(signs=tuple(plant.fsf_signs), rest_state=state, rest_input=u)
    if kind in _PID_PARAMS:
        return PIDController(kind=kind, derivative_filter_tau=float(derivative_filter_tau),
                             anti_windup=anti_windup, u_max=float(plant.u_max))
    raise ValueError(f"unknown controller {kind!r}; valid: {', '.join(CONTROLLER_KINDS)}")
