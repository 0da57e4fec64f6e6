"""Certified lower bounds on a Monte Carlo's mean MSE, for a plant whose simulated step is
affine in its state and input: on each sample, with its initial state, parameters and noise
known in advance, the best input within +-u_max is a convex quadratic program, solved for
every sample at once by a barrier method with exact (Riccati) Newton steps, and by Clarabel
where that leaves a gap; weak duality turns the solver's answer into a bound that no causal
controller beats on that sample, whatever the solver's accuracy.

The program is the one the limit search (:mod:`acjax.limits`) attacks by gradients: the
input applied to the plant (after the actuator's disturbance and saturation) is any
sequence within +-u_max, held over each step, and the error is the simulator's own,
``target - (y + noise)``, over every step of the horizon. A controller under which every
sample survives has exactly that error on each sample, so its mean MSE is at least the mean
of the samples' bounds. A controller under which a sample fails has an infinite settling
time there, so a spec that bounds the mean settling time rules it out."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from acjax._errors import ConfigError
from acjax._limit import OpenLoopInput, without_disturbance
from acjax._montecarlo import MonteCarloOptions
from acjax._scenario import Scenario
from acjax._simulate import ScenarioArrays, batch_simulator
from acjax._solvers import make_step

#: The bound given up for round-off: this fraction of the size of the terms it sums
ROUND_OFF = 1e-9
#: Clarabel's stopping tolerances (the bound does not rely on them)
SOLVER_TOLERANCE = 1e-10
#: The batched barrier method's Newton steps, and its barrier weight's first and last value
#: (on the central path the last leaves the input within 2 T mu of the optimum's MSE; one
#: Newton step per weight stays near it, and the duality gap checks each sample)
BARRIER_STEPS = 60
BARRIER_MU = (1e-2, 1e-13)
#: Step lengths tried along each Newton direction (of the longest that stays inside)
LINE_SEARCH = (1.0, 0.5, 0.25, 0.1, 0.03, 0.0)
#: A sample whose duality gap after the barrier method exceeds this fraction of its MSE (or
#: of 1e-3) is solved again by Clarabel ...
BARRIER_GAP = 1e-7
#: ... and one whose gap after Clarabel still exceeds this fraction is not solved: its input
#: is no optimum (the bound still holds)
OPTIMUM_GAP = 1e-5
#: MSEs below this are judged against it (a gap relative to zero means nothing)
GAP_FLOOR = 1e-3
#: What a verdict says of the bound
NOTE = "certified lower bound (weak duality of the clairvoyant input's quadratic program)"


@dataclass(frozen=True)
class MSEBound:
    """Per sample: ``bound`` (certified: at most the MSE of any input within the limit),
    ``primal`` (the MSE of the solver's input ``inputs``, [N, T], an input some controller
    could apply) and their difference, the duality ``gap``."""

    bound: np.ndarray
    primal: np.ndarray
    inputs: np.ndarray | None = None

    @property
    def mean(self) -> float:
        """The certified lower bound on the mean MSE over the samples."""
        return float(np.mean(self.bound))

    @property
    def solved(self) -> bool:
        """Whether every sample's input is the optimum within ``OPTIMUM_GAP`` of its MSE."""
        gaps = self.primal - self.bound
        return bool(np.all(gaps <= OPTIMUM_GAP * np.maximum(self.primal, GAP_FLOOR)))

    @property
    def gap(self) -> float:
        """The mean primal value minus :attr:`mean`: how far the bound may be below the true
        optimum."""
        return float(np.mean(self.primal) - self.mean)

    def to_json(self) -> dict:
        return {"mse_lower_bound": self.mean, "primal": float(np.mean(self.primal)),
                "gap": self.gap, "samples": int(self.bound.size), "note": NOTE}  # fmt: skip


#: Primitives linear in every operand (structure: slices, stacks, sums)
_LINEAR = frozenset({
    "add", "sub", "neg", "slice", "squeeze", "stack", "unstack", "reshape", "broadcast_in_dim",
    "concatenate", "copy", "copy_p", "reduce_sum", "transpose", "expand_dims", "pad", "add_any",
    "real", "imag",
})  # fmt: skip
#: Primitives whose sub-program runs once, so that it is read like the caller's own (a loop,
#: a cond or a while is none of them: it is refused)
_CALLS = frozenset({"jit", "pjit", "closed_call", "core_call", "custom_jvp_call",
                    "custom_vjp_call", "custom_vjp_call_jaxpr", "remat", "checkpoint"})
