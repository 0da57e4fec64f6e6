"""The options of a design run, each defined once: :class:`RunConfig`'s fields give their name,
type, default, bounds and help, from which come the validation, the log's ``/run/config``
and the command-line options (:func:`add_options`, :func:`from_args`). Light on purpose:
``--help`` builds from it without importing jax."""

from __future__ import annotations

import argparse
import contextlib
import numbers
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    TypeAdapter,
    ValidationError,
    field_validator,
)

from acjax import DEFAULT_SAMPLES
from acjax import internal as commandline
from acjax.errors import ConfigError
from acjax.internal import validation_text

if TYPE_CHECKING:
    from acjax import MonteCarloOptions

DEFAULT_MAX_RECONSIDERATIONS = 10
TargetMetric = Literal["mse", "settling_time", "overshoot"]
#: The paper's three targets a run may override, by metric: their command-line flags and
#: what each help line says
TARGET_FLAGS = {"mse": ("--target-mse", "the scenarios' MSE target"),
                "settling_time": ("--target-ts", "the settling-time target [s]"),
                "overshoot": ("--target-os", "the overshoot target [%]")}  # fmt: skip


@dataclass(frozen=True)
class Cli:
    """How a :class:`RunConfig` field is typed at the command line (in its ``Annotated``
    metadata): its ``flag`` (default ``--field-name``), ``split`` (a comma list), an
    argparse ``action`` (such as ``store_false`` for ``--no-limit``), ``metavar``, the argument
    ``group`` (title, description) it belongs to, ``default_text`` (what the help says of a
    None default), ``type`` (the argparse type, where not the field's own check), and for an
    option of its own kind ``add(parser)`` and ``read(args)``."""

    flag: str | None = None
    split: bool = False
    action: str | None = None
    metavar: str | None = None
    group: tuple[str, str] | None = None
    default_text: str | None = None
    type: Callable[[str], Any] | None = None
    add: Callable[[argparse.ArgumentParser], None] | None = None
    read: Callable[[argparse.Namespace], Any] | None = None


def _add_targets(parser: argparse.ArgumentParser) -> None:
    for flag, what in TARGET_FLAGS.values():
        parser.add_argument(flag, type=_text_type(Target, flag[2:]),
                            help=f"override {what.replace('%', '%%')}")  # fmt: skip


def _read_targets(args: argparse.Namespace) -> dict[str, float] | None:
    given = {metric: getattr(args, flag[2:].replace("-", "_"))
             for metric, (flag, _) in TARGET_FLAGS.items()}  # fmt: skip
    return {k: v for k, v in given.items() if v is not None} or None


def option(default: Any, help: str) -> Any:
    """A :class:`RunConfig` field's default and help (its type, bounds and :class:`Cli` are
    its annotation)."""
    return Field(default, description=help)


FROM_FILE = "the scenario file's"
OWN_PROBLEM = ("your own problem", "a ladder or a spec for any plant (a shipped plant's ladder "
               "is the paper's unless replaced)")  # fmt: skip


def _integral(value: Any) -> Any:
    """An integer as such: an int (numpy's too) or its digits; not a bool, a float or 1e3."""
    if isinstance(value, str) and value.strip().lstrip("+-").isdigit():
        return int(value)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"must be an integer, got {value!r}")
    return int(value)


def _nonzero(value: float) -> float:
    if value == 0:
        raise ValueError("must not be 0")
    return value


Integer = Annotated[int, BeforeValidator(_integral)]
Count = Annotated[Integer, Field(ge=0)]
Level = Annotated[float, Field(ge=0, allow_inf_nan=False)]
PositiveNumber = Annotated[float, Field(gt=0, allow_inf_nan=False)]
#: a set-point step: any finite size but 0
NonZero = Annotated[float, Field(allow_inf_nan=False), AfterValidator(_nonzero)]
#: a target may be +inf (no bound), never negative or NaN
Target = Annotated[float, Field(ge=0)]


