"""Plant registry: the paper's four plants by name, plus user plants loaded from a module.

A user plant is any :class:`Plant` instance. Register it with :func:`register_plant`, or name
it on the command line as ``package.module:ATTRIBUTE`` (the module must be importable).
Vector fields should use :func:`sin` and :func:`cos` from here rather than ``jnp.sin``: on
CPU they vectorise across Monte Carlo samples (see ``plants/_math.py``).

The registry knows the shipped plants' names without importing them (nor jax), so listing
them and checking a name on the command line is instant; a plant module is imported when
its plant is first asked for.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from plants._errors import PlantError

if TYPE_CHECKING:
    from plants._base import Plant

#: The shipped plants: name -> "module:ATTRIBUTE", imported on first use.
BUILTIN_PLANTS = {
    "dc_motor": "plants.dc_motor:DC_MOTOR",
    "ball_beam": "plants.ball_beam:BALL_BEAM",
    "inverted_pendulum": "plants.inverted_pendulum:INVERTED_PENDULUM",
    "double_pendulum": "plants.double_pendulum:DOUBLE_PENDULUM",
}
_EXPORTS = {
    "Plant": "plants._base", "Range": "plants._base", "FrozenRanges": "plants._base",
    "freeze_ranges": "plants._base", "sin": "plants._math", "cos": "plants._math",
    "DCMotor": "plants.dc_motor", "DC_MOTOR": "plants.dc_motor",
    "BallBeam": "plants.ball_beam", "BALL_BEAM": "plants.ball_beam",
    "InvertedPendulum": "plants.inverted_pendulum",
    "INVERTED_PENDULUM": "plants.inverted_pendulum",
    "DoublePendulum": "plants.double_pendulum", "DOUBLE_PENDULUM": "plants.double_pendulum",
    "TransferFunctionPlant": "plants._transfer_function",
    "parse_transfer_function": "plants._transfer_function",
    "parse_transfer_function_text": "plants._transfer_function",
    "transfer_function": "plants._transfer_function",
}  # fmt: skip
__all__ = sorted([*_EXPORTS, "PlantError", "get_plant", "list_plants", "register_plant"])

_REGISTRY: dict[str, Plant] = {}


def __getattr__(name: str) -> Any:
    # PEP 562: a plant module (and jax) is imported when one of its names is first used
    if name not in _EXPORTS:
        raise AttributeError(f"module 'plants' has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__


def register_plant(plant: Plant, *, replace: bool = False) -> Plant:
    """Add ``plant`` to the registry under ``plant.name`` (after validating it)."""
    from plants._base import Plant

    if not isinstance(plant, Plant):
        raise TypeError(f"expected a plants.Plant instance, got {type(plant).__name__}")
    plant.check()
    if plant.name in _REGISTRY and not replace and _REGISTRY[plant.name] is not plant:
        raise ValueError(f"a plant named {plant.name!r} is already registered")
    _REGISTRY[plant.name] = plant
    return plant


def list_plants() -> tuple[str, ...]:
    """The shipped plants' names, then those registered since."""
    return tuple(dict.fromkeys([*BUILTIN_PLANTS, *_REGISTRY]))


def _load(target: str) -> Any:
    module_name, _, attr = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise PlantError(f"cannot import plant module {module_name!r}: {exc}") from None
    return getattr(module, attr, None)


def get_plant(name: str) -> Plant:
    """Look a plant up by registry name, or load ``module:ATTRIBUTE`` and register it."""
    from plants._base import Plant

    if name in _REGISTRY:
        return _REGISTRY[name]
    if name in BUILTIN_PLANTS:
        return register_plant(_load(BUILTIN_PLANTS[name]))
    if name.startswith("tf:"):
        from plants._transfer_function import parse_transfer_function

        try:
            return parse_transfer_function(name)
        except PlantError:
            raise
        except ValueError as exc:
            raise PlantError(str(exc)) from None
    if ":" in name:
        plant = _load(name)
        if not isinstance(plant, Plant):
            raise PlantError(f"{name!r} is not a plants.Plant instance")
        return register_plant(plant, replace=True)
    raise PlantError(unknown_plant_message(name))


def unknown_plant_message(name: str) -> str:
    valid = ", ".join(list_plants())
    return (
        f"unknown plant {name!r}; valid: {valid} (or module:ATTRIBUTE, or tf:[NUM]/[DEN][@TAU])"
    )
