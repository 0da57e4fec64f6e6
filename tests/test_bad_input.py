"""Every command given a bad file or folder: a missing one, one of the wrong kind, a
truncated one and an empty folder each get one line naming it on stderr and exit 2, never a
traceback, and never a silent success."""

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
