"""The controller handed over is the one the Monte Carlo ran: its discrete law C(z) against
the simulator's own PID, the generated Python module and the C header (compiled with the
system compiler) against the simulator's commands step for step, a NumPy replay of the
exported law on the plant against the run's metrics, and ``acjax export`` end to end."""

from __future__ import annotations

import importlib.util
import json

import control
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.signal import lfilter

import acjax
import plants
from acjax._reference import dc_motor as dc_motor_field
from acjax.cli import main
from acjax.export import c_source, controller_design, discrete_law, pid_discrete_tf
from orchestrator import load_design

DC = plants.get_plant("dc_motor")
GAINS = {"P": {"Kp": 9.0}, "PI": {"Kp": 9.0, "Ki": 2.0}, "PD": {"Kp": 9.0, "Kd": 1.5},
         "PID": {"Kp": 9.0, "Ki": 2.0, "Kd": 1.5}}  # fmt: skip
#: the DC motor's rung I, with a command that saturates at +-24 V at first
NOMINAL = acjax.Scenario(id="n", initial_condition_range=(np.pi, np.pi), horizon=4.0, dt=0.01,
                         solver="euler")  # fmt: skip


def _simulated(family: str, scenario=NOMINAL, plant=DC, params=None):
    params = params or GAINS[family]
    run = acjax.evaluate(plant, family, params, scenario, samples=1, record=True)
    return run, run.y[0, 0], run.u[0, 0]