class RunConfig(BaseModel):
    """Every option of one design run. ``plant``: a registered name, ``module:PLANT``,
    ``tf:[NUM]/[DEN][@TAU]`` or a :class:`plants.Plant`; its ladder: ``ladder`` (a scenario
    file: one scenario or a ladder), else the shipped one, else three rungs built from
    ``spec`` (:func:`acjax.problem.spec_ladder`, with the levels ``noise``, ``disturbance``
    and ``uncertainty``); ``spec`` also replaces every rung's targets. A bad value is a
    ConfigError naming the option."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True,
                              arbitrary_types_allowed=True)  # fmt: skip

    plant: Annotated[Any, Cli(type=commandline.plant_name(builtin_only=False),
                              metavar="PLANT")] = option(
        ..., commandline.plant_help(builtin_only=False))  # fmt: skip
    model: Annotated[str, Cli()] = option(commandline.DEFAULT_MODEL, commandline.MODEL_HELP)
    models_file: Annotated[str | None, Cli()] = option(None, commandline.MODELS_FILE_HELP)
    u_max: Annotated[PositiveNumber | None, Cli(metavar="U_MAX")] = option(
        None, commandline.U_MAX_HELP)
    anti_windup: Annotated[Literal[commandline.ANTI_WINDUP], Cli()] = option(  # type: ignore
        "none", "the integral's law against a clipped command: none (the paper's law), clamp "
        "(conditional integration) or back-calculation (tracking time Kp / Ki)")
    controller_dt: Annotated[PositiveNumber | None, Cli(metavar="TS")] = option(
        None, commandline.CONTROLLER_DT_HELP)
    compute_delay: Annotated[bool, Cli(action="store_true")] = option(
        False, "one sample of computation delay: the command computed at a sample is applied "
        "from the next")
    controllers: Annotated[list[str] | None, Cli(
        type=commandline.controllers, default_text="the plant's families, else all five")] = (
        option(None, "comma list of the families in the order tried"))  # fmt: skip
    scenarios: Annotated[list[str] | None, Cli(split=True, default_text="all")] = option(
        None, "ladder ids to run, e.g. I,II")
    max_iterations: Annotated[Integer | None, Field(ge=1),
                              Cli(default_text=FROM_FILE)] = option(None, "per scenario round")
    min_iterations: Annotated[Count | None, Cli(default_text=FROM_FILE)] = option(
        None, "before the Terminator may stop")
    max_reconsiderations: Annotated[Count, Cli()] = option(
        DEFAULT_MAX_RECONSIDERATIONS, "Juror rounds before switching controller")
    samples: Annotated[Integer, Field(ge=1, le=commandline.MAX_SAMPLES), Cli()] = option(
        DEFAULT_SAMPLES, "Monte Carlo samples")
    seed: Annotated[Count, Cli()] = option(0, "PRNG seed")
    out: str | None = option(None, "the MCAP log's path")
    profile: Annotated[Literal[commandline.PROFILE_NAMES], Cli()] = option(  # type: ignore
        "paper", "metric definitions: paper (reproduces the logs) or standard")
    scenario_source: Annotated[Literal["ladder", "agent"], Cli()] = option(
        "ladder", "ladder: the shipped scenarios (the paper's setup); agent: the Scenarist's")
    ladder: Annotated[str | None, Cli(metavar="FILE.yaml", group=OWN_PROBLEM)] = option(
        None, "the scenarios to design for: one scenario or a ladder, in the shipped format "
        "(scenarios/*.yaml); replaces a shipped plant's ladder")
    spec: Annotated[str | None, Cli(metavar="BOUNDS", group=OWN_PROBLEM)] = option(
        None, "what every scenario must meet, e.g. 'settling_time<=2, overshoot<=5, "
        "mse<=0.1' or 'settling_time in [1, 4]'; for a plant with no ladder it builds up to "
        "three set-point steps: I nominal, II with noise and a disturbance, III with parameter "
        "uncertainty (a rung that would perturb nothing new is left out, and the run says so)")
    step: Annotated[NonZero | None, Cli(
        group=OWN_PROBLEM, default_text="the size of the plant's initial output, 1 for tf:")] = (
        option(None, "the spec-built ladder's set-point step (the plant at rest, the "
               "reference stepped to it at t = 0)"))  # fmt: skip
    noise: Annotated[Level | None, Cli(group=OWN_PROBLEM,
                                       default_text="1 % of the step")] = option(
        None, "the spec-built ladder's noise")
    disturbance: Annotated[Level | None, Cli(
        group=OWN_PROBLEM, default_text="5 % of u_max, or of the input that moves the "
        "output as far")] = option(None, "the spec-built ladder's disturbance")
    uncertainty: Annotated[Level | None, Cli(
        group=OWN_PROBLEM, default_text="0.2: +-20 % on the uncertain parameters")] = option(
        None, "the spec-built ladder's uncertainty")
    targets: Annotated[dict[TargetMetric, Target] | None,
                       Cli(add=_add_targets, read=_read_targets)] = option(
        None, "overrides of the paper's targets (+inf: no bound)")
    limit: Annotated[bool, Cli(flag="--no-limit", action="store_false")] = option(
        True, "skip what a scenario not met reports beside LQR: the best input within the "
        "actuator limit (for a plant affine in its state and input, the optimum of a "
        "quadratic program per sample and its certified MSE lower bound; else the best "
        "found by trajectory optimisation)")
    on_unreachable: Annotated[Literal["continue", "stop"], Cli()] = option(
        "continue", "when the search converges and the best design still misses the spec: "
        "continue the ladder with that design, or stop: reconsider the ranges until "
        "--max-reconsiderations, then the next controller")
    shared_dir: str | None = option(
        None, "a folder where the runs of a study share each scenario's LQR reference and "
        "best input (None: shared by the runs of this process only)")

    def __init__(self, **data: Any) -> None:
        with _as_config_error():
            super().__init__(**data)

    def __setattr__(self, name: str, value: Any) -> None:
        with _as_config_error():
            super().__setattr__(name, value)

    @classmethod
    def model_validate(cls, obj: Any, **kwargs: Any) -> RunConfig:
        if isinstance(obj, dict) and not kwargs:
            return cls(**obj)  # through __init__: one ConfigError
        with _as_config_error():
            return super().model_validate(obj, **kwargs)

    def replace(self, **changes: Any) -> RunConfig:
        """A copy with ``changes``, validated as every RunConfig is (``model_copy`` is not)."""
        return type(self)(**{**self.__dict__, **changes})

    @field_validator("plant")
    @classmethod
    def _a_plant(cls, value: Any) -> Any:
        if isinstance(value, str) or hasattr(value, "vector_field"):
            return value
        raise ValueError("must be a plant's name, module:PLANT, tf:..., or a plants.Plant")

    @field_validator("controllers")
    @classmethod
    def _families(cls, value: list[str] | None) -> list[str] | None:
        if value is None:
            return None
        families = [c.upper() for c in value]
        unknown = [c for c in families if c not in commandline.CONTROLLER_KINDS]
        if unknown or not families:
            raise ValueError(f"must name some of {', '.join(commandline.CONTROLLER_KINDS)}")
        return families

    def public(self) -> dict:
        """The options as JSON-ready values (a plant object by its name)."""
        out = dict(self.__dict__)
        if not isinstance(self.plant, str):
            out["plant"] = self.plant.name
        return out

    def monte_carlo(self) -> MonteCarloOptions:
        """The Monte Carlo every proposal of the run is judged by: its samples and seed, and
        its profile made noise-robust (every decision is judged with the noise band)."""
        from acjax import MonteCarloOptions
        from acjax.internal import profile_named

        profile = profile_named(self.profile).noise_robust()
        return MonteCarloOptions(samples=self.samples, seed=self.seed, profile=profile)

    def plant_object(self):
        """The plant, with the run's actuator limit where it gives one."""
        from acjax import resolve_plant

        return resolve_plant(self.plant, u_max=self.u_max)