#: Primitives linear in each operand when only one of them varies
_BILINEAR = frozenset({"mul", "dot_general"})


def _affine_outputs(jaxpr, varying: list[bool]) -> list[bool] | None:
    """Which outputs of ``jaxpr`` vary with its inputs marked ``varying``, or None where an
    operation on a varying value is not linear in it (an unknown one counts as not)."""
    from jax.extend.core import Literal

    live = {v for v, on in zip(jaxpr.invars, varying, strict=True) if on}
    for eqn in jaxpr.eqns:
        moving = [not isinstance(v, Literal) and v in live for v in eqn.invars]
        if not any(moving):
            continue
        name = eqn.primitive.name
        if name in _CALLS:
            inner = eqn.params.get("jaxpr") or eqn.params.get("call_jaxpr")
            if inner is None:
                return None
            outs = _affine_outputs(getattr(inner, "jaxpr", inner), moving)
            if outs is None:
                return None
            live |= {v for v, on in zip(eqn.outvars, outs, strict=True) if on}
            continue
        if name == "select_n":  # linear in the cases, not in the predicate
            linear = not moving[0]
        elif name == "dynamic_slice":  # linear in the operand, not in the indices
            linear = not any(moving[1:])
        elif name == "convert_element_type":  # to a float, not to an integer or a boolean
            linear = jnp.issubdtype(eqn.params["new_dtype"], jnp.inexact)
        else:
            linear = (name in _LINEAR or (name in _BILINEAR and sum(moving) == 1)
                      or (name == "div" and moving == [True, False]))  # fmt: skip
        if not linear:
            return None
        live |= set(eqn.outvars)
    return [not isinstance(v, Literal) and v in live for v in jaxpr.outvars]


@functools.lru_cache(maxsize=64)
def is_affine(plant, solver) -> bool:
    """Whether one simulated step of ``plant`` under ``solver`` is affine in its state and
    input, checked exactly on the traced program: every operation that touches (x, u) is
    linear in it (sums, slices, products and quotients by values free of x and u, ...).
    Traced once per plant and solver in a process (every run of a sweep asks it)."""
    step = make_step(plant, solver)
    n = plant.n_states
    params = plant.params_array()

    def next_state(x, u):
        return jnp.stack(step(0.0, tuple(x[i] for i in range(n)), u, params, 0.01)[0])

    closed = jax.make_jaxpr(next_state)(jnp.zeros(n, jnp.float64), jnp.zeros((), jnp.float64))
    return _affine_outputs(closed.jaxpr, [True, True]) is not None


@functools.lru_cache(maxsize=16)
def _programs(plant, solver, n_steps: int):
    """Compiled, for one plant, solver and horizon, each over a batch of samples: each step's
    affine map (A_k, B_k, w_k) on a sample's parameters, and the MSE of an input with its
    dual bound (from the errors e(u) and their adjoint)."""
    step = make_step(plant, solver)
    n, out = plant.n_states, plant.output_index

    def next_state(t, x, u, p, dt):
        return jnp.stack(step(t, tuple(x[i] for i in range(n)), u, p, dt)[0])

    def maps(p, dt):
        t = jnp.arange(n_steps, dtype=jnp.float64) * dt
        zero_x, zero_u = jnp.zeros(n, jnp.float64), jnp.zeros((), jnp.float64)

        def at(tk):
            a = jax.jacfwd(next_state, argnums=1)(tk, zero_x, zero_u, p, dt)
            b = jax.jacfwd(next_state, argnums=2)(tk, zero_x, zero_u, p, dt)
            return a, b, next_state(tk, zero_x, zero_u, p, dt)

        return jax.vmap(at)(t)

    def errors(u, x0, p, noise, sigma, dt, target):
        def body(x, inputs):
            k, u_k, n_k = inputs
            e = target - (x[out] + sigma * n_k)
            return next_state(k * dt, x, u_k, p, dt), e

        ks = jnp.arange(n_steps, dtype=jnp.float64)
        return jax.lax.scan(body, x0, (ks, u, noise))[1]

    def certify(u, x0, p, noise, sigma, dt, target, u_max):
        """The MSE of ``u`` and the dual bound at v = 2 e(u) / T."""
        e_u = errors(u, x0, p, noise, sigma, dt, target)
        c, adjoint = jax.vjp(lambda a: errors(a, x0, p, noise, sigma, dt, target),
                             jnp.zeros_like(u))  # fmt: skip
        v = 2.0 * e_u / n_steps
        (mv,) = adjoint(v)  # M^T v: the errors are affine in u
        terms = (jnp.dot(v, c), n_steps / 4.0 * jnp.dot(v, v), u_max * jnp.sum(jnp.abs(mv)))
        dual = terms[0] - terms[1] - terms[2]
        size = jnp.abs(terms[0]) + terms[1] + terms[2]
        return jnp.mean(e_u * e_u), dual - ROUND_OFF * size

    per_sample = (0, 0, 0, 0, None, None, None, None)  # u, x0, p and noise; the rest shared
    return (jax.jit(jax.vmap(maps, in_axes=(0, None))),
            jax.jit(jax.vmap(certify, in_axes=per_sample)))  # fmt: skip


