"""A linear loop judged as it would run: the set-point step with the command clipped at the
actuator limit (the batched JAX loop against ``scipy.integrate.solve_ivp``), the worst case
over the extremes of the uncertainty box, and a sampled controller C(z) on the
zero-order-hold plant (against python-control's discrete loop), handed over as the C(z)
that was judged (C and Python code replayed on the sampled loop)."""

from __future__ import annotations

import importlib.util
import json
import math

import control
import numpy as np
import pytest
import scipy.linalg

from acjax._loops import (
    clipped_continuous_response,
    expm,
    observable_ss,
    output_ss,
    pid_tf,
    step_metrics,
)
from acjax.cli import main
from acjax.errors import ConfigError
from acjax.linear import LoopEvaluator, judge, plant_task
from acjax.loops import LOOP_CONTROLLERS
from orchestrator import load_design

PLANT, SPEC = "tf:[4]/[1,2,4]", "phase_margin>=45, settling_time<=4"
#: (family, parameters) on PLANT, each asking for more than a limit of 2: a derivative kick
#: far beyond it, a PI whose integral winds up, a lead-lag, a gain
DESIGNS = [("PID", [1.95, 1.93, 0.5]), ("PI", [3.0, 2.0]), ("LEADLAG", [3.0, 3.0, 2.0]),
           ("P", [2.5])]  # fmt: skip
#: the metrics the two judges compare
COMPARED = ("max_pole_real", "phase_margin", "gain_margin", "steady_state_error", "overshoot",
            "control_peak")  # fmt: skip


def _both(task, family, values):
    """The batched loop metrics and the python-control judge's of one design."""
    evaluator = LoopEvaluator(task, LOOP_CONTROLLERS[family])
    batch = {k: float(v[0]) for k, v in evaluator(np.array([values])).items()}
    params = dict(zip(evaluator.controller.params, values, strict=True))
    return batch, judge(task, *evaluator.transfer_function(params))


#: (family, parameters, anti-windup): every design without one, the integrating ones with
#: each law
WINDUP_DESIGNS = [(f, v, "none") for f, v in DESIGNS] + [
    (f, v, law) for f, v in DESIGNS if LOOP_CONTROLLERS[f].integrating
    for law in ("clamp", "back-calculation")]  # fmt: skip


@pytest.mark.parametrize(("family", "values", "anti_windup"), WINDUP_DESIGNS)
def test_the_clipped_step_agrees_with_solve_ivp(family, values, anti_windup):
    """The step with the command clipped at 2: the JAX loop (exact between samples in each
    mode of the clip and of the anti-windup law) against the judge's ``solve_ivp`` of the
    continuous loop, its integrator a state apart."""
    task = plant_task(PLANT, SPEC, u_max=2.0, anti_windup=anti_windup)
    batch, judged = _both(task, family, values)
    assert judged.metrics["control_peak"] > 2.0
    dt = 2 * task.horizon / 4000
    # (the clamp slides along the limit: followed at the step's resolution, within 1 %
    # at 4000 steps and converging to the judge's as the step shrinks)
    rel = 1e-2 if anti_windup == "clamp" else 2e-3
    for name in COMPARED:
        assert batch[name] == pytest.approx(judged.metrics[name], rel=rel, abs=1e-6), name
    assert batch["settling_time"] == pytest.approx(judged.metrics["settling_time"], abs=3 * dt)


def test_the_clipped_loop_without_a_limit_is_the_exact_step():
    """The three-mode loop with no limit is the closed loop's exact step response (a PID on
    a biproper plant, with a direct term in both); the judge agrees on the plant too."""
    c_num, c_den = (np.atleast_2d(np.asarray(x)) for x in pid_tf(2.0, 1.0, 0.3, 0.03))
    g_num, g_den = np.array([[1.0, 2.0, 1.0]]), np.array([[1.0, 3.0, 2.0]])
    loop_num, loop_den = np.polymul(c_num[0], g_num[0]), np.polymul(c_den[0], g_den[0])
    dt, n = 0.005, 2000
    plant = observable_ss(g_num, g_den)
    y, _ = clipped_continuous_response(plant, output_ss(c_num, c_den), np.inf, dt, n)
    exact = step_metrics(loop_num[None, :], loop_den[None, :], dt, n_steps=n)["y"]
    np.testing.assert_allclose(np.asarray(y), np.asarray(exact), atol=1e-10)
    closed = control.feedback(control.tf(loop_num, loop_den), 1)
    want = control.step_response(closed, T=np.arange(n) * dt).outputs
    np.testing.assert_allclose(np.asarray(y)[0], want, atol=1e-8)
    task = plant_task("tf:[1,2,1]/[1,3,2]", "settling_time<=10")
    batch, judged = _both(task, "PI", [2.0, 1.0])
    # (python-control's step_info samples its own automatic grid: within 1 %)
    assert batch["settling_time"] == pytest.approx(judged.metrics["settling_time"], rel=0.01)


