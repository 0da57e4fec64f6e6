"""``acjax plot``: the figures of a design run and of a ControlEval task, checked by the
files written and the data drawn (not pixels)."""

from __future__ import annotations

import asyncio
import json

import control
import numpy as np
import pytest

from acjax.cli import main
from orchestrator import RunConfig, read_log, records, run_ladder
from orchestrator.controleval.study import ControlEvalConfig, run_controleval, task_outcomes
from orchestrator.log.schema import Proposal, RunConfigRecord, Trajectory
from orchestrator.studies import plot

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def run_log(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "dc.mcap"
    config = RunConfig(plant="dc_motor", controllers=["P"], scenarios=["I", "II"], samples=4,
                       max_iterations=3, min_iterations=3, max_reconsiderations=0,
                       out=str(out), limit=False)  # fmt: skip
    asyncio.run(run_ladder(config))
    return out


@pytest.fixture(scope="module")
def task_log(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ce") / "ControlEval"
    folder.mkdir()
    row = {"id": 0, "num": [19.95], "den": [1.0, 0.39], "phase_margin_min": 70.0,
           "settling_time_min": 0.005, "settling_time_max": 3.7, "steadystate_error_max": 1e-4,
           "gain_margin_min": 2.0, "overshoot_max": 20.0}  # fmt: skip
    (folder / "first_order_stable_fast_data.json").write_text(json.dumps([row]))
    config = ControlEvalConfig(paths=[str(folder)], out=str(folder.parent / "out"))
    result = asyncio.run(run_controleval(config, show_progress=False))
    return task_outcomes(result)[0]


def test_a_design_runs_pictures_are_written_and_listed(run_log, tmp_path, capsys):
    assert main(["plot", str(run_log), "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out.split()
    names = sorted(p.rsplit("/", 1)[1] for p in printed)
    assert names == ["iterations.png", "scenario-I-P.png", "scenario-II-P.png"]
    for path in printed:
        assert open(path, "rb").read(8) == PNG


def test_a_scenarios_figure_draws_the_band_the_mean_and_the_targets(run_log):
    import plants
    from acjax._metrics import PaperProfile

    messages, _ = read_log(run_log)
    trajectory = records(messages, Trajectory)[0]
    scenario = plot.scenarios_designed(messages)[trajectory.scenario]
    fig = plot.scenario_figure(trajectory, scenario, plants.get_plant("dc_motor"),
                               PaperProfile().noise_robust())  # fmt: skip
    ax_y, ax_u = fig.axes
    lines = {line.get_label(): line for line in ax_y.lines}
    assert np.allclose(lines["mean"].get_ydata(), trajectory.y_mean)
    target = plot._target(scenario["targets"], "overshoot")
    assert target == 10.0  # the dc motor's rung I: the paper's targets, logged as a spec
    overshoot = lines[f"overshoot target {target:g} %"].get_ydata()[0]
    e0 = abs(trajectory.y_mean[0])
    side = -np.sign(trajectory.y_mean[0])  # past the target, on the far side from the start
    assert overshoot == pytest.approx(side * target / 100 * e0)
    band = [p for p in ax_y.patches if p.get_label().startswith("settling band")][0]
    assert band.get_label() == f"settling band ±{0.05 * e0:.3g}"  # 5 % of |e0|, no noise
    assert ax_y.get_ylabel() == "theta" and "voltage" in ax_u.get_ylabel()
    assert ax_u.get_xlabel() == "time [s]" and "scenario I" in fig._suptitle.get_text()


def test_the_iterations_figure_has_every_proposal_and_the_targets(run_log):
    messages, _ = read_log(run_log)
    proposals = records(messages, Proposal)
    fig = plot.iterations_figure(proposals, plot.scenarios_designed(messages), "t")
    mse_ax = fig.axes[1]
    drawn = mse_ax.lines[0].get_ydata()
    assert np.allclose(drawn, [p.metrics["mse"] for p in proposals])
    assert np.allclose(mse_ax.lines[1].get_ydata(), 0.9)  # scenario I and II's MSE target
    boundaries = [line for line in fig.axes[0].lines if line.get_linestyle() == ":"]
    assert len(boundaries) == 1  # I -> II
    assert [ax.get_ylabel() for ax in fig.axes] == [
        "parameters", "MSE", "settling time [s]", "overshoot [%]"
    ]  # fmt: skip


def test_a_tasks_step_and_bode_figures_mark_the_spec_and_the_margins(task_log, tmp_path):
    paths = plot.plot_log(task_log.mcap, tmp_path)
    assert [p.name for p in paths] == ["step.png", "bode.png"]
    assert all(p.read_bytes()[:8] == PNG for p in paths)
    messages, _ = read_log(task_log.mcap)
    config = records(messages, RunConfigRecord)[0]
    step = plot.step_figure(messages, config, "t")
    (ax,) = step.axes
    window = [p for p in ax.patches if p.get_label().startswith("settling window")][0]
    lo, hi = window.get_x(), window.get_x() + window.get_width()
    assert lo == pytest.approx(0.005) and hi == pytest.approx(3.7)
    # the response drawn is the closed loop of the reported controller
    c = control.tf(task_log.controller.num, task_log.controller.den)
    closed = control.feedback(c * control.tf([19.95], [1.0, 0.39]), 1)
    line = ax.lines[0]
    expected = control.step_response(closed, T=line.get_xdata()).outputs
    assert np.allclose(line.get_ydata(), np.squeeze(expected), atol=1e-6)
    bode = plot.bode_figure(messages, config, "t")
    _, pm, _, wc = control.margin(c * control.tf([19.95], [1.0, 0.39]))
    labels = [line.get_label() for ax in bode.axes for line in ax.lines]
    assert f"phase margin {pm:.1f} deg at {wc:.3g} rad/s" in labels
    assert bode.axes[1].get_xlabel() == "frequency [rad/s]"
    assert bode.axes[0].get_ylabel() == "magnitude [dB]"


def test_plotting_a_file_that_is_no_log_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not mcap")
    assert main(["plot", str(bad)]) == 2
    assert "acjax: error:" in capsys.readouterr().err


def test_the_iterations_figure_draws_a_specs_margins_and_bounds():
    from orchestrator.log.schema import Proposal

    metrics = {"mse": 0.1, "settling_time": 1.0, "overshoot": 5.0, "phase_margin": 60.0,
               "gain_margin": None}  # fmt: skip
    proposals = [Proposal(scenario="I", controller="PI", iteration=i, params={"Kp": 1.0 * i},
                          metrics=metrics, stable_fraction=1.0, score=1.0)
                 for i in (1, 2)]  # fmt: skip
    targets = {"bounds": [{"metric": "phase_margin", "lower": 45.0, "upper": None},
                          {"metric": "settling_time", "lower": 1.0, "upper": 2.0}]}  # fmt: skip
    fig = plot.iterations_figure(proposals, {"I": {"targets": targets}}, "t")
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels[-2:] == ["gain margin", "phase margin"]
    target_line = fig.axes[-1].get_lines()[1].get_ydata()
    assert list(target_line) == [45.0, 45.0]
    assert plot._target(targets, "settling_time") == 2.0
    assert plot._target({"mse": 0.9}, "mse") == 0.9 and plot._target(None, "mse") is None