def _solve(a, b, w, x0, noise, sigma, target, u_max, out: int) -> np.ndarray:
    """Clarabel's input for one sample: min (1/T) sum_k (x_k[out] + sigma n_k - target)^2
    over u_0..u_{T-1} within +-u_max and x_1..x_{T-1}, with x_{k+1} = A_k x_k + B_k u_k + w_k."""
    import clarabel
    from scipy import sparse

    t_steps, n = a.shape[0], a.shape[1]
    n_x = (t_steps - 1) * n  # x_1 .. x_{T-1}
    n_z = t_steps + n_x
    d = sigma * noise - target  # the error's offset: e_k = -(x_k[out] + d_k)
    out_cols = t_steps + np.arange(t_steps - 1) * n + out
    p_mat = sparse.csc_matrix((np.full(t_steps - 1, 2.0 / t_steps), (out_cols, out_cols)),
                              shape=(n_z, n_z))  # fmt: skip
    q = np.zeros(n_z)
    q[out_cols] = 2.0 * d[1:] / t_steps
    # x_{k+1} - A_k x_k - B_k u_k = w_k, k = 0 .. T-2, row k n + i (x_0 given: on the right)
    k, i, j = np.meshgrid(np.arange(t_steps - 1), np.arange(n), np.arange(n), indexing="ij")
    x_col = t_steps + np.arange(n_x).reshape(t_steps - 1, n)  # the column of x_{k+1}
    rows = np.concatenate([x_col.ravel() - t_steps, (k[:, :, 0] * n + i[:, :, 0]).ravel(),
                           (k[1:] * n + i[1:]).ravel()])  # fmt: skip
    cols = np.concatenate([x_col.ravel(), k[:, :, 0].ravel(),
                           (t_steps + (k[1:] - 1) * n + j[1:]).ravel()])  # fmt: skip
    vals = np.concatenate([np.ones(n_x), -b[:-1].ravel(), -a[1:-1].ravel()])
    rhs = w[:-1].reshape(-1).copy()
    if t_steps > 1:  # one step: no state variable, nothing to constrain
        rhs[:n] += a[0] @ x0
    dynamics = sparse.csc_matrix((vals, (rows, cols)), shape=(n_x, n_z))
    box = sparse.hstack([sparse.identity(t_steps), sparse.csc_matrix((t_steps, n_x))])
    constraints = sparse.vstack([dynamics, box, -box]).tocsc()
    limits = np.concatenate([rhs, np.full(2 * t_steps, u_max)])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = SOLVER_TOLERANCE
    cones = [clarabel.ZeroConeT(n_x), clarabel.NonnegativeConeT(2 * t_steps)]
    solution = clarabel.DefaultSolver(sparse.triu(p_mat).tocsc(), q, constraints, limits,
                                      cones, settings).solve()  # fmt: skip
    # any input within the box gives a valid dual point: a failed solve costs tightness only
    u = np.nan_to_num(np.asarray(solution.x[:t_steps], float), nan=0.0)
    return np.clip(u, -u_max, u_max)


