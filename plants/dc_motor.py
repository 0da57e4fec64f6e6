"""DC motor position control (paper Table 1, Appendix B): states (current, omega, theta)."""

from __future__ import annotations

import math
from typing import final

import jax.numpy as jnp
from jax import Array

from plants._base import Plant


@final
class DCMotor(Plant):
    """Armature-controlled DC motor.

    di/dt = (V - R i - K omega) / L,   domega/dt = (K i - b omega) / J,   dtheta/dt = omega.

    Input: voltage V clipped to +-24 V. Output: theta; the paper starts at theta0 = pi and
    regulates to 0 (error e = -theta).
    """

    def vector_field(self, t: Array, x: Array, u: Array, params: Array) -> Array:
        km, r, ind, j, b = params
        current, omega, _theta = x
        return jnp.stack(
            [(u - r * current - km * omega) / ind, (km * current - b * omega) / j, omega]
        )


_PID_KP = (10.0, 60.0)

#: The paper's DC motor position loop, with its ranges
DC_MOTOR = DCMotor(
    name="dc_motor",
    title="DC Motor Position Control",
    description=(
        "A DC motor position control system with current, angular velocity, and position "
        "states. The goal is to control the motor's angular position by applying voltage. The "
        "system includes electrical and mechanical dynamics with active control."
    ),
    state_names=("current", "omega", "theta"),
    state_labels=("current", "omega", "theta"),
    input_name="voltage",
    param_names=("K", "R", "L", "J", "b"),
    nominal_params=(0.01, 1.0, 0.5, 0.01, 0.1),
    uncertain_params=("K", "R", "L", "J", "b"),
    u_max=24.0,
    output_index=2,
    x0=(0.0, 0.0, math.pi),
    fsf_signs=(1.0, 1.0, 1.0),
    failure_bounds=(1e6, 1e6, 1e6),
    controller_ranges={
        "P": {"Kp": _PID_KP},
        "PI": {"Kp": _PID_KP, "Ki": (0.01, 15.0)},
        "PD": {"Kp": _PID_KP, "Kd": (0.01, 15.0)},
        "PID": {"Kp": _PID_KP, "Ki": (0.01, 20.0), "Kd": (0.01, 30.0)},
        "FSF": {"K1": (0.01, 10.0), "K2": (0.01, 100.0), "K3": (0.01, 200.0)},
    },
    horizon=10.0,
    dt=0.01,
)
