"""Model endpoints: the shipped ``models.yaml`` plus a user ``--models-file`` that adds or
overrides entries; unknown keys are errors naming the file and key."""

from __future__ import annotations

import functools
import os
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from acjax.internal import safe_load, validation_text, yaml_problem
from orchestrator.llm.errors import ModelsFileError

ResponseFormat = Literal["json_schema", "json_object", "json_object_schema", "none"]


class ModelSpec(BaseModel):
    """One OpenAI-compatible chat-completions endpoint and its limits and prices."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    provider: Literal["openai-compatible"] = "openai-compatible"
    base_url: str
    model: str
    api_key_env: str | None = None
    response_format: ResponseFormat = "json_schema"
    max_concurrency: Annotated[int, Field(ge=1, le=1024)] = 4
    rpm: Annotated[float, Field(gt=0)] | None = None
    timeout_s: Annotated[float, Field(gt=0, le=3600)] = 120.0
    max_retries: Annotated[int, Field(ge=0, le=20)] = 5
    price_in_per_mtok: Annotated[float, Field(ge=0)] = 0.0
    price_out_per_mtok: Annotated[float, Field(ge=0)] = 0.0
    temperature: Annotated[float, Field(ge=0, le=2)] = 0.7
    max_tokens: Annotated[int, Field(ge=1)] | None = 2048
    #: False for a model without a system role (Gemma): the system prompts are sent as the
    #: opening of the first user message, as Gemma 3's own chat template does
    system_role: bool = True

    def api_key(self) -> str | None:
        """The key from the environment (never stored, logged or printed)."""
        if not self.api_key_env:
            return None
        return os.environ.get(self.api_key_env) or None

    def public(self) -> dict:
        """The spec as it may be logged: it holds the variable's name, never its value."""
        return self.model_dump()


class _ModelsFile(BaseModel):
    model_config = ConfigDict(extra="forbid")
    models: dict[str, ModelSpec]


def _parse(text: str, source: str) -> dict[str, ModelSpec]:
    try:
        data = safe_load(text)
    except yaml.YAMLError as exc:
        problem = yaml_problem(exc)
        raise ModelsFileError(f"models file {source} is not valid YAML: {problem}") from None
    try:
        return _ModelsFile.model_validate(data).models
    except ValidationError as exc:
        problems = validation_text(exc, "key")
        raise ModelsFileError(f"invalid models file {source}: {problems}") from None


@functools.lru_cache(maxsize=1)
def _shipped_models() -> tuple[tuple[str, ModelSpec], ...]:
    shipped = resources.files("orchestrator.llm").joinpath("models.yaml").read_text()
    return tuple(_parse(shipped, "orchestrator/llm/models.yaml").items())


def load_models(models_file: str | Path | None = None) -> dict[str, ModelSpec]:
    """The shipped models, updated with those of ``models_file`` (same name: override)."""
    models = dict(_shipped_models())
    if models_file is not None:
        path = Path(models_file)
        try:
            stat = path.stat()
        except OSError as exc:
            raise ModelsFileError(f"cannot read models file {path}: {exc.strerror}") from None
        models.update(_user_models(str(path), stat.st_mtime_ns, stat.st_size))
    return models


@functools.lru_cache(maxsize=16)
def _user_models(path: str, mtime_ns: int, size: int) -> tuple[tuple[str, ModelSpec], ...]:
    """A models file parsed once per version of it (a sweep asks once per model)."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ModelsFileError(f"cannot read models file {path}: {exc.strerror}") from None
    return tuple(_parse(text, path).items())


def get_model(name: str, models_file: str | Path | None = None) -> ModelSpec:
    """The model ``name`` of the shipped models and ``models_file``; a ModelsFileError naming the
    known ones otherwise."""
    models = load_models(models_file)
    if name not in models:
        raise ModelsFileError(
            f"unknown model {name!r}; valid: builtin, {', '.join(models)} (or --models-file)"
        )
    return models[name]


def check_model_names(models: list[str], models_file: str | None = None) -> None:
    """A bad models file, an empty list or an unknown name fails before any run starts."""
    from acjax import ConfigError

    if not models:
        raise ConfigError("--models needs at least one name")
    known = {"builtin", *load_models(models_file)}
    unknown = [m for m in models if m not in known]
    if unknown:
        raise ConfigError(f"unknown model {unknown[0]!r}; valid: {', '.join(sorted(known))}")