def test_a_deadbeat_sampled_loop_is_judged():
    """1 / s sampled at 1 s under a gain of 1: every closed-loop pole at z = 0."""
    task = plant_task("tf:[1]/[1,0]", "settling_time<=5", controller_dt=1.0)
    batch, judged = _both(task, "P", [1.0])
    assert judged.metrics["max_pole_real"] == -math.inf == batch["max_pole_real"]
    assert judged.success is True


def test_a_window_is_judged_on_both_of_its_sides():
    """Under uncertainty, a window's worst plant is the one nearest either side: a
    bandwidth window that the fastest extreme leaves is missed, though the slowest meets
    it."""
    design = {"Kp": 1.95, "Ki": 1.93, "Kd": 0.5}
    nominal = plant_task(PLANT, "bandwidth>=0.1")
    evaluator = LoopEvaluator(nominal, LOOP_CONTROLLERS["PID"])
    base = judge(nominal, *evaluator.transfer_function(design)).metrics["bandwidth"]
    task = plant_task(PLANT, f"bandwidth in [0.1, {base * 1.05}]", uncertainty=0.2)
    batch, judged = _both(task, "PID", list(design.values()))
    assert judged.metrics["bandwidth"] > base * 1.05 and judged.success is False
    assert batch["bandwidth"] == pytest.approx(judged.metrics["bandwidth"], rel=1e-4)


def test_anti_windup_undoes_the_windup():
    """A PI that saturates: its wound-up integrator overshoots; either law stops it, the
    clipped judge agreeing."""
    overshoot, settling = {}, {}
    for law in ("none", "clamp", "back-calculation"):
        task = plant_task("tf:[1]/[1,1]", "settling_time<=5", u_max=1.5, anti_windup=law)
        batch, judged = _both(task, "PI", [5.0, 10.0])
        assert judged.metrics["control_peak"] >= 5.0  # Kp at the step, beyond 1.5
        overshoot[law], settling[law] = (judged.metrics[k] for k in ("overshoot", "settling_time"))
        assert batch["overshoot"] == pytest.approx(overshoot[law], rel=1e-2, abs=0.05)
    assert overshoot["none"] > 25.0
    assert overshoot["clamp"] < 1.0 and overshoot["back-calculation"] < 5.0
    assert settling["clamp"] < settling["back-calculation"] < settling["none"]


def test_saturation_slows_the_step():
    task = plant_task(PLANT, SPEC, u_max=2.0)
    free, _ = _both(plant_task(PLANT, SPEC), "PID", DESIGNS[0][1])
    clipped, judged = _both(task, "PID", DESIGNS[0][1])
    assert clipped["control_peak"] > 2.0 and judged.success is True
    assert clipped["overshoot"] != pytest.approx(free["overshoot"], rel=1e-2)


@pytest.mark.parametrize(("family", "values", "anti_windup"), WINDUP_DESIGNS)
def test_a_sampled_loop_agrees_with_python_controls(family, values, anti_windup):
    """C(z), the Tustin form, on the zero-order-hold plant with its delay: margins (through
    the w-plane, z = -1 included), poles, the sampled step and its clipped command, with the
    integrator's anti-windup once a sample."""
    task = plant_task(PLANT + "@0.05", SPEC, u_max=2.0, controller_dt=0.05,
                      anti_windup=anti_windup)  # fmt: skip
    batch, judged = _both(task, family, values)
    compared = (*COMPARED, "settling_time") if math.isfinite(batch["settling_time"]) else COMPARED
    for name in compared:  # (a step not settled in twice the horizon: inf, the judge longer)
        assert batch[name] == pytest.approx(judged.metrics[name], rel=1e-6, abs=1e-9), name


