"""Option objects (solvers, metric profiles) chosen by name at the CLI and YAML edge."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TypeVar, cast

T = TypeVar("T")


def by_name(options: Mapping[str, T], option: str | T, kind: type, what: str) -> T:
    """``option`` itself if it is a ``kind``, else the entry of ``options`` it names; an
    unknown name is a ValueError that lists the valid ones."""
    if isinstance(option, kind):
        return cast(T, option)
    if not isinstance(option, str) or option not in options:
        raise ValueError(f"unknown {what} {option!r}; valid: {', '.join(options)}")
    return options[option]
