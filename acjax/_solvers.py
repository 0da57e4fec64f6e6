"""Zero-order-hold integrators of a plant over one control interval: :class:`Euler` (the
paper's), :class:`RK4` and :class:`Tsit5` (diffrax, adaptive). Chosen by name only at the
CLI and YAML edge (:func:`solver_named`)."""

from __future__ import annotations

import abc
from collections.abc import Callable
from typing import ClassVar, final

import diffrax
import equinox as eqx
import jax.numpy as jnp
from jax import Array

from acjax._options import by_name
from plants import Plant

#: A plant state as a tuple of its components (scalars for one trajectory).
State = tuple[Array, ...]
#: ``(t, x, u, params, dt) -> (x_next, ok)``
StepFn = Callable[[Array, State, Array, Array, Array], tuple[State, Array]]


def to_state(x: Array) -> State:
    """Split a state vector into its components (the simulator's carry)."""
    return tuple(x[i] for i in range(x.shape[-1]))


def component_field(plant: Plant) -> Callable[[Array, State, Array, Array], State]:
    """The plant's vector field on component tuples.

    Why tuples: batched over samples, a tuple carry is one contiguous [N] vector per state
    component, and XLA fuses each step into loops it vectorises across samples; a stacked
    [N, n] state makes it evaluate the whole right-hand side once per component, in a scalar
    loop. The plant's field keeps its array signature: the stack and the slices cancel out
    in XLA's simplifier.
    """
    f = plant.vector_field

    def field(t: Array, x: State, u: Array, p: Array) -> State:
        return to_state(f(t, jnp.stack(x), u, p))

    return field


def _axpy(x: State, a: Array, k: State) -> State:
    return tuple(xi + a * ki for xi, ki in zip(x, k, strict=True))


class Solver(eqx.Module):
    """An integrator over one zero-order-hold interval. Static: part of the simulator's
    compiled configuration (changing gains or scenarios never recompiles)."""

    name: ClassVar[str]

    @abc.abstractmethod
    def step(self, plant: Plant) -> StepFn:
        """One interval on a component-tuple state (:func:`to_state`)."""


@final
class Euler(Solver):
    """Forward Euler, one step per interval (the paper's simulator)."""

    name: ClassVar[str] = "euler"

    def step(self, plant: Plant) -> StepFn:
        f = component_field(plant)

        def euler(t, x, u, p, dt):
            return _axpy(x, dt, f(t, x, u, p)), jnp.asarray(True)

        return euler


@final
class RK4(Solver):
    """Classical fourth-order Runge-Kutta, one step per interval."""

    name: ClassVar[str] = "rk4"

    def step(self, plant: Plant) -> StepFn:
        f = component_field(plant)

        def rk4(t, x, u, p, dt):
            k1 = f(t, x, u, p)
            k2 = f(t + dt / 2, _axpy(x, dt / 2, k1), u, p)
            k3 = f(t + dt / 2, _axpy(x, dt / 2, k2), u, p)
            k4 = f(t + dt, _axpy(x, dt, k3), u, p)
            slope = tuple(
                (a + 2 * b + 2 * c + d) for a, b, c, d in zip(k1, k2, k3, k4, strict=True)
            )
            return _axpy(x, dt / 6, slope), jnp.asarray(True)

        return rk4


@final
class Tsit5(Solver):
    """diffrax's adaptive Tsit5 within each interval (the reference); ``ok`` is False where
    the step-size controller ran out of ``max_steps``."""

    name: ClassVar[str] = "tsit5"
    rtol: float = eqx.field(default=1e-10, static=True)
    atol: float = eqx.field(default=1e-12, static=True)
    max_steps: int = eqx.field(default=4096, static=True)

    def step(self, plant: Plant) -> StepFn:
        vf = plant.vector_field
        term = diffrax.ODETerm(lambda t, y, args: vf(t, y, args[0], args[1]))
        controller = diffrax.PIDController(rtol=self.rtol, atol=self.atol)
        max_steps = self.max_steps

        def tsit5(t, x, u, p, dt):
            sol = diffrax.diffeqsolve(
                term,
                diffrax.Tsit5(),
                t0=t,
                t1=t + dt,
                dt0=dt,
                y0=jnp.stack(x),
                args=(u, p),
                stepsize_controller=controller,
                saveat=diffrax.SaveAt(t1=True),
                max_steps=max_steps,
                throw=False,
            )
            return to_state(sol.ys[-1]), sol.result == diffrax.RESULTS.successful

        return tsit5


#: The solvers by the names the CLI and YAML use.
SOLVERS: dict[str, Solver] = {"euler": Euler(), "rk4": RK4(), "tsit5": Tsit5()}


def make_step(plant: Plant, solver: Solver | str) -> StepFn:
    """One zero-order-hold step ``(t, x, u, params, dt) -> (x_next, ok)`` of ``solver`` (an
    object, or its name) on a component-tuple state (:func:`to_state`)."""
    return solver_named(solver).step(plant)


def solver_named(solver: str | Solver) -> Solver:
    """A solver object from its name (an object is returned as it is)."""
    return by_name(SOLVERS, solver, Solver, "solver")
