"""Shared set-up: the suite runs as the CLI does, float64 and one host device per core."""

from __future__ import annotations

import acjax

acjax.configure()