@contextlib.contextmanager
def _as_config_error():
    """A pydantic ValidationError of the options as one ConfigError naming each option."""
    try:
        yield
    except ValidationError as exc:
        raise ConfigError(f"bad run options: {validation_text(exc, 'option')}") from None


def _cli_of(field) -> Cli | None:
    return next((m for m in field.metadata if isinstance(m, Cli)), None)


def _default_text(field, cli: Cli) -> str:
    """What the help says of the default: ``(default 10)``, ``(default: all)``, or nothing
    for a None that means "not given"."""
    if cli.default_text is not None:
        return f" (default: {cli.default_text})"
    return "" if field.is_required() or field.default is None else f" (default {field.default})"


def _checked_type(model: type[BaseModel], name: str, cli: Cli) -> Callable[[str], Any]:
    """An argparse type for ``name``: the text (a comma list with ``split``) validated as the
    field is, so the command line refuses what the model refuses, in one line."""
    field = model.model_fields[name]
    return _text_type(Annotated[field.annotation, *field.metadata], name, split=cli.split)


def _text_type(annotation: Any, name: str, *, split: bool = False) -> Callable[[str], Any]:
    """An argparse type: the text (a comma list with ``split``) validated as ``annotation``."""
    adapter = TypeAdapter(annotation)

    def check(text: str) -> Any:
        value: Any = [x.strip() for x in text.split(",") if x.strip()] if split else text
        try:
            return adapter.validate_python(value)
        except ValidationError as exc:
            raise argparse.ArgumentTypeError(exc.errors()[0]["msg"].lower()) from None

    check.__name__ = name  # argparse names the type in its own messages
    return check


