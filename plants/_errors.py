"""The plants' one exception: a bad plant name, transfer function or plant description."""

from __future__ import annotations


class PlantError(ValueError):
    """A plant name, transfer function or plant description is invalid; the message says
    which and what is valid (acjax reports it as its own ``ConfigError``)."""
