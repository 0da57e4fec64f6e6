"""Scenarios (the Scenarist's JSON fields plus horizon, solver and targets), validated by
pydantic and loaded from the YAML ladders shipped in ``scenarios/``."""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Collection
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from acjax._errors import ConfigError, ScenarioError, validation_text
from acjax._names import MARGIN_METRICS, METRIC_NAMES
from acjax._spec import ALL_SAMPLES_STABLE, Spec
from acjax._yaml import safe_load, yaml_problem

DISTURBANCE_MODELS = ("sine", "gaussian", "sine+gaussian")

NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]


class Targets(BaseModel):
    """The paper's design targets, as a scenario file may write them; a metric meets its
    target when it is <= the target value. A scenario holds them as a :class:`Spec`
    (:meth:`spec`)."""

    model_config = ConfigDict(extra="forbid")
    mse: NonNegative
    settling_time: NonNegative
    overshoot: NonNegative

    def spec(self) -> Spec:
        """The three upper bounds, in this order."""
        return Spec.from_targets(self, stable=False)


class Scenario(BaseModel):
    """One rung of a scenario ladder.

    Disturbance model (added to the command before saturation):
    ``d(t) = disturbance_level * (sin(2 pi f t) if 'sine' in model else 0
                                   + N(0, 1) per step if 'gaussian' in model else 0)``.
    Measurement noise: N(0, randomness_level) on every measured state, each step.
    Parametric uncertainty: each of the plant's uncertain parameters scaled by
    U(1 - p, 1 + p), drawn once per Monte Carlo sample.

    A load disturbance: ``load_step`` added to the plant's input from ``load_time`` on.

    The problem: with ``reference`` 0 (the paper's), regulation: the plant starts from the
    initial output drawn from ``initial_condition_range`` and is brought to the origin. With
    ``reference`` r != 0, a set-point step: the plant starts at rest at its operating point
    (``initial_condition_range`` [0, 0]), the controller at rest, and the reference steps to
    r at t = 0 (the error is e = r - y).
    """

    model_config = ConfigDict(extra="forbid")

    id: str = Field(min_length=1)
    description: str = ""
    initial_condition_range: tuple[float, float]
    #: the set-point step's size r (0: regulation from the initial state; see above)
    reference: Annotated[float, Field(allow_inf_nan=False)] = 0.0
    #: a load disturbance: a step of this size added to the plant's input (before the
    #: saturation) from ``load_time`` seconds on (0: none)
    load_step: Annotated[float, Field(allow_inf_nan=False)] = 0.0
    load_time: NonNegative = 0.0
    randomness_level: NonNegative = 0.0
    disturbance_level: NonNegative = 0.0
    disturbance_model: Literal["sine", "gaussian", "sine+gaussian"] = "sine"
    disturbance_frequency_hz: NonNegative = 5.0
    param_uncertainty: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.0
    horizon: Annotated[float, Field(gt=0.0, le=3600.0)] | None = None
    dt: Annotated[float, Field(gt=0.0, le=1.0)] | None = None
    solver: Literal["euler", "rk4", "tsit5"] = "euler"
    #: the bounds a design must meet (besides stability in every sample), whichever way the
    #: file writes them: the paper's three targets (``{mse: 0.9, settling_time: 3,
    #: overshoot: 10}``), a spec's text or its list of bounds (``"settling_time<=2,
    #: overshoot<=5"``); always a Spec once loaded
    targets: Spec | None = None
    max_iterations: Annotated[int, Field(ge=1, le=10_000)] = 20
    min_iterations: Annotated[int, Field(ge=0, le=10_000)] = 5

    @field_validator("initial_condition_range")
    @classmethod
    def _ordered(cls, value: tuple[float, float]) -> tuple[float, float]:
        lo, hi = value
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
            raise ValueError("must be [lo, hi] with finite lo <= hi")
        return value

    @field_validator("targets", mode="before")
    @classmethod
    def _as_spec(cls, value):
        if isinstance(value, Targets):
            return value.spec()
        if isinstance(value, dict) and value and set(value) <= set(Targets.model_fields):
            return Targets.model_validate(value).spec()  # the paper's form
        if isinstance(value, list) and all(isinstance(v, str) for v in value):
            value = ", ".join(value)
        if isinstance(value, str):
            try:
                return Spec.parse(value, known=(*METRIC_NAMES, *MARGIN_METRICS))
            except ConfigError as exc:
                raise ValueError(str(exc)) from None
        return value

    @model_validator(mode="after")
    def _at_rest(self) -> Scenario:
        if self.reference != 0.0 and self.initial_condition_range != (0.0, 0.0):
            raise ValueError(
                "reference: a set-point step starts the plant at rest, so its "
                "initial_condition_range must be [0, 0] (or set reference to 0 to regulate "
                "from the initial state)"
            )
        return self

    def problem(self, output: str = "the output") -> str:
        """The problem in words, for a person and for the agents' prompts."""
        load = (f", and a load step of {self.load_step:g} on the input at t = "
                f"{self.load_time:g} s" if self.load_step else "")  # fmt: skip
        if self.reference == 0.0:
            lo, hi = self.initial_condition_range
            start = f"{lo:g}" if lo == hi else f"[{lo:g}, {hi:g}]"
            return f"regulation: {output} from {start} back to 0{load}"
        return (f"a set-point step: the plant at rest, the reference for {output} stepped from "
                f"0 to {self.reference:g} at t = 0{load}")  # fmt: skip

    def spec(self) -> Spec:
        """What a design must meet here: the targets, and stable in every sample."""
        if self.targets is None:
            return Spec.from_targets(None)
        stable = () if "stable" in self.targets.metrics() else (ALL_SAMPLES_STABLE,)
        return Spec.of(*stable, *self.targets.bounds)


