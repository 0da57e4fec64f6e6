"""LQR baselines: linearise the simulator's own vector field with ``jax.jacfwd``, solve the
Riccati equation (scipy), and check optimality by autodiff of the LQ cost."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg

from acjax._config import require_x64
from acjax._errors import AcjaxError, ConfigError
from acjax._solvers import RK4, Solver, make_step, to_state
from plants import Plant

#: The paper's weights (Tables 2-4); the DC motor's are our choice.
DEFAULT_WEIGHTS: dict[str, tuple[tuple[float, ...], float]] = {
    "ball_beam": ((100.0, 100.0, 10.0, 10.0), 1.0),
    "inverted_pendulum": ((10.0, 0.0), 0.1),
    "double_pendulum": ((1.0, 1.0, 10.0, 10.0), 10.0),
    "dc_motor": ((0.0, 0.0, 10.0), 0.01),
}
#: The Riccati gain fails the gradient check beyond these figures.
MAX_GRAD_NORM_REL = 1e-6
MIN_HESSIAN_EIG = 0.0


class OptimalityError(AcjaxError):
    """The Riccati gain is not a stationary, strictly convex point of the LQ cost."""


def linearize(plant: Plant, params=None) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of ``plant.vector_field`` at the origin, by forward-mode autodiff."""
    p = plant.params_array() if params is None else jnp.asarray(params)
    a, b = _jacobians(plant, p)
    return np.asarray(a), np.asarray(b).reshape(-1, 1)


