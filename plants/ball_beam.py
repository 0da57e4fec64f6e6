"""Ball and beam (paper Table 1, Appendix B): states (r, dr, alpha, dalpha), input = beam
angular acceleration."""

from __future__ import annotations

from typing import final

import jax.numpy as jnp
from jax import Array

from plants._base import Plant
from plants._math import sin


@final
class BallBeam(Plant):
    """Ball rolling on a beam whose angular acceleration is commanded directly.

    r'' = m R^2 (r alpha'^2 - g sin alpha) / (m R^2 + J),   alpha'' = u,  |u| <= 5 rad/s^2.

    The paper's second printed equation (a torque balance) is not used: its logs are
    reproduced with alpha'' = u. Table 1's friction b does not enter the logged model. The
    ball is lost when |r| > 2: the simulation stops there and the sample is unstable.
    FSF sign convention (gains are positive magnitudes): u = K1 r + K2 r' - K3 alpha - K4 alpha'.
    """

    def vector_field(self, t: Array, x: Array, u: Array, params: Array) -> Array:
        g, radius, m, j, _b = params
        r, dr, alpha, dalpha = x
        gain = m * radius**2 / (m * radius**2 + j)
        ddr = gain * (r * dalpha**2 - g * sin(alpha))
        return jnp.stack([dr, ddr, dalpha, u])


_KP = (0.01, 100.0)
_KI = (0.01, 50.0)
_KD = (0.01, 50.0)

#: The paper's ball and beam (Table 1's parameters), with its ranges
BALL_BEAM = BallBeam(
    name="ball_beam",
    title="Ball and Beam System",
    description=(
        "A ball rolling on a beam where the control input is the angular acceleration of the "
        "beam. The goal is to stabilize the ball at a desired position along the beam."
    ),
    state_names=("r", "dr", "alpha", "dalpha"),
    state_labels=(
        "ball_position (r)",
        "ball_velocity (dr)",
        "beam_angle (alpha)",
        "beam_angular_velocity (dalpha)",
    ),
    input_name="beam_angular_acceleration (theta)",
    param_names=("g", "R", "m", "J", "b"),
    nominal_params=(9.81, 0.015, 0.11, 1e-5, 0.1),
    uncertain_params=("R", "m", "J"),
    u_max=5.0,
    output_index=0,
    x0=(1.0, 0.0, 0.0, 0.0),
    fsf_signs=(-1.0, -1.0, 1.0, 1.0),
    failure_bounds=(2.0, 1e6, 1e6, 1e6),
    controller_ranges={
        "P": {"Kp": _KP},
        "PI": {"Kp": _KP, "Ki": _KI},
        "PD": {"Kp": _KP, "Kd": _KD},
        "PID": {"Kp": _KP, "Ki": _KI, "Kd": _KD},
        "FSF": {
            "K1": (0.01, 12.495),
            "K2": (0.01, 19.495),
            "K3": (0.01, 69.995),
            "K4": (0.01, 13.495),
        },
    },
    horizon=20.0,
    dt=0.01,
)
