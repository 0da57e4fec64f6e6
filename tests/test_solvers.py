"""Trajectories of every plant against scipy's DOP853 (rtol 1e-10) with the same
zero-order-hold input: the reference integrates each dt interval with u held constant,
u computed from the reference's own state, so the loop is closed on both sides.

Tolerances: RK4's global error is O(dt^4) ~ 1e-8 times the dynamics' derivative bounds; we
measured at most 2.5e-7 rad (double pendulum) and allow 1e-6. Tsit5 runs with rtol 1e-10 /
atol 1e-12 per interval; we measured at most 4e-12 and allow 1e-9. Forward Euler is O(dt)
(measured 4e-3 .. 1.2e-2) and is checked only to stay within 5e-2 of the reference.
"""

from __future__ import annotations

import jax
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import acjax
import plants

CASES = {
    "dc_motor": ("P", {"Kp": 12.75}),
    "ball_beam": ("FSF", {"K1": 5.0, "K2": 10.0, "K3": 50.0, "K4": 5.0}),
    "inverted_pendulum": ("FSF", {"K1": 10.5, "K2": 0.63}),
    "double_pendulum": ("FSF", {"K1": 0.065, "K2": 10.97, "K3": 1.375, "K4": 2.124}),
}
TOLERANCE = {"euler": 5e-2, "rk4": 1e-6, "tsit5": 1e-9}


def _reference_output(plant: plants.Plant, controller: str, params: dict, scenario) -> np.ndarray:
    par = np.asarray(plant.nominal_params)
    field = jax.jit(lambda t, x, u: plant.vector_field(t, x, u, par))
    x = np.asarray(plant.x0, dtype=float)
    x[plant.output_index] = scenario.initial_condition_range[0]
    n = int(round((scenario.horizon or plant.horizon) / plant.dt))
    gains = (
        np.array([params[f"K{i + 1}"] for i in range(len(params))]) if controller == "FSF" else None
    )
    ys = []
    for k in range(n):
        ys.append(x[plant.output_index])
        if controller == "P":
            u = params["Kp"] * (0.0 - x[plant.output_index])
        else:
            u = -np.sum(np.asarray(plant.fsf_signs) * gains * x)
        u = float(np.clip(u, -plant.u_max, plant.u_max))
        sol = solve_ivp(
            lambda t, y, u=u: np.asarray(field(t, y, u)),
            (k * plant.dt, (k + 1) * plant.dt),
            x,
            method="DOP853",
            rtol=1e-10,
            atol=1e-12,
        )
        x = sol.y[:, -1]
    return np.asarray(ys)


@pytest.mark.parametrize("name", list(CASES))
def test_solvers_match_solve_ivp(name):
    plant = plants.get_plant(name)
    controller, params = CASES[name]
    scenario = acjax.load_ladder(name)[0]
    reference = _reference_output(plant, controller, params, scenario)
    for solver, tol in TOLERANCE.items():
        result = acjax.evaluate(
            plant, controller, params, scenario, samples=1, solver=solver, record=True
        )
        error = np.max(np.abs(result.y[0, 0] - reference))
        assert error < tol, f"{name} {solver}: max |y - y_ref| = {error:.3g} >= {tol}"
