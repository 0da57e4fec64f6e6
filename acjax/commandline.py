"""The options every ``acjax`` command builds its parser from, defined once (light: nothing
here imports jax, so ``--help`` and usage errors answer at once), and the names the command
line offers."""

from acjax._args import (
    DEFAULT_SAMPLES,
    MAX_SAMPLES,
    add_controllers,
    add_executor,
    add_fresh,
    add_json,
    add_model,
    add_models,
    add_models_file,
    add_plant,
    add_profile,
    add_quiet,
    add_samples,
    add_seed,
    comma_list,
    examples,
    id_list,
    positive,
)
from acjax._names import (
    CONTROLLER_KINDS,
    LOOP_CONTROLLER_NAMES,
    LOOP_METRICS,
    PROFILE_NAMES,
    SOLVER_NAMES,
)

__all__ = [
    "CONTROLLER_KINDS",
    "DEFAULT_SAMPLES",
    "LOOP_CONTROLLER_NAMES",
    "LOOP_METRICS",
    "MAX_SAMPLES",
    "PROFILE_NAMES",
    "SOLVER_NAMES",
    "add_controllers",
    "add_executor",
    "add_fresh",
    "add_json",
    "add_model",
    "add_models",
    "add_models_file",
    "add_plant",
    "add_profile",
    "add_quiet",
    "add_samples",
    "add_seed",
    "comma_list",
    "examples",
    "id_list",
    "positive",
]