def _choices(annotation) -> tuple | None:
    args = typing.get_args(annotation)
    if typing.get_origin(annotation) is Literal:
        return args
    return None


def add_options(parser: argparse.ArgumentParser, config_type: type[BaseModel] = RunConfig, *,
                exclude: tuple[str, ...] = ()) -> None:  # fmt: skip
    """Every field of ``config_type`` that has a :class:`Cli` (but ``exclude``) as a command-line
    option: its flag, checked type, choices, default and help."""
    groups: dict[tuple[str, str], argparse._ArgumentGroup] = {}
    for name, field in config_type.model_fields.items():
        cli = _cli_of(field)
        if cli is None or name in exclude:
            continue
        target = parser
        if cli.group is not None:
            target = groups.get(cli.group) or groups.setdefault(
                cli.group, parser.add_argument_group(*cli.group))
        if cli.add is not None:
            cli.add(target)
            continue
        flag = cli.flag or "--" + name.replace("_", "-")
        help_text = (field.description or "").replace("%", "%%")
        if cli.action is not None:
            target.add_argument(flag, dest=name, action=cli.action, help=help_text)
            continue
        default = _default_text(field, cli).replace("%", "%%")
        kwargs: dict[str, Any] = {"dest": name, "help": help_text + default}
        if field.is_required():
            kwargs["required"] = True
        else:
            kwargs["default"] = field.default
        choices = _choices(field.annotation)
        if choices:
            kwargs["choices"] = choices
        else:
            kwargs["type"] = cli.type or _checked_type(config_type, name, cli)
        if cli.metavar:
            kwargs["metavar"] = cli.metavar
        target.add_argument(flag, **kwargs)


def from_args(args: argparse.Namespace, config_type: type[BaseModel] = RunConfig,
              **overrides: Any) -> BaseModel:  # fmt: skip
    """The ``config_type`` of the options :func:`add_options` parsed into ``args``,
    ``overrides`` set instead (what a command sets itself: a sweep's model, seed and log
    path)."""
    values: dict[str, Any] = {}
    for name, field in config_type.model_fields.items():
        cli = _cli_of(field)
        if name in overrides or cli is None:
            continue
        if cli.read is not None:
            values[name] = cli.read(args)
        elif hasattr(args, name):
            values[name] = getattr(args, name)
    return config_type(**values, **overrides)
