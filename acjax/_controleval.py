"""ControlEval's tasks (the benchmark of ControlAgent), read from its own JSON files: linear
loops (:class:`acjax.linear.LoopTask`) whose rule is a :class:`~acjax.Spec`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import final

from pydantic import ValidationError, model_validator

from acjax._errors import ConfigError
from acjax._linear import MAX_POLE_REAL, Finite, LoopTask, validation_message
from acjax._spec import Bound, Spec


@final
class Task(LoopTask):
    """One ControlEval task; ``category`` is its file's name without ``_data.json``. Refused
    at load, beyond what :class:`LoopTask` refuses: an empty settling-time window."""

    phase_margin_min: Finite
    settling_time_min: Finite
    settling_time_max: Finite
    steadystate_error_max: Finite
    gain_margin_min: Finite | None = None
    overshoot_max: Finite | None = None
    scenario: str = ""
    metadata: str = ""

    @model_validator(mode="after")
    def _window(self) -> Task:
        if not 0 <= self.settling_time_min <= self.settling_time_max:
            raise ValueError(
                f"settling_time_min: the settling-time window [{self.settling_time_min}, "
                f"{self.settling_time_max}] is empty or negative"
            )
        return self

    def spec(self, *, strict: bool = False) -> Spec:
        """ControlEval's rule as a Spec; ``strict`` adds the gain-margin (a ratio) and
        overshoot bounds the files carry but ControlEval does not check."""
        bounds = [
            Bound.at_most("max_pole_real", MAX_POLE_REAL),
            Bound.at_least("phase_margin", self.phase_margin_min),
            Bound.within("settling_time", self.settling_time_min, self.settling_time_max),
            Bound.at_most("steady_state_error", self.steadystate_error_max),
        ]
        if strict and self.gain_margin_min is not None:
            bounds.append(Bound.at_least("gain_margin", self.gain_margin_min))
        if strict and self.overshoot_max is not None:
            bounds.append(Bound.at_most("overshoot", self.overshoot_max))
        return Spec(bounds=tuple(bounds))

    @property
    def horizon(self) -> float:
        return self.settling_time_max




def load_tasks(
    paths: list[str | Path], *, categories: list[str] | None = None, ids: list[int] | None = None
) -> list[Task]:
    """The tasks of ControlEval files or folders of them (``*_data.json``), optionally only
    some categories and ids."""
    files: list[Path] = []
    for path in map(Path, paths):
        if path.is_dir():
            files += sorted(path.glob("*_data.json"))
        elif path.is_file():
            files.append(path)
        else:
            raise ConfigError(f"no ControlEval file or folder at {path}")
    if not files:
        raise ConfigError(
            f"no ControlEval task files (*_data.json) in {', '.join(map(str, paths))}"
        )
    tasks = []
    for f in files:
        category = f.name.removesuffix(".json").removesuffix("_data")
        if categories and category not in categories:
            continue
        try:
            rows = json.loads(f.read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"cannot read ControlEval file {f}: {exc}") from None
        for row in rows:
            if ids is not None and row.get("id") not in ids:
                continue
            if not isinstance(row, dict):
                raise ConfigError(f"{f}: every task must be a JSON object, got {row!r:.60}")
            try:
                tasks.append(Task.model_validate({**row, "file": f.name, "category": category}))
            except ValidationError as exc:
                raise ConfigError(f"{f}, task {row.get('id')}: {validation_message(exc)}") from None
    return tasks