@eqx.filter_jit
def _jacobians(plant: Plant, p: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Compiled once per plant (its arrays traced, the rest static): eager ``jacfwd``
    re-traces the vector field on every call, 10-130 ms a plant, and a run linearises
    for its certificates, ranges and references."""
    x0, u0 = jnp.zeros(plant.n_states), jnp.asarray(0.0)
    a = jax.jacfwd(lambda x: plant.vector_field(0.0, x, u0, p))(x0)
    b = jax.jacfwd(lambda u: plant.vector_field(0.0, x0, u, p))(u0)
    return a, b


@functools.lru_cache(maxsize=64)
def rest_point(plant: Plant) -> tuple[tuple[float, ...], float]:
    """The state and the input that hold ``plant``'s output at 1 at rest, by its
    linearisation at the origin: ``A x + B u = 0``, ``x_out = 1`` (exact for a linear plant);
    ``((), 0.0)`` where no unique one exists or the plant cannot be linearised there. (In
    the process's precision: call :func:`acjax.configure` first for float64.)"""
    try:
        a, b = linearize(plant)
    except Exception:  # noqa: BLE001  a vector field jax cannot differentiate: no rest
        return (), 0.0
    n = a.shape[0]
    m = np.zeros((n + 1, n + 1))
    m[:n, :n], m[:n, n:], m[n, plant.output_index] = a, b, 1.0
    rhs = np.zeros(n + 1)
    rhs[n] = 1.0
    if not np.all(np.isfinite(m)) or np.linalg.matrix_rank(m) < n + 1:
        return (), 0.0
    solution = np.linalg.solve(m, rhs)
    return tuple(float(v) for v in solution[:n]), float(solution[n])


def lyapunov_cost(k: jax.Array, a, b, q, r, sigma0) -> jax.Array:
    """J(k) = tr(P_k Sigma0), P_k solving (A - Bk)^T P + P (A - Bk) + Q + k^T R k = 0.

    Solved as a Kronecker linear system so that jax.grad / jax.hessian go through it.
    """
    n = a.shape[0]
    ac = a - b @ k[None, :]
    eye = jnp.eye(n)
    lhs = jnp.kron(eye, ac.T) + jnp.kron(ac.T, eye)
    rhs = -(q + r * jnp.outer(k, k)).reshape(-1, order="F")
    p = jnp.linalg.solve(lhs, rhs).reshape(n, n, order="F")
    return jnp.trace(p @ sigma0)


def simulated_cost(
    plant: Plant, k, q, r, x0, n_steps: int, dt: float, solver: Solver | str = RK4()
):
    """Finite-horizon sum of x^T Q x + r u^2 (times dt) through the simulator's step with
    saturation, from ``x0``; differentiable in ``k``."""
    step = make_step(plant, solver)
    p = plant.params_array()
    u_max = plant.u_max

    def body(state, kk):
        x = jnp.stack(state)
        u = jnp.clip(-jnp.dot(k, x), -u_max, u_max)
        cost = (x @ q @ x + r * u * u) * dt
        state_next, _ = step(kk * dt, state, u, p, dt)
        return state_next, cost

    _, costs = jax.lax.scan(body, to_state(jnp.asarray(x0)), jnp.arange(n_steps))
    return jnp.sum(costs)


@jax.jit
def _lq_checks(k, a, b, q, r):
    """J, dJ/dk and d2J/dk2 at ``k`` (Sigma0 = I); compiled once per state dimension."""

    def cost(kk):
        return lyapunov_cost(kk, a, b, q, r, jnp.eye(a.shape[0]))

    return cost(k), jax.grad(cost)(k), jax.hessian(cost)(k)


@functools.lru_cache(maxsize=32)
def _simulated_value_and_grad(plant: Plant, n_steps: int):
    def cost(k, q, r, x0):
        return simulated_cost(plant, k, q, r, x0, n_steps, plant.dt)

    return jax.jit(jax.value_and_grad(cost))


@dataclass(frozen=True)
class LQRResult:
    """The LQR baseline: the weights, the Riccati gain ``k`` (u = -k x) and its gains in the
    plant's FSF convention, the closed-loop eigenvalues, and the autodiff check of the LQ
    cost (its value, relative gradient norm and the Hessian's smallest eigenvalue; the
    simulated cost's relative gradient norm through the nonlinear plant)."""
    plant: str
    q: tuple[float, ...]
    r: float
    k: np.ndarray  # u = -k x
    gains: dict[str, float]  # in the plant's FSF convention (positive magnitudes)
    closed_loop_eigenvalues: np.ndarray
    cost: float
    grad_norm_rel: float
    hessian_min_eig: float
    sim_grad_norm_rel: float

    def to_json(self) -> dict:
        return {
            "plant": self.plant,
            "Q": list(self.q),
            "R": self.r,
            "K": self.gains,
            "closed_loop_eigenvalues": [
                {"re": float(e.real), "im": float(e.imag)} for e in self.closed_loop_eigenvalues
            ],
            "gradient_check": {
                "grad_norm_rel": self.grad_norm_rel,
                "hessian_min_eig": self.hessian_min_eig,
                "lq_cost": self.cost,
                "simulated_cost_grad_norm_rel": self.sim_grad_norm_rel,
            },
        }


def lqr(plant: Plant, q=None, r: float | None = None, *, check: bool = True) -> LQRResult:
    """The LQR gain of ``plant`` for diag(q), r, checked by autodiff (raises if it fails)."""
    require_x64("float64")
    dq, dr = DEFAULT_WEIGHTS.get(plant.name, ((1.0,) * plant.n_states, 1.0))
    q = tuple(float(v) for v in (dq if q is None else q))
    r = float(dr if r is None else r)
    if len(q) != plant.n_states:
        raise ConfigError(f"--Q needs {plant.n_states} diagonal entries for {plant.name}")
    if r <= 0 or min(q) < 0:
        raise ConfigError("Q must be >= 0 and R > 0")
    a, b = linearize(plant)
    qm = np.diag(q)
    try:
        p = scipy.linalg.solve_continuous_are(a, b, qm, np.array([[r]]))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ConfigError(f"no stabilising LQR solution for {plant.name}: {exc}") from None
    k = (b.T @ p / r).ravel()
    eig = np.linalg.eigvals(a - b @ k[None, :])
    signs = np.asarray(plant.fsf_signs)
    gains = {f"K{i + 1}": float(v) for i, v in enumerate(k / signs)}

    kj = jnp.asarray(k)
    cost, grad, hess = (
        np.asarray(v)
        for v in _lq_checks(kj, jnp.asarray(a), jnp.asarray(b), jnp.asarray(qm), jnp.asarray(r))
    )
    cost = float(cost)
    grad_norm_rel = float(np.linalg.norm(grad) * max(np.linalg.norm(k), 1.0) / abs(cost))
    hess_min = float(np.min(np.linalg.eigvalsh(0.5 * (hess + hess.T))))

    n_steps = int(round(plant.horizon / plant.dt))
    sim_cost, sim_grad = _simulated_value_and_grad(plant, n_steps)(
        kj, jnp.asarray(qm), jnp.asarray(r), jnp.asarray(plant.x0)
    )
    sim_rel = float(
        np.linalg.norm(np.asarray(sim_grad))
        * max(np.linalg.norm(k), 1.0)
        / max(abs(float(sim_cost)), 1e-300)
    )
    result = LQRResult(plant.name, q, r, k, gains, eig, cost, grad_norm_rel, hess_min, sim_rel)
    if check and not (grad_norm_rel <= MAX_GRAD_NORM_REL and hess_min > MIN_HESSIAN_EIG):
        raise OptimalityError(
            f"LQR gain for {plant.name} fails the gradient check: |grad J| |K| / J = "
            f"{grad_norm_rel:.3g} (limit {MAX_GRAD_NORM_REL:g}), min Hessian eigenvalue "
            f"{hess_min:.3g} (must be > 0)"
        )
    return result
