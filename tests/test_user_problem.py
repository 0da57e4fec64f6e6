"""A user's own problem from the command line: a nonlinear module plant with its own ladder
(targets as bounds), a transfer-function plant with a spec-built ladder and derived ranges,
and the designed controller handed over (C(s), its Tustin form, a python-control object),
checked against python-control and an independent simulation."""

from __future__ import annotations

import json
from pathlib import Path

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from acjax._problem import CROSSOVER_PER_HORIZON
from acjax.cli import main
from acjax.export import controller_tf, pid_discrete_tf, tustin
from acjax.problem import search_ranges, spec_ladder
from orchestrator import StudyResult, load_design, read_log, records
from orchestrator.log.schema import RunConfigRecord, WorkflowEvent
from plants import get_plant

HERE = Path(__file__).resolve().parent
TF = "tf:[1]/[1,1]"
FAST = ["--samples", "20", "--max-iterations", "8", "--max-reconsiderations", "1"]


def _run_json(capsys, argv: list[str]) -> dict:
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_a_nonlinear_module_plant_meets_its_own_ladder(tmp_path, capsys):
    out = tmp_path / "hang.mcap"
    summary = _run_json(capsys, [
        "run", "--plant", "plants.examples.hanging:HANGING", "--ladder",
        str(HERE / "_user_ladder.yaml"), "--controllers", "PD", "--samples", "10",
        "--max-reconsiderations", "2", "--out", str(out),
    ])  # fmt: skip
    assert summary["success"] and summary["verdicts"] == {"PD": {"I": "met", "II": "met"}}
    design = summary["scenarios"][-1]["design"]
    params = summary["scenarios"][-1]["best_params"]
    assert design["family"] == "PD" and design["params"] == params
    # the law the simulator ran, and C(s) as its proper approximation (the derivative
    # filtered with the sample time)
    dt = design["law"]["dt"]
    assert (design["num"], design["den"]) == tuple(controller_tf("PD", params, dt))
    assert design["law"]["discrete"]["num"] == pid_discrete_tf("PD", params, dt)[0]
    (config,) = records(read_log(out)[0], RunConfigRecord)
    assert [s["id"] for s in config.ladder] == ["I", "II"]
    assert config.ladder[0]["targets"]["bounds"][0] == {"metric": "settling_time",
                                                        "lower": None, "upper": 2.5}  # fmt: skip