def test_the_sampled_gain_margin_is_at_z_minus_1():
    """A fast PI on 1/(s + 1) sampled at 0.05 s: L(z) is real and negative at z = -1, where
    the loop loses stability at twice the gain (a brute-force sweep of the unit circle)."""
    task = plant_task("tf:[1]/[1,1]", "settling_time<=3", controller_dt=0.05)
    batch, judged = _both(task, "PI", [20.0, 2.0])
    g = control.sample_system(control.tf([1], [1, 1]), 0.05, "zoh")
    loop = control.sample_system(control.tf([20.0, 2.0], [1, 0]), 0.05, "tustin") * g
    w = np.linspace(1e-3, math.pi / 0.05, 100_001)
    response = loop(np.exp(1j * w * 0.05))
    real_negative = np.abs(np.angle(response)) > math.pi - 1e-3
    expected = 1 / np.abs(response[real_negative]).max()
    assert judged.metrics["gain_margin"] == pytest.approx(expected, rel=1e-4)
    assert batch["gain_margin"] == pytest.approx(expected, rel=1e-4)
    unstable = control.feedback(expected * 1.01 * loop, 1)
    assert np.max(np.abs(control.poles(unstable))) > 1


def test_the_extremes_are_the_vertices_of_the_physical_parameters():
    """+-20 % on K, wn and zeta of 4 / (s^2 + 2 s + 4): eight plants, each the transfer
    function of its parameters, and each metric the worst over them and the nominal one."""
    task = plant_task(PLANT, SPEC, uncertainty=0.2)
    assert len(task.extremes) == 8
    gains = sorted(round(np.polyval(p.num, 0) / np.polyval(p.den, 0), 9) for p in task.extremes)
    assert gains == [0.8] * 4 + [1.2] * 4
    first = task.extremes[0]
    assert first.label == "K -20 %, wn1 -20 %, zeta1 -20 %"
    wn, zeta = 2 * 0.8, 0.5 * 0.8
    np.testing.assert_allclose(np.roots(first.den), np.roots([1, 2 * zeta * wn, wn**2]))
    batch, judged = _both(task, "PID", DESIGNS[0][1])
    margins = []
    for p in task.plants():
        alone = plant_task(f"tf:{json.dumps(p.num)}/{json.dumps(p.den)}", SPEC)
        margins.append(_both(alone, "PID", DESIGNS[0][1])[1].metrics["phase_margin"])
    assert judged.metrics["phase_margin"] == pytest.approx(min(margins), rel=1e-6)
    assert batch["phase_margin"] == pytest.approx(min(margins), rel=1e-6)
    assert judged.worst_at["phase_margin"] == task.plants()[int(np.argmin(margins))].label


def test_a_module_plant_keeps_its_limit_and_step():
    task = plant_task("dc_motor", "overshoot<=5", uncertainty=0.1)
    assert task.u_max == 24.0 and task.step == pytest.approx(math.pi)
    assert len(task.extremes) == 32  # five uncertain parameters: every vertex
    assert plant_task("dc_motor", "overshoot<=5", u_max=12.0, step=1.0).u_limit == 12.0


def test_bad_conditions_are_refused():
    with pytest.raises(ConfigError, match="fraction"):
        plant_task(PLANT, SPEC, uncertainty=1.5)
    with pytest.raises(ConfigError, match="samples"):
        plant_task(PLANT, SPEC, controller_dt=1e-6)


def test_the_exponential_is_scipys():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(6, 5, 5)) * np.array([1e-3, 0.1, 1.0, 10.0, 50.0, 1.0])[:, None, None]
    a[5] -= 500.0 * np.eye(5)  # a stiff, stable one
    got = np.asarray(expm(a))
    for i in range(len(a)):
        want = scipy.linalg.expm(a[i])
        np.testing.assert_allclose(got[i], want, rtol=1e-9, atol=1e-12 * np.abs(want).max())


def _module(source: str, tmp_path):
    path = tmp_path / "loop_controller.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location("loop_controller", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("anti_windup", ["none", "clamp", "back-calculation"])
