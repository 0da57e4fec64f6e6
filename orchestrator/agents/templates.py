"""Prompt templates: each agent family's ``templates/ROLE_system.txt`` and
``ROLE_user.txt`` (``string.Template`` placeholders) rendered into chat messages."""

from __future__ import annotations

import functools
from importlib import resources
from string import Template


@functools.lru_cache(maxsize=64)
def load_template(package: str, name: str) -> Template:
    return Template(resources.files(package).joinpath(f"templates/{name}.txt").read_text())


def render(package: str, role: str, system: dict, user: dict) -> list[dict]:
    """The system and user messages of ``role``'s templates in ``package``."""
    return [
        {"role": "system", "content": _fill(package, f"{role}_system", system)},
        {"role": "user", "content": _fill(package, f"{role}_user", user)},
    ]


def _fill(package: str, name: str, fields: dict) -> str:
    return load_template(package, name).substitute(fields).strip()
