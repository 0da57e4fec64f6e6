"""Inverted pendulum (paper Table 1, Appendix B): angle from upright and its rate, base torque."""

from __future__ import annotations

import math
from typing import final

import jax.numpy as jnp
from jax import Array

from plants._base import Plant
from plants._math import sin


@final
class InvertedPendulum(Plant):
    """Point-mass pendulum measured from the upright position, torque at the pivot.

    theta'' = (tau + l g m sin theta - b theta') / (l^2 m),   |tau| <= 1 N m.

    The paper prints ``- l g m sin theta`` (a hanging pendulum): a typo, since with the sign
    above LQR(Q = diag(10, 0), R = 0.1) gives the paper's K = [10.50, 0.63].
    FSF: u = -(K1 theta + K2 theta').
    """

    def vector_field(self, t: Array, x: Array, u: Array, params: Array) -> Array:
        m, length, g, b = params
        theta, omega = x
        domega = (u + length * g * m * sin(theta) - b * omega) / (length**2 * m)
        return jnp.stack([omega, domega])


# Only the PID start range (Kp [2, 5]) and later ranges are given in the paper's text; the
# others are our choice, wide enough to contain the paper's final gains after the Juror.
_KP = (2.0, 5.0)
_KI = (0.01, 2.5)
_KD = (0.01, 0.5)

#: The paper's inverted pendulum (a torque at the pivot), with its ranges
INVERTED_PENDULUM = InvertedPendulum(
    name="inverted_pendulum",
    title="Inverted Pendulum",
    description=(
        "An inverted pendulum on a fixed pivot with angle and angular velocity states. The "
        "goal is to swing the pendulum from 120 degrees to the upright position and hold it "
        "there by applying a limited torque at the pivot."
    ),
    state_names=("theta", "dtheta"),
    state_labels=("pendulum_angle (theta)", "pendulum_angular_velocity (dtheta)"),
    input_name="torque (tau)",
    param_names=("m", "l", "g", "b"),
    nominal_params=(0.1, 0.5, 9.81, 0.1),
    uncertain_params=("m", "l", "b"),
    u_max=1.0,
    output_index=0,
    x0=(2.0 * math.pi / 3.0, 0.0),
    fsf_signs=(1.0, 1.0),
    failure_bounds=(1e4, 1e6),
    controller_ranges={
        "P": {"Kp": _KP},
        "PI": {"Kp": _KP, "Ki": _KI},
        "PD": {"Kp": _KP, "Kd": _KD},
        "PID": {"Kp": _KP, "Ki": _KI, "Kd": _KD},
        "FSF": {"K1": (0.01, 5.0), "K2": (0.01, 0.5)},
    },
    horizon=5.0,
    dt=0.01,
)