def test_a_sampled_design_hands_over_the_c_of_z_it_was_judged_by(tmp_path, capsys,
                                                                  compiled_controller,
                                                                  anti_windup):  # fmt: skip
    """``acjax design --controller-dt --u-max --anti-windup``: the log's C(z) is the Tustin
    form judged; the exported Python and C code (the integral apart where a law acts on it),
    stepped on the zero-order-hold plant, give the step the judge measured, sample for
    sample."""
    out = tmp_path / "d"
    argv = ["design", "tf:[1]/[1,1]", "--controller-dt", "0.05", "--u-max", "2",
            "--anti-windup", anti_windup, "--controllers", "PI", "--spec",
            "settling_time<=3, overshoot<=5", "--out", str(out), "--json"]  # fmt: skip
    assert main(argv) == 0
    outcome = json.loads(capsys.readouterr().out)
    assert outcome["verdict"] == "met" and outcome["metrics"]["control_peak"] > 2
    assert any("sampled every 0.05 s" in c for c in outcome["conditions"])
    c_z = load_design(out / "design.mcap")
    assert c_z.dt == 0.05
    num, den = outcome["controller"]["num"], outcome["controller"]["den"]
    expected = control.sample_system(control.tf(num, den), 0.05, "tustin")
    np.testing.assert_allclose(c_z.num[0][0], expected.num[0][0], rtol=1e-12)
    assert main(["export", str(out / "design.mcap"), "--format", "python", "--output",
                 str(tmp_path / "c.py")]) == 0  # fmt: skip
    controller = _module((tmp_path / "c.py").read_text(), tmp_path).Controller()
    plant = control.ss(control.sample_system(control.tf([1], [1, 1]), 0.05, "zoh"))
    a, b, c = (np.asarray(m, float) for m in (plant.A, plant.B, plant.C))
    x, ys, us = np.zeros(a.shape[0]), [], []
    for _ in range(200):
        y = float((c @ x)[0])
        u = controller.step(y, target=1.0)
        ys.append(y)
        us.append(u)
        x = a @ x + b[:, 0] * u
    assert max(abs(u) for u in us) == pytest.approx(2.0)
    info = control.step_info(np.array(ys), T=np.arange(200) * 0.05, yfinal=1.0)
    assert info["SettlingTime"] == pytest.approx(outcome["metrics"]["settling_time"], abs=1e-9)
    assert info["Overshoot"] == pytest.approx(outcome["metrics"]["overshoot"], abs=1e-6)
    assert main(["export", str(out / "design.mcap"), "--format", "c", "--output",
                 str(tmp_path / "c.h")]) == 0  # fmt: skip
    header = (tmp_path / "c.h").read_text()
    assert f"anti-windup: {anti_windup}" in header
    np.testing.assert_allclose(compiled_controller(header, np.array(ys)[:, None], 1.0), us,
                               rtol=0, atol=1e-12)  # fmt: skip


def test_the_design_names_the_saturation(tmp_path, capsys):
    """A limit the step must exceed: the printed outcome says so and names it beside each
    miss of the clipped response."""
    argv = ["design", "tf:[1]/[1,1]", "--u-max", "1.05", "--controllers", "P",
            "--max-iterations", "3", "--spec", "settling_time<=0.5, steady_state_error<=0.05",
            "--out", str(tmp_path)]  # fmt: skip
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "not met with P" in text
    assert "the command saturates" in text
    assert "the actuator limit is a cause" in text
    assert "judged with the command clipped to +-1.05" in text


def test_specs_that_differ_in_their_numbers_share_one_compiled_program():
    """A study of many tasks compiles once per spec shape, not once per task: the bounds'
    limits are traced (a compile per task exhausted the memory of a 100-task ControlEval
    run under --strict)."""
    from acjax._linear import compiled_loop_programs

    def run(spec):
        evaluator = LoopEvaluator(plant_task(PLANT, spec), LOOP_CONTROLLERS["PI"])
        return evaluator(np.array([[1.0, 1.0]]))

    run("phase_margin>=45, gain_margin>=2, settling_time<=4")
    before = compiled_loop_programs()
    run("phase_margin>=50, gain_margin>=3, settling_time<=4.5")
    assert compiled_loop_programs() == before
