r"""Double inverted pendulum: two point masses on massless links, torque at the base joint.

The equations printed in the paper's Appendix B have typos (their linearisation has complex
unstable poles and matches none of the paper's gains). This module derives the standard model
instead, and with it LQR(Q = diag(1, 1, 10, 10), R = 10) gives the paper's
K = [0.065, 11.0, 1.37, 2.12] (up to sign).

Derivation (Lagrangian). Absolute angles theta1, theta2 measured from the upright vertical;
mass m1 at the end of link 1 (length l1), m2 at the end of link 2 (length l2). With
d = theta1 - theta2:

    T = 1/2 (m1 + m2) l1^2 w1^2 + 1/2 m2 l2^2 w2^2 + m2 l1 l2 w1 w2 cos d
    V = (m1 + m2) g l1 cos theta1 + m2 g l2 cos theta2

The base torque u acts between the ground and link 1, so the generalised forces are (u, 0).
Euler-Lagrange gives M(theta) [w1', w2']^T = rhs with

    M = [[(m1 + m2) l1^2,     m2 l1 l2 cos d],
         [m2 l1 l2 cos d,     m2 l2^2      ]]
    rhs = [u + (m1 + m2) g l1 sin theta1 - m2 l1 l2 w2^2 sin d,
               m2 g l2 sin theta2     + m2 l1 l2 w1^2 sin d]

State order (theta1, theta2, w1, w2). FSF convention (positive gains, as in Table 4):
u = K1 theta1 + K2 theta2 + K3 w1 + K4 w2.

The scenario behind the paper's Table 4 is not recoverable; our defaults (output theta1,
start theta1 = theta2 = 0.1 rad, |u| <= 5 N m, 10 s, the links count as fallen beyond
pi/2) are our choice and are stated in the scenario file.
"""

from __future__ import annotations

import math
from typing import final

import jax.numpy as jnp
from jax import Array

from plants._base import Plant
from plants._math import cos, sin


@final
class DoublePendulum(Plant):
    """Upright point-mass double pendulum with base-joint torque (see module docstring)."""

    def vector_field(self, t: Array, x: Array, u: Array, params: Array) -> Array:
        m1, m2, l1, l2, g = params
        th1, th2, w1, w2 = x
        d = th1 - th2
        c, s = cos(d), sin(d)
        a11 = (m1 + m2) * l1**2
        a12 = m2 * l1 * l2 * c
        a22 = m2 * l2**2
        r1 = u + (m1 + m2) * g * l1 * sin(th1) - m2 * l1 * l2 * w2**2 * s
        r2 = m2 * g * l2 * sin(th2) + m2 * l1 * l2 * w1**2 * s
        det = a11 * a22 - a12 * a12
        dw1 = (a22 * r1 - a12 * r2) / det
        dw2 = (a11 * r2 - a12 * r1) / det
        return jnp.stack([w1, w2, dw1, dw2])


#: The paper's double inverted pendulum (a torque at its base joint), with its ranges
DOUBLE_PENDULUM = DoublePendulum(
    name="double_pendulum",
    title="Double Inverted Pendulum",
    description=(
        "A double inverted pendulum made of two point masses on rigid links, actuated by a "
        "torque at the base joint only. The goal is to bring both links to the upright "
        "position from a tilted start and keep them balanced."
    ),
    state_names=("theta1", "theta2", "dtheta1", "dtheta2"),
    state_labels=(
        "lower_link_angle (theta1)",
        "upper_link_angle (theta2)",
        "lower_link_angular_velocity (dtheta1)",
        "upper_link_angular_velocity (dtheta2)",
    ),
    input_name="base_torque (u)",
    param_names=("m1", "m2", "l1", "l2", "g"),
    nominal_params=(0.1, 0.05, 0.5, 0.3, 9.81),
    uncertain_params=("m1", "m2", "l1", "l2"),
    u_max=5.0,
    output_index=0,
    x0=(0.1, 0.1, 0.0, 0.0),
    fsf_signs=(-1.0, -1.0, -1.0, -1.0),
    failure_bounds=(math.pi / 2, math.pi / 2, 1e6, 1e6),
    controller_ranges={
        "P": {"Kp": (0.01, 50.0)},
        "PI": {"Kp": (0.01, 50.0), "Ki": (0.01, 20.0)},
        "PD": {"Kp": (0.01, 50.0), "Kd": (0.01, 10.0)},
        "PID": {"Kp": (0.01, 50.0), "Ki": (0.01, 20.0), "Kd": (0.01, 10.0)},
        "FSF": {"K1": (0.001, 1.0), "K2": (5.0, 20.0), "K3": (0.1, 3.0), "K4": (0.5, 3.0)},
    },
    horizon=10.0,
    dt=0.01,
)