@functools.lru_cache(maxsize=16)
def _barrier(out: int):
    """Compiled: the inputs [N, T] of every sample at once, by a barrier method whose Newton
    steps are exact (a Riccati recursion: the program is a linear-quadratic one)."""

    def rollout(v, a, bu, w, x0):
        def body(x, inputs):
            a_k, b_k, w_k, v_k = inputs
            return jnp.sum(a_k * x[None, :], axis=1) + b_k * v_k + w_k, x
        return jax.lax.scan(body, x0, (a, bu, w, v))[1]  # x_0 .. x_{T-1}

    def newton(v, x, mu, a, bu, w, d):
        """One Newton step from ``v`` with its trajectory ``x`` (:func:`rollout`): the new
        input and its trajectory, the old one moved along the step (it is affine in v)."""
        t_steps, n = a.shape[0], a.shape[1]
        e = x[:, out] + d
        # the cost (1/T) sum_k e_k^2 on the state (P_0, p_0 are never used: x_0 is fixed)
        pick = jnp.zeros(n).at[out].set(1.0)
        qxx = (2.0 / t_steps) * jnp.outer(pick, pick)
        qx = (2.0 / t_steps) * e[:, None] * pick[None, :]
        inside = (1.0 - v) * (1.0 + v)  # 1 - v^2 without the cancellation near |v| = 1
        g = mu * 2.0 * v / inside
        h = mu * 2.0 * (1.0 + v * v) / inside**2

        def back(carry, inputs):
            p_mat, p_vec = carry
            a_k, b_k, qx_k, g_k, h_k = inputs
            pb = jnp.sum(p_mat * b_k[None, :], axis=1)  # P b
            pa = jnp.sum(p_mat[:, :, None] * a_k[None, :, :], axis=1)  # P A
            quu = h_k + jnp.sum(b_k * pb)
            qux = jnp.sum(b_k[:, None] * pa, axis=0)  # b' P A
            qu = g_k + jnp.sum(b_k * p_vec)
            gain, feed = -qux / quu, -qu / quu
            apa = jnp.sum(a_k[:, :, None] * pa[:, None, :], axis=0)  # A' P A
            p_new = qxx + apa - qux[:, None] * qux[None, :] / quu
            p_vec_new = qx_k + jnp.sum(a_k * p_vec[:, None], axis=0) - qux * qu / quu
            return (0.5 * (p_new + p_new.T), p_vec_new), (gain, feed)

        _, (gains, feeds) = jax.lax.scan(back, (jnp.zeros((n, n)), jnp.zeros(n)),
                                         (a, bu, qx, g, h), reverse=True)  # fmt: skip

        def forward(dx, inputs):
            a_k, b_k, gain_k, feed_k = inputs
            dv = feed_k + jnp.sum(gain_k * dx)
            return jnp.sum(a_k * dx[None, :], axis=1) + b_k * dv, (dv, dx)

        dv, dx = jax.lax.scan(forward, jnp.zeros(n), (a, bu, gains, feeds))[1]
        de = dx[:, out]
        # the longest step that keeps every |v| < 1, shortened to stay off the boundary
        room = jnp.where(dv > 0, (1.0 - v) / jnp.where(dv > 0, dv, 1.0),
                         jnp.where(dv < 0, (-1.0 - v) / jnp.where(dv < 0, dv, -1.0), jnp.inf))
        longest = jnp.minimum(1.0, 0.99 * jnp.min(room))
        steps = longest * jnp.asarray(LINE_SEARCH)

        # the errors are affine in v: along the step they are e + s de (the k = 0 one is x_0's)
        def merit(s):
            moved = e[1:] + s * de[1:]
            z = v + s * dv
            return jnp.sum(moved * moved) / t_steps - mu * jnp.sum(jnp.log1p(-z) + jnp.log1p(z))

        values = jax.vmap(merit)(steps)
        values = jnp.where(jnp.isfinite(values), values, jnp.inf)
        step = steps[jnp.argmin(values)]
        return v + step * dv, x + step * dx

    @jax.jit
    def solve(a, bu, w, x0, d):
        final = BARRIER_STEPS // 6  # Newton steps at the last weight, to converge on it
        mus = jnp.geomspace(*BARRIER_MU, BARRIER_STEPS - final)
        mus = jnp.concatenate([mus, jnp.full(final, BARRIER_MU[1])])

        def one(a_j, bu_j, w_j, x0_j, d_j):
            def body(carry, mu):
                return newton(*carry, mu, a_j, bu_j, w_j, d_j), None
            v = jnp.zeros(a_j.shape[0])
            return jax.lax.scan(body, (v, rollout(v, a_j, bu_j, w_j, x0_j)), mus)[0][0]

        return jax.vmap(one)(a, bu, w, x0, d)

    return solve


