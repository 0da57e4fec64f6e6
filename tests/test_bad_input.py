"""Every command given a bad file or folder: a missing one, one of the wrong kind, a
truncated one and an empty folder each get one line naming it on stderr and exit 2, never a
traceback, and never a silent success. Likewise a number out of its option's range and a
bound that no design can meet, refused before any work."""

from __future__ import annotations

import pytest

from acjax.cli import main
from orchestrator.log.mcap import RunLog, read_log
from orchestrator.log.schema import Proposal, RunConfigRecord


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad")
    (root / "empty").mkdir()
    (root / "text.mcap").write_text("this is not an MCAP file\n")
    (root / "blank.mcap").write_bytes(b"")
    log = RunLog(root / "run.mcap")
    log.write(RunConfigRecord(plant="dc_motor", controllers=["P"]))
    log.write(Proposal(scenario="I", controller="P", iteration=1, params={"Kp": 10.0},
                       metrics={"mse": 1.0}, stable_fraction=1.0, score=1.0))  # fmt: skip
    log.close()
    data = (root / "run.mcap").read_bytes()
    (root / "cut-head.mcap").write_bytes(data[:12])  # the magic and part of the header
    (root / "cut-tail.mcap").write_bytes(data[: len(data) - 40])  # a killed run
    (root / "text.yaml").write_text("id: [unclosed\n")
    (root / "text.json").write_text('[{"id": 0, "num": [1.0]')
    (root / "list.yaml").write_text("- just\n- a list\n")
    return root


def _one_line_error(capsys, argv: list[str], *needles: str) -> str:
    code = main(argv)
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert code == 2, (argv, captured.out[-500:], err[-2000:])
    assert len(err.splitlines()) == 1 and err.startswith("acjax: error:"), err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, (needle, err)
    return err


BAD_LOGS = ["missing.mcap", "text.mcap", "blank.mcap", "cut-head.mcap", "empty"]


@pytest.mark.parametrize("name", BAD_LOGS)
def test_log_show_refuses_what_is_no_run_log(files, capsys, name):
    _one_line_error(capsys, ["log", "show", str(files / name)], name)


@pytest.mark.parametrize("name", BAD_LOGS)
def test_plot_refuses_what_is_no_run_log(files, capsys, name):
    _one_line_error(capsys, ["plot", str(files / name), "--out", str(files / "p")], name)


@pytest.mark.parametrize("name", BAD_LOGS)
def test_compare_refuses_what_is_no_run_log(files, capsys, name):
    argv = ["compare", "--plant", "dc_motor", "--run", str(files / name), "--samples", "2"]
    _one_line_error(capsys, argv, name)


def test_compare_refuses_a_run_of_another_plant(files, capsys):
    argv = ["compare", "--plant", "ball_beam", "--run", str(files / "run.mcap")]
    _one_line_error(capsys, argv, "run.mcap", "dc_motor")


@pytest.mark.parametrize("name", [*BAD_LOGS, "missing-folder"])
def test_report_refuses_what_is_no_study_or_run(files, capsys, name):
    _one_line_error(capsys, ["report", str(files / name), "--out", str(files / "r")], name)


def test_report_of_a_damaged_manifest_says_so(files, tmp_path, capsys):
    (tmp_path / "manifest.json").write_text('{"study": {"kind": "sweep"}, "runs": ')
    _one_line_error(capsys, ["report", str(tmp_path)], "manifest.json", "damaged")


def test_log_show_recovers_a_killed_runs_log_and_says_so(files, capsys):
    assert read_log(files / "cut-tail.mcap")[1] is False
    assert main(["log", "show", str(files / "cut-tail.mcap")]) == 0
    captured = capsys.readouterr()
    assert "=== RUN dc_motor" in captured.out and "was not finished" in captured.err


@pytest.mark.parametrize("name", ["missing.yaml", "text.yaml", "list.yaml", "empty"])
def test_simulate_refuses_a_bad_scenario_file(files, capsys, name):
    argv = ["simulate", "--plant", "dc_motor", "--controller", "P", "--param", "Kp=1",
            "--samples", "2", "--scenario", str(files / name)]  # fmt: skip
    _one_line_error(capsys, argv, name)


@pytest.mark.parametrize("name", ["missing.json", "text.json", "text.yaml", "empty"])
def test_controleval_refuses_a_bad_task_path(files, capsys, name):
    _one_line_error(capsys, ["controleval", str(files / name), "--out", str(files / "c")], name)


