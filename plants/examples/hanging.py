"""A plant written as a user writes one: a hanging pendulum with a torque at its pivot
(loaded as ``plants.examples.hanging:HANGING``). It declares ranges for P only: the designer
derives the others from its linearisation."""

from __future__ import annotations

from typing import final

import jax.numpy as jnp

from plants import Plant, sin


@final
class HangingPendulum(Plant):
    """theta'' = (u - m g l sin theta - b theta') / (m l^2), from theta0 = 1 rad to 0."""

    def vector_field(self, t, x, u, params):
        m, length, g, b = params
        return jnp.stack([x[1], (u - m * g * length * sin(x[0]) - b * x[1]) / (m * length**2)])


HANGING = HangingPendulum(
    name="hanging_pendulum",
    title="Hanging pendulum",
    description="A pendulum hanging from a pivot, released at 1 rad; the torque at the pivot "
    "must bring it to rest at the bottom quickly and without swinging through.",
    state_names=("theta", "dtheta"),
    state_labels=("angle from the bottom (theta)", "angular velocity (dtheta)"),
    input_name="torque (tau)",
    param_names=("m", "l", "g", "b"),
    nominal_params=(0.5, 0.5, 9.81, 0.05),
    uncertain_params=("m", "b"),
    u_max=5.0,
    output_index=0,
    x0=(1.0, 0.0),
    fsf_signs=(1.0, 1.0),
    failure_bounds=(1e3, 1e4),
    controller_ranges={"P": {"Kp": (0.0, 10.0)}},
    horizon=6.0,
    dt=0.01,
)