def mse_lower_bound(plant, scenario: Scenario, options: MonteCarloOptions) -> MSEBound:
    """The certified lower bound, per sample of the Monte Carlo ``options`` of ``scenario``,
    on the MSE of every input within +-u_max; a ConfigError where the plant's step is not
    affine (:func:`is_affine`) or it has no finite actuator limit."""
    solver = options.solver_for(scenario)
    if options.dtype != "float64":
        raise ConfigError("the certified MSE bound is computed in float64, on the draws of a "
                          f"float64 Monte Carlo: options.dtype is {options.dtype}")  # fmt: skip
    if not np.isfinite(plant.u_max):
        raise ConfigError(f"{plant.name} has no actuator limit: no input bound applies")
    if not is_affine(plant, solver):
        raise ConfigError(f"{plant.name}'s simulated step is not affine in its state and input: "
                          "no certified MSE bound (its best input found is no bound)")  # fmt: skip
    dt = scenario.dt or plant.dt
    n_steps = int(round((scenario.horizon or plant.horizon) / dt))
    quiet = without_disturbance(scenario)
    sim = batch_simulator(plant, OpenLoopInput(n_steps), solver=solver, profile=options.profile,
                          n_steps=n_steps, n_samples=options.samples)  # fmt: skip
    x0s, params, noise, _ = sim.draws(ScenarioArrays.from_scenario(quiet), options.seed,
                                      np.float64)  # fmt: skip
    x0s, params = np.asarray(x0s, float).T, np.asarray(params, float).T
    noise_out = np.asarray(noise, float)[:, plant.output_index, :].T
    sigma, target, u_max = float(quiet.randomness_level), float(quiet.reference), plant.u_max
    maps, certify = _programs(plant, solver, n_steps)
    # samples of the same draws are one program
    keys = [np.concatenate([x0, p, nz]).tobytes()
            for x0, p, nz in zip(x0s, params, noise_out, strict=True)]  # fmt: skip
    representative: dict[bytes, int] = {}
    for j, key in enumerate(keys):
        representative.setdefault(key, j)
    first = np.asarray(list(representative.values()))
    a, b, w = (np.asarray(m, float) for m in maps(jnp.asarray(params[first]), dt))
    out = plant.output_index
    v = _barrier(out)(jnp.asarray(a), jnp.asarray(b * u_max), jnp.asarray(w),
                      jnp.asarray(x0s[first]), jnp.asarray(sigma * noise_out[first] - target))
    samples = (x0s[first], params[first], noise_out[first])

    def certified(u: np.ndarray, rows) -> tuple[np.ndarray, np.ndarray]:
        f, d = certify(jnp.asarray(u), *(jnp.asarray(s[rows]) for s in samples), sigma, dt,
                       target, u_max)  # fmt: skip
        return np.array(f, float), np.array(d, float)  # writable copies

    u = np.clip(np.nan_to_num(np.array(v, float) * u_max, nan=0.0), -u_max, u_max)
    f, d = certified(u, slice(None))
    for i in np.flatnonzero(~(f - d <= BARRIER_GAP * np.maximum(f, GAP_FLOOR))):
        j = first[i]  # not converged: the general solver
        u[i] = _solve(a[i], b[i], w[i], x0s[j], noise_out[j], sigma, target, u_max, out)
        f_i, d_i = certified(u[i : i + 1], slice(i, i + 1))
        f[i], d[i] = f_i[0], d_i[0]
    solved = {keys[j]: (float(f[i]), float(min(d[i], f[i])), u[i]) for i, j in enumerate(first)}
    bound, primal = np.empty(len(x0s)), np.empty(len(x0s))
    inputs = np.empty((len(x0s), n_steps))
    for j, key in enumerate(keys):
        primal[j], bound[j], inputs[j] = solved[key]
    return MSEBound(bound=bound, primal=primal, inputs=inputs)
