"""Shared fixtures: importing acjax enables float64 before any test builds arrays."""

from __future__ import annotations

import acjax  # noqa: F401
