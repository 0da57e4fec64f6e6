"""A run option is defined once: a field added to RunConfig is a command-line option with its
help and checked type, is validated from Python, and is logged in the MCAP's /run/config."""

from __future__ import annotations

import argparse
import asyncio
from typing import Annotated

import pytest
from pydantic import Field

from acjax import ConfigError
from orchestrator import read_log, records, run_ladder
from orchestrator.log.schema import RunConfigRecord
from orchestrator.options import Cli, RunConfig, add_options, from_args, option


class WithSampleTime(RunConfig):
    """A run option a later feature adds."""

    sample_time: Annotated[float | None, Field(gt=0, allow_inf_nan=False), Cli()] = option(
        None, "the controller's sample time [s]")


def _parser(model=RunConfig) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="acjax run")
    add_options(parser, model)
    return parser


def test_a_new_field_is_an_option_a_check_and_a_logged_value(tmp_path, capsys):
    parser = _parser(WithSampleTime)
    assert "--sample-time SAMPLE_TIME" in parser.format_help()
    assert "the controller's sample time [s]" in parser.format_help()
    args = parser.parse_args(["--plant", "dc_motor", "--sample-time", "0.01"])
    config = from_args(args, WithSampleTime, out=str(tmp_path / "r.mcap"), controllers=["P"],
                       scenarios=["I"], max_iterations=2, max_reconsiderations=0, samples=4,
                       limit=False)  # fmt: skip
    assert config.sample_time == 0.01
    with pytest.raises(SystemExit):
        parser.parse_args(["--plant", "dc_motor", "--sample-time", "-1"])
    assert "argument --sample-time: input should be greater than 0" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="option sample_time"):
        WithSampleTime(plant="dc_motor", sample_time=float("nan"))
    asyncio.run(run_ladder(config))
    (logged,) = records(read_log(config.out)[0], RunConfigRecord)
    assert logged.model_extra["sample_time"] == 0.01 and logged.samples == 4


def test_the_command_line_and_python_share_defaults_and_bounds(capsys):
    args = _parser().parse_args(["--plant", "dc_motor"])
    assert from_args(args) == RunConfig(plant="dc_motor")
    for argv, field in ((["--samples", "0"], "samples"), (["--seed", "-1"], "seed"),
                        (["--noise", "nan"], "noise"), (["--max-iterations", "x"],
                        "max_iterations")):  # fmt: skip
        with pytest.raises(SystemExit):
            _parser().parse_args(["--plant", "dc_motor", *argv])
        assert f"argument {argv[0]}: " in capsys.readouterr().err
        value = argv[1] if field == "max_iterations" else float(argv[1])
        with pytest.raises(ConfigError, match=f"option {field}"):
            RunConfig(plant="dc_motor", **{field: value})
    config = RunConfig(plant="dc_motor")
    with pytest.raises(ConfigError, match="option samples"):
        config.samples = 0  # checked on assignment too
