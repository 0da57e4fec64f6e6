"""A plant ``acjax design`` must refuse (loaded as ``tests._kinked_plant:KINKED``): the
hanging pendulum with a friction whose vector field has no derivative at rest."""

from __future__ import annotations

import dataclasses
from typing import final

import jax.numpy as jnp

from plants import Plant, sin
from plants.examples.hanging import HANGING


@final
class KinkedPendulum(Plant):
    """The hanging pendulum with a friction torque that grows as the root of the speed: its
    vector field has no derivative at rest (``acjax design`` must refuse it)."""

    def vector_field(self, t, x, u, params):
        m, length, g, b = params
        friction = b * jnp.sign(x[1]) * jnp.sqrt(jnp.abs(x[1]))
        return jnp.stack([x[1], (u - m * g * length * sin(x[0]) - friction) / (m * length**2)])


KINKED = KinkedPendulum(**{f.name: getattr(HANGING, f.name) for f in dataclasses.fields(HANGING)}
                        | {"name": "kinked_pendulum"})