def _module(law: dict, tmp_path):
    path = tmp_path / "controller.py"
    path.write_text(acjax.export.python_source(law))
    spec = importlib.util.spec_from_file_location("exported_controller", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("family", ["P", "PI", "PD", "PID"])
@pytest.mark.parametrize("tau", [0.0, 0.05])
def test_c_of_z_is_the_simulators_law(family, tau):
    dt = 0.01
    controller = acjax.make_controller(family, DC, derivative_filter_tau=tau)
    gains = jnp.asarray(list(GAINS[family].values()))
    rng = np.random.default_rng(1)
    errors = np.concatenate([[0.0], rng.normal(size=200)])  # e_-1 = e_0: zero start
    state, simulated = controller.init_state(), []
    for e in errors:
        u, state = controller(gains, state, jnp.asarray(e), None, jnp.asarray(dt))
        simulated.append(float(u))
    num, den = pid_discrete_tf(family, GAINS[family], dt, tau)
    assert len(num) == len(den) and den[0] == 1.0
    np.testing.assert_allclose(lfilter(num, den, errors), simulated, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("family", ["P", "PI", "PD", "PID"])
def test_the_python_module_gives_the_simulators_commands(family, tmp_path):
    _, y, u = _simulated(family)
    assert np.max(np.abs(u)) == DC.u_max  # the clip is part of the law
    law = discrete_law(family, GAINS[family], DC, dt=NOMINAL.dt)
    controller = _module(law, tmp_path).Controller()
    ours = [controller.step(v) for v in y]
    np.testing.assert_allclose(ours, u, rtol=0, atol=1e-12)
    controller.reset()  # a reset controller starts as the Monte Carlo's
    assert controller.step([y[0]]) == pytest.approx(u[0], abs=1e-12)


def test_the_python_module_of_state_feedback_gives_the_simulators_commands(tmp_path):
    plant = plants.get_plant("tf:[1]/[1,1]")  # one state: the output itself
    _, y, u = _simulated("FSF", NOMINAL.model_copy(update={"dt": 0.01}), plant, {"K1": 3.0})
    controller = _module(discrete_law("FSF", {"K1": 3.0}, plant, dt=0.01), tmp_path).Controller()
    np.testing.assert_allclose([controller.step([v]) for v in y], u, rtol=0, atol=1e-12)


@pytest.mark.parametrize("family", ["PI", "PID"])
def test_the_c_header_compiles_and_gives_the_simulators_commands(family, compiled_controller):
    _, y, u = _simulated(family)
    header = c_source(discrete_law(family, GAINS[family], DC, dt=NOMINAL.dt))
    np.testing.assert_allclose(compiled_controller(header, y[:, None], 0.0), u, rtol=0,
                               atol=1e-12)  # fmt: skip


def test_a_numpy_replay_of_the_exported_law_gives_the_runs_metrics(tmp_path):
    run, y, u = _simulated("PID")
    controller = _module(discrete_law("PID", GAINS["PID"], DC, dt=NOMINAL.dt),
                         tmp_path).Controller()  # fmt: skip
    x, p, dt = np.array(DC.x0, float), np.array(DC.nominal_params), NOMINAL.dt
    ys, errors = [], []
    for _ in range(round(NOMINAL.horizon / dt)):  # Euler, the command held over the step
        ys.append(x[DC.output_index])
        errors.append(-x[DC.output_index])
        x = x + dt * dc_motor_field(x, controller.step(x[DC.output_index]), p)
    np.testing.assert_allclose(ys, y, rtol=1e-9, atol=1e-12)
    assert np.mean(np.square(errors)) == pytest.approx(run.means()["mse"], rel=1e-9)


def test_the_design_carries_its_law_and_a_proper_c_of_s():
    design = controller_design("PD", {"Kp": 2.0, "Kd": 0.5}, DC, dt=0.01)
    law = design["law"]
    assert law["dt"] == 0.01 and law["u_max"] == 24.0 and law["anti_windup"] == "none"
    assert law["discrete"]["num"] == pytest.approx([2.0 + 50.0, -50.0])
    assert law["discrete"]["den"] == pytest.approx([1.0, 0.0])
    # C(s) only as the proper approximation: Kp + Kd s / (dt s + 1)
    assert design["num"] == pytest.approx([2.0 * 0.01 + 0.5, 2.0]) and design["den"] == [0.01, 1]


def test_acjax_export_hands_over_the_checked_law(tmp_path, capsys):
    out = tmp_path / "p.mcap"
    assert main(["run", "--plant", "tf:[1]/[1,1]", "--controllers", "PI", "--spec",
                 "settling_time<=2, overshoot<=10", "--scenarios", "I", "--samples", "8",
                 "--max-iterations", "6", "--max-reconsiderations", "0", "--no-limit",
                 "--out", str(out), "--json"]) == 0  # fmt: skip
    summary = json.loads(capsys.readouterr().out)
    params = summary["scenarios"][-1]["best_params"]
    assert main(["export", str(out)]) == 0
    text = capsys.readouterr().out
    assert "the law the Monte Carlo checked, every 0.01 s" in text and "C(z) = " in text
    assert "not what was checked" in text
    assert main(["export", str(out), "--dt", "0.05"]) == 0
    assert "NOT CHECKED" in capsys.readouterr().out
    assert main(["export", str(out), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    num, den = pid_discrete_tf("PI", params, 0.01)
    assert data["law"]["discrete"] == {"num": num, "den": den, "dt": 0.01}
    c = load_design(out)
    assert c.dt == 0.01 and np.allclose(c.num[0][0], num) and np.allclose(c.den[0][0], den)
    markers = {"c": "double acjax_ctrl_step(acjax_ctrl *c", "python": "class Controller"}
    for fmt, marker in markers.items():
        path = tmp_path / f"ctrl.{fmt}"
        assert main(["export", str(out), "--format", fmt, "--output", str(path)]) == 0
        assert marker in path.read_text()
    capsys.readouterr()


#: a set-point step that saturates a first-order plant limited to |u| <= 2
LIMITED = plants.transfer_function([1.0], [1.0, 1.0], u_max=2.0, horizon=6.0, dt=0.01)
STEP = acjax.Scenario(id="step", initial_condition_range=(0.0, 0.0), reference=1.0,
                      horizon=6.0, dt=0.01, solver="rk4")  # fmt: skip
PI_FAST = {"Kp": 5.0, "Ki": 5.0}


@pytest.mark.parametrize("anti_windup", ["none", "clamp", "back-calculation"])
def test_anti_windup_is_simulated_and_exported_as_one_law(anti_windup, tmp_path,
                                                           compiled_controller):
    controller = acjax.make_controller("PI", LIMITED, anti_windup=anti_windup)
    run = acjax.evaluate(LIMITED, controller, PI_FAST, STEP, samples=1, record=True)
    y, u = run.y[0, 0], run.u[0, 0]
    assert np.max(np.abs(u)) == 2.0  # the command is clipped at the start
    law = discrete_law("PI", PI_FAST, LIMITED, dt=STEP.dt, anti_windup=anti_windup)
    assert law["anti_windup"] == anti_windup and anti_windup in law["anti_windup_law"]
    python = _module(law, tmp_path).Controller()
    np.testing.assert_allclose([python.step(v, target=1.0) for v in y], u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled_controller(c_source(law), y[:, None], 1.0), u, rtol=0,
                               atol=1e-12)  # fmt: skip


def test_anti_windup_stops_the_wound_up_overshoot():
    overshoot = {
        law: acjax.evaluate(LIMITED, acjax.make_controller("PI", LIMITED, anti_windup=law),
                            PI_FAST, STEP, samples=1).means()["overshoot"]
        for law in ("none", "clamp", "back-calculation")
    }  # fmt: skip
    assert overshoot["none"] > 5.0  # the integral wound up while the command was clipped
    assert overshoot["clamp"] < 0.5 * overshoot["none"]
    assert overshoot["back-calculation"] < 0.5 * overshoot["none"]


def test_a_run_with_a_limit_anti_windup_and_a_sample_time_hands_them_over(tmp_path, capsys):
    out = tmp_path / "aw.mcap"
    assert main(["run", "--plant", "tf:[1]/[1,1]", "--controllers", "PI", "--u-max", "2",
                 "--anti-windup", "clamp", "--controller-dt", "0.05",
                 "--spec", "settling_time<=2, overshoot<=10",
                 "--scenarios", "I", "--samples", "8", "--max-iterations", "6",
                 "--max-reconsiderations", "0", "--no-limit", "--out", str(out),
                 "--json"]) == 0  # fmt: skip
    summary = json.loads(capsys.readouterr().out)
    law = summary["scenarios"][-1]["design"]["law"]
    assert law["u_max"] == 2.0 and law["anti_windup"] == "clamp" and law["dt"] == 0.05
    assert main(["export", str(out), "--format", "c"]) == 0
    code = capsys.readouterr().out
    assert "c->integral = previous;" in code and "e * 0.05;" in code
    assert main(["run", "--plant", "tf:[1]/[1,1]", "--controllers", "PI", "--controller-dt",
                 "0.0123", "--spec", "settling_time<=2", "--out", str(tmp_path / "x.mcap")]) == 2
    assert "whole number of integration steps" in capsys.readouterr().err


def test_a_controller_sample_time_is_simulated_and_exported(tmp_path):
    plant = plants.transfer_function([2.0], [1.0, 3.0, 2.0], horizon=8.0, dt=0.005)
    step = acjax.Scenario(id="s", initial_condition_range=(0.0, 0.0), reference=1.0,
                          horizon=8.0, dt=0.005, solver="rk4")  # fmt: skip
    params, ts = {"Kp": 2.0, "Ki": 1.5}, 0.05  # the controller at 20 Hz, the plant at 200
    sampled = acjax.make_controller("PI", plant, every=10)
    run = acjax.evaluate(plant, sampled, params, step, samples=1, record=True)
    y, u = run.y[0, 0], run.u[0, 0]
    assert np.all(u.reshape(-1, 10) == u[::10, None])  # held between samples
    # the exported law at TS, fed the output only at the samples, gives the held commands
    controller = _module(discrete_law("PI", params, plant, dt=ts), tmp_path).Controller()
    np.testing.assert_allclose([controller.step(v, target=1.0) for v in y[::10]], u[::10],
                               rtol=0, atol=1e-12)  # fmt: skip
    # and the loop is python-control's: the plant held over TS (zero-order hold) and C(z)
    loop = control.feedback(control.tf(*pid_discrete_tf("PI", params, ts), ts)
                            * control.c2d(control.tf([2.0], [1.0, 3.0, 2.0]), ts), 1)
    reference = control.step_response(loop, T=np.arange(0, 8.0, ts)).outputs
    np.testing.assert_allclose(y[::10], np.squeeze(reference), atol=1e-8)
    with pytest.raises(acjax.ConfigError, match="whole number of integration steps"):
        from acjax._controllers import sample_steps

        sample_steps(0.0123, 0.005)


def test_export_re_checks_a_runs_design_at_another_sample_time(tmp_path, capsys):
    out = tmp_path / "p.mcap"
    assert main(["run", "--plant", "tf:[1]/[1,1]", "--controllers", "PI", "--spec",
                 "settling_time<=2, overshoot<=10", "--samples", "8", "--max-iterations", "6",
                 "--max-reconsiderations", "0", "--no-limit", "--out", str(out),
                 "--json"]) == 0  # fmt: skip
    summary = json.loads(capsys.readouterr().out)
    assert main(["export", str(out), "--dt", "0.01", "--json"]) == 0
    same = json.loads(capsys.readouterr().out)["check"]
    # at the run's own rate the re-check is the run: the same draws, the same metrics
    last = summary["scenarios"][-1]
    assert [r["scenario"] for r in same] == ["I", "II", "III"]
    assert same[-1]["metrics"]["mse"] == pytest.approx(last["best_metrics"]["mse"], rel=1e-12)
    assert main(["export", str(out), "--dt", "0.5"]) == 0  # 2 Hz: far too slow for it
    text = capsys.readouterr().out
    assert "re-checked at 0.5 s" in text and "NOT CHECKED" in text
    assert main(["export", str(out), "--dt", "0.5", "--json"]) == 0
    slow = json.loads(capsys.readouterr().out)["check"]
    assert slow[0]["metrics"]["mse"] > same[0]["metrics"]["mse"]
    # a rate that is no whole number of the rungs' steps: the law at it, no re-check
    assert main(["export", str(out), "--dt", "0.015"]) == 0
    text = capsys.readouterr().out
    assert "C(z) = " in text and "I: not re-checked: the controller's sample time" in text


def test_state_feedback_follows_a_set_point_in_the_exported_code_too(tmp_path, compiled_controller):
    plant = plants.transfer_function([1.0], [1.0, 1.0], horizon=6.0, dt=0.01)  # x = y
    step = STEP.model_copy(update={"reference": 0.5})
    run = acjax.evaluate(plant, "FSF", {"K1": 3.0}, step, samples=1, record=True)
    y, u = run.y[0, 0], run.u[0, 0]
    assert y[-1] == pytest.approx(0.5, abs=1e-6)  # the rest point's feedforward holds it
    law = discrete_law("FSF", {"K1": 3.0}, plant, dt=0.01)
    assert law["rest_state"] == pytest.approx([1.0]) and law["rest_input"] == pytest.approx(1.0)
    python = _module(law, tmp_path).Controller()
    np.testing.assert_allclose([python.step([v], target=0.5) for v in y], u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled_controller(c_source(law), y[:, None], 0.5), u, rtol=0,
                               atol=1e-12)  # fmt: skip


def test_back_calculation_stays_bounded_when_the_integral_is_fast(tmp_path, compiled_controller):
    params = {"Kp": 0.01, "Ki": 10.0}  # Ki dt / Kp = 10: an unbounded correction would ring
    controller = acjax.make_controller("PI", LIMITED, anti_windup="back-calculation")
    run = acjax.evaluate(LIMITED, controller, params, STEP, samples=1, record=True)
    y, u = run.y[0, 0], run.u[0, 0]
    assert np.all(np.isfinite(u)) and run.means()["stable"] == 1.0
    law = discrete_law("PI", params, LIMITED, dt=STEP.dt, anti_windup="back-calculation")
    python = _module(law, tmp_path).Controller()
    np.testing.assert_allclose([python.step(v, target=1.0) for v in y], u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled_controller(c_source(law), y[:, None], 1.0), u, rtol=0,
                               atol=1e-12)  # fmt: skip


@pytest.mark.parametrize("anti_windup", ["none", "clamp", "back-calculation"])
def test_code_for_an_unlimited_actuator_has_no_clip(anti_windup, tmp_path, compiled_controller):
    plant = plants.transfer_function([1.0], [1.0, 1.0], u_max=float("inf"))
    law = discrete_law("PI", PI_FAST, plant, dt=0.01, anti_windup=anti_windup)
    assert "u > inf" not in c_source(law)  # no clip: the comment alone says |u| <= inf
    out = compiled_controller(c_source(law), np.array([[1.0], [0.5]]), 0.0)
    np.testing.assert_allclose(out, [-5.0 - 0.05, -2.5 - 0.075], rtol=1e-12)
    assert _module(law, tmp_path).Controller().step(1.0) == pytest.approx(-5.05)


def test_one_sample_of_computation_delay_is_simulated_and_exported(tmp_path, compiled_controller):
    plant = plants.transfer_function([2.0], [1.0, 3.0, 2.0], horizon=8.0, dt=0.005)
    step = acjax.Scenario(id="s", initial_condition_range=(0.0, 0.0), reference=1.0,
                          horizon=8.0, dt=0.005, solver="rk4")  # fmt: skip
    params, ts = {"Kp": 2.0, "Ki": 1.5}, 0.05
    late = acjax.make_controller("PI", plant, every=10, compute_delay=True)
    run = acjax.evaluate(plant, late, params, step, samples=1, record=True)
    y, u = run.y[0, 0], run.u[0, 0]
    assert np.all(u[:10] == 0.0)  # nothing computed is applied before the second sample
    law = discrete_law("PI", params, plant, dt=ts, compute_delay=True)
    python = _module(law, tmp_path).Controller()
    np.testing.assert_allclose([python.step(v, target=1.0) for v in y[::10]], u[::10],
                               rtol=0, atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(compiled_controller(c_source(law), y[::10, None], 1.0), u[::10],
                               rtol=0, atol=1e-12)  # fmt: skip
    # the law hands over C(z) z^-1, and the loop is python-control's with it
    assert law["discrete"]["num"][0] == 0.0 and law["discrete"]["den"][-1] == 0.0
    c = control.tf(law["discrete"]["num"], law["discrete"]["den"], ts)
    np.testing.assert_allclose(
        (c * control.tf([1.0, 0.0], [1.0], ts)).minreal().num[0][0],
        control.tf(*pid_discrete_tf("PI", params, ts), ts).num[0][0])
    loop = control.feedback(c * control.c2d(control.tf([2.0], [1.0, 3.0, 2.0]), ts), 1)
    reference = control.step_response(loop, T=np.arange(0, 8.0, ts)).outputs
    np.testing.assert_allclose(y[::10], np.squeeze(reference), atol=1e-8)
