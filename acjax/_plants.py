"""Plants as acjax takes them: a registry name, ``module:ATTRIBUTE``, ``tf:...`` text or a
:class:`plants.Plant`, with the plants package's errors reported as acjax's ConfigError."""

from __future__ import annotations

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


def resolve_plant(plant: str | Plant) -> Plant:
    """``plant`` itself, or the plant that a name, ``module:ATTRIBUTE`` or ``tf:`` names."""
    if not isinstance(plant, str):
        return plant
    with plant_errors():
        return get_plant(plant)


def plant_ranges(plant: Plant, controller: str) -> dict[str, Range]:
    """``plant``'s declared search ranges of ``controller``'s parameters."""
    with plant_errors():
        return plant.default_ranges(controller)
