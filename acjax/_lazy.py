"""Lazy package exports: a package's public names are imported on first use, so importing
the package (or its command line) pulls in neither jax nor any other heavy module."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(
    package: str, exports: Mapping[str, str], submodules: tuple[str, ...] = ()
) -> tuple[list[str], Callable[[str], Any], Callable[[], list[str]]]:
    """``__all__``, ``__getattr__`` and ``__dir__`` for ``package``, whose public names map to
    ``"module"`` (the same name there) or ``"module:attribute"``; ``submodules``: its public
    submodules, imported on first use as attributes (``package.name``)."""

    def __getattr__(name: str) -> Any:
        if name in submodules:
            return importlib.import_module(f"{package}.{name}")  # binds the attribute too
        target = exports.get(name)
        if target is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        module, _, attribute = target.partition(":")
        value = getattr(importlib.import_module(module), attribute or name)
        setattr(importlib.import_module(package), name, value)  # later lookups are plain
        return value

    def __dir__() -> list[str]:
        return sorted([*exports, *submodules])

    return sorted(exports), __getattr__, __dir__
