"""Lazy package exports: a package's public names imported on first use, so that importing
the package pulls in nothing heavy."""

from acjax._lazy import lazy_exports

__all__ = ["lazy_exports"]