class Ladder(BaseModel):
    """A plant's ordered list of scenarios (nominal first)."""

    model_config = ConfigDict(extra="forbid")
    plant: str | None = None  #: the plant it is written for (None: any plant)
    scenarios: list[Scenario] = Field(min_length=1)


def _format_validation(error: ValidationError, source: str) -> str:
    return f"invalid scenario file {source}: {validation_text(error)}"


def _parse_ladder(text: str, source: str) -> Ladder:
    try:
        data = safe_load(text)
    except yaml.YAMLError as exc:
        problem = yaml_problem(exc)
        raise ScenarioError(f"scenario file {source} is not valid YAML: {problem}") from None
    if isinstance(data, dict) and "scenarios" not in data and "id" in data:
        data = {"plant": data.pop("plant", ""), "scenarios": [data]}
    try:
        return Ladder.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(_format_validation(exc, source)) from None


def load_ladder(plant_name: str) -> list[Scenario]:
    """The scenario ladder shipped for ``plant_name`` (``scenarios/<plant_name>.yaml``)."""
    return [s.model_copy() for s in _shipped_ladder(plant_name)]


@functools.lru_cache(maxsize=64)
def _shipped_ladder(plant_name: str) -> tuple[Scenario, ...]:
    name = f"{plant_name}.yaml"
    ref = resources.files("scenarios").joinpath(name)
    if not ref.is_file():
        raise ScenarioError(
            f"no scenario ladder is shipped for plant {plant_name!r}: give a scenario file "
            "(--scenario FILE.yaml, one scenario or a ladder)"
        )
    return tuple(_parse_ladder(ref.read_text(), f"scenarios/{name}").scenarios)


def load_scenario_file(path: str | Path, *, plant: Collection[str] = ()) -> list[Scenario]:
    """Scenarios from a user YAML file: a ladder (``plant:``/``scenarios:``) or one scenario.
    ``plant``: the names the plant goes by; a ladder written for another is refused."""
    path = Path(path)
    try:
        text = path.read_text()
    except IsADirectoryError:
        raise ScenarioError(f"scenario file {path} is a folder, not a .yaml file") from None
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario file {path}: {exc.strerror}") from None
    ladder = _parse_ladder(text, str(path))
    if plant and ladder.plant and ladder.plant not in plant:
        raise ScenarioError(
            f"ladder file {path} is written for plant {ladder.plant!r}, not "
            f"{next(iter(plant))!r} (its plant: field names the plant it is for)"
        )
    return ladder.scenarios


def has_shipped_ladder(plant_name: str) -> bool:
    """Whether ``scenarios/`` ships a ladder for the plant ``plant_name``."""
    return resources.files("scenarios").joinpath(f"{plant_name}.yaml").is_file()


def resolve_scenario(reference: str, plant_name: str, *,
                     aliases: Collection[str] = ()) -> Scenario:  # fmt: skip
    """``nominal`` (the shipped ladder's first rung), one of its ids such as ``II``, a YAML
    file (its first scenario) or ``FILE.yaml:ID`` (that rung of a ladder file). A file
    written for a plant other than ``plant_name`` (or one of its ``aliases``, such as the
    name it was given by on the command line) is refused."""
    by_rung = re.fullmatch(r"(.+\.ya?ml):([^/\\]+)", reference)
    path, rung = by_rung.groups() if by_rung else (reference, "")
    if path.endswith((".yaml", ".yml")) or Path(path).is_file():
        ladder = load_scenario_file(path, plant=(plant_name, *aliases))
        if not rung:
            return ladder[0]
        by_id = {s.id: s for s in ladder}
        if rung not in by_id:
            raise ScenarioError(f"{path} has no scenario {rung!r}; valid: {', '.join(by_id)}")
        return by_id[rung]
    ladder = load_ladder(plant_name)
    if reference == "nominal":
        return ladder[0]
    for scenario in ladder:
        if scenario.id == reference:
            return scenario
    valid = ", ".join(["nominal", *(s.id for s in ladder)])
    raise ScenarioError(
        f"unknown scenario {reference!r} for {plant_name}; valid: {valid}, a .yaml or FILE.yaml:ID"
    )
