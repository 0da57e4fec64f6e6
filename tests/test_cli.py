"""The acjax command line, run as a real subprocess where output format matters."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from acjax.cli import main


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "acjax.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_simulate_json_reproduces_a_paper_row():
    proc = run(
        "simulate",
        "--plant",
        "ball_beam",
        "--controller",
        "FSF",
        "--param",
        "K1=5",
        "--param",
        "K2=10",
        "--param",
        "K3=50",
        "--param",
        "K4=5",
        "--samples",
        "1",
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["plant"] == "ball_beam" and data["controller"] == "FSF"
    assert data["params"] == {"K1": 5.0, "K2": 10.0, "K3": 50.0, "K4": 5.0}
    assert data["scenario"] == "I" and data["samples"] == 1 and data["profile"] == "paper"
    assert round(data["metrics"]["mse"]["mean"], 4) == 0.0728
    assert data["stable_fraction"] == 1.0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--plant", "segway", "--controller", "P"], "valid: dc_motor, ball_beam"),
        (["--plant", "dc_motor", "--controller", "LQG"], "valid: P, PI, PD, PID, FSF"),
        (["--plant", "dc_motor", "--controller", "P", "--param", "Kd=1"], "valid: Kp"),
        (["--plant", "dc_motor", "--controller", "P", "--param", "Kp=1e9"], "|Kp| <= 1e+06"),
        (["--plant", "dc_motor", "--controller", "P", "--param", "Kp=abc"], "not a number"),
        (["--plant", "dc_motor", "--controller", "PI", "--param", "Kp=1"], "needs --param"),
        (
            ["--plant", "dc_motor", "--controller", "P", "--param", "Kp=1", "--scenario", "IX"],
            "valid: nominal, I, II, III",
        ),
        (
            ["--plant", "dc_motor", "--controller", "P", "--param", "Kp=1", "--samples", "0"],
            "between 1 and",
        ),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, message, capsys):
    assert main(["simulate", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_plot_writes_a_png(tmp_path):
    out = tmp_path / "mc.png"
    code = main(
        [
            "simulate",
            "--plant",
            "dc_motor",
            "--controller",
            "P",
            "--param",
            "Kp=12.75",
            "--samples",
            "5",
            "--scenario",
            "II",
            "--plot",
            str(out),
        ]
    )
    assert code == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_every_subcommand_has_help():
    for cmd in (["simulate"], ["bench", "mc"], ["plants"]):
        proc = run(*cmd, "--help")
        assert proc.returncode == 0 and "usage:" in proc.stdout


def test_readable_table(capsys):
    assert (
        main(
            [
                "simulate",
                "--plant",
                "dc_motor",
                "--controller",
                "P",
                "--param",
                "Kp=12.75",
                "--samples",
                "1",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert (
        "settling time [s]" in out
        and "3.7600" in out
        and "spec: stable >= 1, mse <= 0.9" in out
        and "missed: mse 0.9" in out
    )
