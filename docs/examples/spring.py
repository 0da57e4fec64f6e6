"""A cart on a hardening spring, m x'' = u - c x' - k x - k3 x^3: a force |u| <= 20 N must
bring it back to rest from 0.5 m. Load it as ``spring:SPRING`` from the folder it is in."""

from typing import final

import jax.numpy as jnp

from plants import Plant


@final
class SpringCart(Plant):
    def vector_field(self, t, x, u, params):
        m, c, k, k3 = params
        position, velocity = x[0], x[1]
        force = u - c * velocity - k * position - k3 * position**3
        return jnp.stack([velocity, force / m])


SPRING = SpringCart(
    name="spring_cart",
    description="A cart on a hardening spring, released 0.5 m from rest; the force must "
    "bring it back quickly and without overshoot.",
    state_names=("x", "v"),  # x, the first state, is the measured output
    param_names=("m", "c", "k", "k3"),
    nominal_params=(1.0, 0.2, 4.0, 8.0),
    u_max=20.0,
    horizon=8.0,
    dt=0.01,
)
