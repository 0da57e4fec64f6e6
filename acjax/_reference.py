"""Plain NumPy twins of the plants and of a forward-Euler Monte Carlo loop: the "typical
research script" the benchmark measures against (and the tests check for equal numbers)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from acjax._metrics import PAPER_SETTLING_BAND


def dc_motor(x, u, p):
    km, r, ind, j, b = p
    return np.array([(u - r * x[0] - km * x[1]) / ind, (km * x[0] - b * x[1]) / j, x[1]])


def ball_beam(x, u, p):
    g, radius, m, j, _b = p
    gain = m * radius**2 / (m * radius**2 + j)
    return np.array([x[1], gain * (x[0] * x[3] ** 2 - g * math.sin(x[2])), x[3], u])


def inverted_pendulum(x, u, p):
    m, length, g, b = p
    return np.array([x[1], (u + length * g * m * math.sin(x[0]) - b * x[1]) / (length**2 * m)])


def double_pendulum(x, u, p):
    m1, m2, l1, l2, g = p
    th1, th2, w1, w2 = x
    d = th1 - th2
    c, s = math.cos(d), math.sin(d)
    a11, a12, a22 = (m1 + m2) * l1**2, m2 * l1 * l2 * c, m2 * l2**2
    r1 = u + (m1 + m2) * g * l1 * math.sin(th1) - m2 * l1 * l2 * w2**2 * s
    r2 = m2 * g * l2 * math.sin(th2) + m2 * l1 * l2 * w1**2 * s
    det = a11 * a22 - a12 * a12
    return np.array([w1, w2, (a22 * r1 - a12 * r2) / det, (a11 * r2 - a12 * r1) / det])


VECTOR_FIELDS: dict[str, Callable] = {
    "dc_motor": dc_motor,
    "ball_beam": ball_beam,
    "inverted_pendulum": inverted_pendulum,
    "double_pendulum": double_pendulum,
}


def fsf_command(signs, gains, x_meas) -> float:
    return -float(np.sum(np.asarray(signs) * gains * x_meas))


def numpy_euler_monte_carlo(plant, gains, scenario, n_samples: int, seed: int = 0) -> dict:
    """FSF closed loop, one Python loop per sample, forward Euler, paper-profile MSE/Ts/OS."""
    field = VECTOR_FIELDS[plant.name]
    rng = np.random.default_rng(seed)
    dt = scenario.dt or plant.dt
    n = int(round((scenario.horizon or plant.horizon) / dt))
    bounds = np.asarray(plant.failure_bounds)
    mask = np.array([name in plant.uncertain_params for name in plant.param_names], float)
    lo, hi = scenario.initial_condition_range
    mse, ts, os_ = np.empty(n_samples), np.empty(n_samples), np.empty(n_samples)
    for s in range(n_samples):
        x = np.array(plant.x0, dtype=float)
        x[plant.output_index] = rng.uniform(lo, hi)
        p = np.asarray(plant.nominal_params) * (
            1 + scenario.param_uncertainty * mask * rng.uniform(-1, 1, len(mask))
        )
        errors = []
        for k in range(n):
            x_meas = x + scenario.randomness_level * rng.standard_normal(plant.n_states)
            errors.append(-x_meas[plant.output_index])
            u = fsf_command(plant.fsf_signs, gains, x_meas)
            u += scenario.disturbance_level * math.sin(2 * math.pi * 5.0 * k * dt)
            u = min(max(u, -plant.u_max), plant.u_max)
            x = x + dt * field(x, u, p)
            if np.any(np.abs(x) > bounds):
                break
        e = np.asarray(errors)
        scale = abs(e[0]) if abs(e[0]) > 1e-9 else 1.0
        outside = np.nonzero(np.abs(e) > PAPER_SETTLING_BAND * scale)[0]
        last = outside[-1] + 1 if outside.size else 0
        mse[s] = np.mean(e**2)
        ts[s] = last * dt if last < len(e) else math.inf
        os_[s] = max(0.0, float(np.max(-np.sign(e[0]) * e))) / scale * 100
    return {"mse": mse, "settling_time": ts, "overshoot": os_}


def solve_ivp_monte_carlo(plant, gains, scenario, n_samples: int) -> None:
    """FSF closed loop with scipy's RK45 over each zero-order-hold interval (nominal draws)."""
    from scipy.integrate import solve_ivp

    field = VECTOR_FIELDS[plant.name]
    dt = scenario.dt or plant.dt
    n = int(round((scenario.horizon or plant.horizon) / dt))
    p = np.asarray(plant.nominal_params)
    for _ in range(n_samples):
        x = np.array(plant.x0, dtype=float)
        x[plant.output_index] = scenario.initial_condition_range[0]
        for k in range(n):
            u = fsf_command(plant.fsf_signs, gains, x)
            u = min(max(u, -plant.u_max), plant.u_max)
            sol = solve_ivp(lambda t, y, u=u: field(y, u, p), (k * dt, (k + 1) * dt), x)
            x = sol.y[:, -1]