def test_a_transfer_function_plant_meets_a_spec_built_ladder_and_exports(tmp_path, capsys):
    out = tmp_path / "tf.mcap"
    spec = "settling_time<=2, overshoot<=10"
    summary = _run_json(capsys, ["run", "--plant", TF, "--controllers", "PI", "--spec", spec,
                                 *FAST, "--out", str(out)])  # fmt: skip
    assert summary["verdicts"] == {"PI": dict.fromkeys(("I", "II", "III"), "met")}
    (config,) = records(read_log(out)[0], RunConfigRecord)
    assert [s["id"] for s in config.ladder] == ["I", "II", "III"] and config.spec == spec
    # rung III perturbs the plant's gain and time constant (its physical parameters)
    assert config.ladder[2]["param_uncertainty"] == 0.2
    assert not [e for e in records(read_log(out)[0], WorkflowEvent) if e.event == "rung_left_out"]
    assert config.ladder[1]["randomness_level"] > 0 and config.ladder[0]["horizon"] == 6.0
    # the design handed over is the one judged: C(s) = Kp + Ki / s
    first = summary["scenarios"][0]
    kp, ki = first["best_params"]["Kp"], first["best_params"]["Ki"]
    exported = load_design(out)  # the run's last design (scenario III), as it was run
    last = summary["scenarios"][-1]["best_params"]
    assert isinstance(exported, control.TransferFunction) and exported.dt == 0.01
    np.testing.assert_allclose(exported.num[0][0], [last["Kp"] + 0.01 * last["Ki"], -last["Kp"]])
    np.testing.assert_allclose(exported.den[0][0], [1.0, -1.0])
    # independent simulations of scenario I's design, a set-point step to 1 from rest: the
    # simulator's sampled loop (Euler steps, the command held over each, the integral
    # summed) in NumPy, and the continuous loop y' = -y + u, u = Kp e + Ki int e, e = 1 - y,
    # y(0) = 0 by solve_ivp
    assert config.ladder[0]["reference"] == 1.0
    assert config.ladder[0]["initial_condition_range"] == [0.0, 0.0]
    dt, n = 0.01, 600
    y, integral, errors = 0.0, 0.0, []
    for _ in range(n):
        e = 1.0 - y
        integral += e * dt
        errors.append(e)
        y += dt * (-y + kp * e + ki * integral)
    assert first["best_metrics"]["mse"] == pytest.approx(np.mean(np.square(errors)), rel=1e-9)
    t = np.arange(n) * dt
    loop = solve_ivp(lambda _, x: [-x[0] + kp * (1 - x[0]) + ki * x[1], 1 - x[0]], (0, t[-1]),
                     [0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-12).y[0]  # fmt: skip
    assert first["best_metrics"]["mse"] == pytest.approx(np.mean((1 - loop) ** 2), rel=0.1)
    assert 100 * np.max(loop - 1) <= 10.0 + 1.0  # the overshoot bound holds for C(s) too


def test_tustin_is_python_controls():
    for family, params, tau in (("P", {"Kp": 2.0}, 0.0), ("PI", {"Kp": 9.8, "Ki": 17.7}, 0.0),
                                ("PD", {"Kp": 2.0, "Kd": 0.5}, 0.05),
                                ("PID", {"Kp": 2.0, "Ki": 1.0, "Kd": 0.5}, 0.05)):  # fmt: skip
        num, den = controller_tf(family, params, tau)
        b, a = tustin(num, den, 0.01)
        reference = control.c2d(control.tf(num, den), 0.01, "tustin")
        ours = control.tf(b, a, 0.01)
        w = np.logspace(-2, 2.4, 50)
        np.testing.assert_allclose(ours.frequency_response(w).complex,
                                   reference.frequency_response(w).complex,
                                   rtol=1e-9)  # fmt: skip


def test_derived_ranges_follow_the_rule():
    plant = get_plant(TF)
    assert plant.controllers() == ()  # a tf: plant declares none
    ranges = search_ranges(plant, "PID", horizon=6.0)
    w = CROSSOVER_PER_HORIZON / 6.0
    k = abs(1j * w + 1)  # 1 / |G(j w)|
    assert ranges["Kp"] == pytest.approx((k / 100, 10 * k))
    assert ranges["Ki"] == pytest.approx((k * w / 100, 10 * k * w))
    assert ranges["Kd"] == pytest.approx((k / w / 100, 10 * k / w))
    fsf = search_ranges(get_plant("plants.examples.hanging:HANGING"), "FSF")
    assert set(fsf) == {"K1", "K2"} and all(0 < lo < hi for lo, hi in fsf.values())
    from acjax import Spec

    ladder = spec_ladder(plant, Spec.parse("settling_time<=2"), noise=0.02, uncertainty=0.1)
    assert [s.id for s in ladder] == ["I", "II", "III"] and ladder[1].randomness_level == 0.02
    assert ladder[2].param_uncertainty == 0.1 and "(K, T1)" in ladder[2].description
    # a plant that declares no uncertain parameter: rung III would be rung II again
    notes: list[str] = []
    fixed = get_plant("tests._linear_plant:ESCAPE")
    assert [s.id for s in spec_ladder(fixed, Spec.parse("settling_time<=2"), notes=notes)] == [
        "I", "II"]
    assert notes == ["rung III left out: the plant declares no uncertain parameter, so it "
                     "would be rung II again (no robustness is checked)"]  # fmt: skip
    hanging = get_plant("plants.examples.hanging:HANGING")
    full = spec_ladder(hanging, Spec.parse("settling_time<=2"), uncertainty=0.1)
    assert [s.id for s in full] == ["I", "II", "III"] and full[2].param_uncertainty == 0.1
    quiet = spec_ladder(hanging, Spec.parse("settling_time<=2"), noise=0, disturbance=0,
                        notes=notes)  # fmt: skip
    assert [s.id for s in quiet] == ["I", "III"] and "rung II left out" in notes[-1]


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--plant", TF], "no scenario ladder is shipped"),
        (["--plant", "dc_motor", "--ladder", str(HERE / "_user_ladder.yaml")],
         "written for plant 'hanging_pendulum'"),
        (["--plant", TF, "--spec", "rise <= 1"], "unknown metric 'rise'"),
        (["--plant", TF, "--spec", "settling_time in [3, 1]"], "empty window"),
        (["--plant", TF, "--spec", "mse <= 0.1, mse >= 1"], "contradict"),
        (["--plant", TF, "--spec", "mse <= x"], "cannot read the bound 'mse <= x'"),
    ],
)  # fmt: skip
def test_a_bad_problem_is_one_line_naming_it(tmp_path, capsys, argv, says):
    code = main(["run", *argv, "--out", str(tmp_path / "x.mcap")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and says in err, err
    assert not (tmp_path / "x.mcap").exists()  # refused before anything is written


def test_a_study_result_is_importable_from_the_top_level():
    assert StudyResult.model_fields["runs"]


def test_a_phase_margin_bound_met_in_acjax_run_is_python_controls(tmp_path, capsys):
    summary = _run_json(capsys, [
        "run", "--plant", "plants.examples.hanging:HANGING", "--ladder",
        str(HERE / "_user_ladder.yaml"), "--scenarios", "I", "--controllers", "PD",
        "--spec", "settling_time<=2.5, overshoot<=15, phase_margin>=50, gain_margin>=2",
        "--samples", "10", "--max-reconsiderations", "2", "--out", str(tmp_path / "m.mcap"),
    ])  # fmt: skip
    (s,) = summary["scenarios"]
    assert s["verdict"] == "met", s
    kp, kd = s["best_params"]["Kp"], s["best_params"]["Kd"]
    # the hanging pendulum linearised by hand at the bottom: m l^2 s^2 + b s + m g l
    m, length, g, b = 0.5, 0.5, 9.81, 0.05
    plant = control.tf([1.0], [m * length**2, b, m * g * length])
    gm, pm, _, _ = control.margin(control.tf([kd, kp], [1.0]) * plant)
    assert s["best_metrics"]["phase_margin"] == pytest.approx(pm, rel=1e-6) and pm >= 50
    metrics_gm = s["best_metrics"]["gain_margin"]
    assert (metrics_gm is None and np.isinf(gm)) or metrics_gm == pytest.approx(gm, rel=1e-6)


def test_a_user_plant_compiles_once_per_shape_not_per_iteration(tmp_path):
    import asyncio

    from acjax import _simulate
    from orchestrator import RunConfig, run_ladder

    def run(iterations: int, name: str) -> int:
        before = _simulate.trace_count()
        config = RunConfig(plant=get_plant("tf:[2]/[1,3]"), controllers=["PI"], scenarios=["I"],
                           spec="settling_time<=2", samples=8, max_iterations=iterations,
                           min_iterations=iterations, max_reconsiderations=0, limit=False,
                           out=str(tmp_path / name))  # fmt: skip
        asyncio.run(run_ladder(config))
        return _simulate.trace_count() - before

    first = run(2, "a.mcap")
    assert first <= 6  # the population and single-proposal shapes, recorded or not, draws
    assert run(6, "b.mcap") == 0  # three times the iterations, no new compile