@pytest.mark.parametrize("name", ["missing.yaml", "text.yaml", "list.yaml", "empty"])
@pytest.mark.parametrize("command", ["run", "sweep", "controleval"])
def test_every_study_command_refuses_a_bad_models_file(files, capsys, command, name):
    argv = {
        "run": ["run", "--plant", "dc_motor", "--model", "m", "--out", str(files / "o.mcap")],
        "sweep": ["sweep", "--plant", "dc_motor", "--models", "m", "--out", str(files / "s")],
        "controleval": ["controleval", str(files / "empty"), "--model", "m"],
    }[command]
    _one_line_error(capsys, [*argv, "--models-file", str(files / name)], name)


@pytest.mark.parametrize("name", ["missing", "empty", "text.mcap"])
def test_sweep_refuses_a_bad_replay_folder(files, capsys, name):
    argv = ["sweep", "--plant", "dc_motor", "--controllers", "P", "--models", "builtin",
            "--seeds", "1", "--replay", str(files / name), "--out", str(files / "rs")]  # fmt: skip
    _one_line_error(capsys, argv, name)


BAD_NUMBERS = [
    (["run", "--plant", "dc_motor", "--seed", "-1"], "--seed", "greater than or equal to 0"),
    (["simulate", "--plant", "dc_motor", "--controller", "P", "--param", "Kp=1", "--seed", "-3"],
     "--seed", "must be >= 0"),
    (["run", "--plant", "dc_motor", "--target-ts", "nan"], "--target-ts",
     "greater than or equal to 0"),
    (["run", "--plant", "dc_motor", "--max-iterations", "5.0"], "--max-iterations",
     "must be an integer"),
    (["run", "--plant", "dc_motor", "--target-os", "-1"], "--target-os",
     "greater than or equal to 0"),
    (["run", "--plant", "dc_motor", "--min-iterations", "-1"], "--min-iterations",
     "greater than or equal to 0"),
    (["run", "--plant", "dc_motor", "--max-reconsiderations", "-2"], "--max-reconsiderations",
     "greater than or equal to 0"),
    (["run", "--plant", "dc_motor", "--samples", "1e3"], "--samples", "must be an integer"),
    (["run", "--plant", "dc_motor", "--noise", "inf"], "--noise", "finite number"),
    (["design", "tf:[1]/[1,1]", "--spec", "overshoot<=5", "--dt", "0"], "--dt", "> 0"),
    (["export", "run.mcap", "--dt", "-0.01"], "--dt", "> 0"),
    (["serve-local", "--port", "99999"], "--port", "1 to 65535"),
    (["simulate", "--plant", "dc_motor", "--controller", "PID", "--param", "Kp=1",
      "--derivative-filter", "-1"], "--derivative-filter", "must be >= 0"),
    (["sweep", "--plant", "dc_motor", "--models", "builtin", "--ray-retries", "-1"],
     "--ray-retries", "must be >= 0"),
]  # fmt: skip


@pytest.mark.parametrize(("argv", "flag", "why"), BAD_NUMBERS)
def test_a_bad_number_is_refused_by_its_option_before_any_work(capsys, argv, flag, why):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"error: argument {flag}: " in err and why in err and "Traceback" not in err


@pytest.mark.parametrize(("argv", "needle"), [
    (["design", "tf:[1]/[1,1]", "--spec", "overshoot<=-5"], "overshoot is at least 0"),
    (["run", "--plant", "dc_motor", "--spec", "mse<=-1"], "mse is at least 0"),
    (["run", "--plant", "dc_motor", "--spec", "stable>=2"], "stable is at most 1"),
])  # fmt: skip
def test_a_bound_no_design_can_meet_is_refused(capsys, argv, needle):
    _one_line_error(capsys, argv, "can never be met", needle)


@pytest.mark.parametrize(("options", "needle"), [
    ({"seed": -1}, "option seed: Input should be greater than or equal to 0"),
    ({"samples": 0}, "option samples: Input should be greater than or equal to 1"),
    ({"samples": 2.0}, "option samples: Value error, must be an integer"),
    ({"seed": True}, "option seed: Value error, must be an integer"),
    ({"targets": {"rise": 1.0}}, "option targets.rise"),
    ({"min_iterations": -1}, "option min_iterations: Input should be greater than or equal"),
    ({"targets": {"mse": float("nan")}}, "option targets.mse: Input should be greater than"),
    ({"on_unreachable": "later"}, "option on_unreachable: Input should be 'continue' or 'stop'"),
    ({"controllers": ["LQG"]}, "option controllers: Value error, must name some of P, PI"),
])  # fmt: skip
def test_a_run_config_refuses_bad_options_from_python(options, needle):
    from acjax import ConfigError
    from orchestrator import RunConfig

    with pytest.raises(ConfigError, match=needle):
        RunConfig(plant="dc_motor", **options)
