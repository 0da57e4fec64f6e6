"""Plants as acjax takes them: a registry name, ``module:ATTRIBUTE``, ``tf:...`` text or a
:class:`plants.Plant`, with the plants package's errors reported as acjax's ConfigError."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

from acjax._errors import ConfigError
from plants import PlantError, get_plant

if TYPE_CHECKING:
    from plants import Plant, Range


@contextmanager
def plant_errors() -> Iterator[None]:
    """Re-raise a :class:`plants.PlantError` as the user's :class:`ConfigError`."""
    try:
        yield
    except PlantError as exc:
        raise ConfigError(str(exc)) from None


def resolve_plant(plant: str | Plant, *, u_max: float | None = None) -> Plant:
    """``plant`` itself, or the plant that a name, ``module:ATTRIBUTE`` or ``tf:`` names;
    with ``u_max``, that plant with its actuator limit |u| <= ``u_max`` instead (the only way
    to give a ``tf:`` plant one)."""
    if isinstance(plant, str):
        with plant_errors():
            plant = get_plant(plant)
    if u_max is None:
        return plant
    if not (math.isfinite(u_max) and u_max > 0):
        raise ConfigError(f"the actuator limit --u-max must be a positive number, got {u_max}")
    return dataclasses.replace(plant, u_max=float(u_max))


def plant_ranges(plant: Plant, controller: str) -> dict[str, Range]:
    """``plant``'s declared search ranges of ``controller``'s parameters."""
    with plant_errors():
        return plant.default_ranges(controller)
