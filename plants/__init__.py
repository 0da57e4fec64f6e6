"""Plant registry: the paper's four plants by name, plus user plants loaded from a module.

A user plant is any :class:`Plant` instance. Register it with :func:`register_plant`, or name
it on the command line as ``package.module:ATTRIBUTE`` (the module must be importable).
Vector fields should use :func:`sin` and :func:`cos` from here rather than ``jnp.sin``: on
CPU they vectorise across Monte Carlo samples (see ``plants/_math.py``).
"""

from __future__ import annotations

import importlib

from plants._base import FrozenRanges, Plant, Range, freeze_ranges
from plants._math import cos, sin
from plants.ball_beam import BALL_BEAM, BallBeam
from plants.dc_motor import DC_MOTOR, DCMotor
from plants.double_pendulum import DOUBLE_PENDULUM, DoublePendulum
from plants.inverted_pendulum import INVERTED_PENDULUM, InvertedPendulum
from plants.transfer_function import (
    TransferFunctionPlant,
    parse_transfer_function,
    transfer_function,
)

__all__ = [
    "Plant",
    "Range",
    "FrozenRanges",
    "freeze_ranges",
    "sin",
    "cos",
    "DCMotor",
    "BallBeam",
    "InvertedPendulum",
    "DoublePendulum",
    "DC_MOTOR",
    "BALL_BEAM",
    "INVERTED_PENDULUM",
    "DOUBLE_PENDULUM",
    "TransferFunctionPlant",
    "parse_transfer_function",
    "transfer_function",
    "get_plant",
    "list_plants",
    "register_plant",
]

_REGISTRY: dict[str, Plant] = {}


def register_plant(plant: Plant, *, replace: bool = False) -> Plant:
    """Add ``plant`` to the registry under ``plant.name`` (after validating it)."""
    if not isinstance(plant, Plant):
        raise TypeError(f"expected a plants.Plant instance, got {type(plant).__name__}")
    plant.check()
    if plant.name in _REGISTRY and not replace and _REGISTRY[plant.name] is not plant:
        raise ValueError(f"a plant named {plant.name!r} is already registered")
    _REGISTRY[plant.name] = plant
    return plant


def list_plants() -> tuple[str, ...]:
    return tuple(_REGISTRY)


def get_plant(name: str) -> Plant:
    """Look a plant up by registry name, or load ``module:ATTRIBUTE`` and register it."""
    if name in _REGISTRY:
        return _REGISTRY[name]
    if name.startswith("tf:"):
        try:
            return parse_transfer_function(name)
        except ValueError as exc:
            raise KeyError(str(exc)) from None
    if ":" in name:
        module_name, _, attr = name.partition(":")
        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:
            raise KeyError(f"cannot import plant module {module_name!r}: {exc}") from None
        plant = getattr(module, attr, None)
        if not isinstance(plant, Plant):
            raise KeyError(f"{name!r} is not a plants.Plant instance")
        return register_plant(plant, replace=True)
    valid = ", ".join(_REGISTRY)
    raise KeyError(
        f"unknown plant {name!r}; valid: {valid} (or module:ATTRIBUTE, or tf:[NUM]/[DEN][@TAU])"
    )


for _plant in (DC_MOTOR, BALL_BEAM, INVERTED_PENDULUM, DOUBLE_PENDULUM):
    register_plant(_plant)
