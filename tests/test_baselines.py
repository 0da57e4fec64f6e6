"""Baselines: LQR against python-control and the paper's gains, its autodiff optimality
check, the PID tuner's margins, and the gradient tuner."""

from __future__ import annotations

import json
import subprocess
import sys

import control
import numpy as np
import pytest

import acjax
import plants
from acjax._gradtune import gradtune
from acjax._lqr import linearize, lqr, lyapunov_cost
from acjax._pidtune import pid_tf, pidtune, plant_tf

PAPER = {
    "inverted_pendulum": ([10.50, 0.63], 2),
    "ball_beam": ([10.0, 15.1, 44.2, 9.9], 1),
    "double_pendulum": ([0.065, 11.0, 1.37, 2.12], None),
}


@pytest.mark.parametrize("name", list(PAPER))
def test_lqr_matches_python_control_and_the_paper(name):
    plant = plants.get_plant(name)
    result = lqr(plant)
    a, b = linearize(plant)
    k_ref, _, _ = control.lqr(a, b, np.diag(result.q), result.r)
    np.testing.assert_allclose(result.k, np.ravel(k_ref), rtol=1e-8)
    expected, decimals = PAPER[name]
    gains = list(result.gains.values())
    if decimals is None:
        assert gains == pytest.approx(expected, rel=0.01)
    else:  # ball & beam K3 = 44.254 vs the printed 44.2 (see test_plants)
        assert gains == pytest.approx(expected, abs=0.5 * 10.0**-decimals + 0.01)
    assert result.grad_norm_rel < 1e-8 and result.hessian_min_eig > 0
    assert np.all(result.closed_loop_eigenvalues.real < 0)


def test_gradient_check_detects_a_non_optimal_gain():
    import jax
    import jax.numpy as jnp

    plant = plants.DOUBLE_PENDULUM
    result = lqr(plant)
    a, b = (jnp.asarray(m) for m in linearize(plant))
    q = jnp.diag(jnp.asarray(result.q))

    def cost(k):
        return lyapunov_cost(k, a, b, q, result.r, jnp.eye(4))

    k_off = jnp.asarray(result.k) * 1.1
    rel = float(jnp.linalg.norm(jax.grad(cost)(k_off)) * jnp.linalg.norm(k_off) / cost(k_off))
    assert rel > 1e-3  # 10 % off the optimum: the gradient is far from zero
    # the Lyapunov cost equals the Riccati value tr(P) at the optimum
    import scipy.linalg

    p = scipy.linalg.solve_continuous_are(np.asarray(a), np.asarray(b), np.asarray(q), [[result.r]])
    assert result.cost == pytest.approx(np.trace(p), rel=1e-9)


def test_lqr_cli_json():
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "acjax.cli",
            "baseline",
            "lqr",
            "--plant",
            "inverted_pendulum",
            "--samples",
            "1",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert set(data) >= {
        "plant",
        "Q",
        "R",
        "K",
        "closed_loop_eigenvalues",
        "gradient_check",
        "metrics",
    }
    assert data["Q"] == [10.0, 0.0] and data["R"] == 0.1
    assert round(data["K"]["K1"], 2) == 10.50 and round(data["K"]["K2"], 2) == 0.63
    assert data["gradient_check"]["grad_norm_rel"] < 1e-8
    assert data["metrics"]["mse"] == pytest.approx(0.2567, abs=5e-5)  # Table 3, re-computed


def test_pidtune_margins_and_stability():
    plant = plants.INVERTED_PENDULUM
    result = pidtune(plant, phase_margin=60)
    g = plant_tf(plant)
    loop = (
        pid_tf(
            result.gains["Kp"], result.gains["Ki"], result.gains["Kd"], result.derivative_filter_tau
        )
        * g
    )
    _, pm, _, _ = control.margin(loop)
    assert pm == pytest.approx(60.0, abs=5.0)
    assert np.all(np.real(control.poles(control.feedback(loop, 1))) < 0)
    ctrl = acjax.make_controller("PID", plant, derivative_filter_tau=result.derivative_filter_tau)
    mc = acjax.evaluate(plant, ctrl, result.gains, acjax.load_ladder(plant.name)[0], samples=1)
    assert mc.stable_fraction() == 1.0


def test_pidtune_says_when_a_pid_cannot_do_it():
    with pytest.raises(acjax.ConfigError, match="no crossover gives ball_beam"):
        pidtune(plants.BALL_BEAM)


def test_published_pidtuner_gains():
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "acjax.cli",
            "baseline",
            "pidtune",
            "--plant",
            "inverted_pendulum",
            "--gains",
            "Kp=1.18,Ki=1.94,Kd=0.18",
            "--samples",
            "1",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    data = json.loads(proc.stdout)
    assert data["metrics"]["mse"] == pytest.approx(0.4630, abs=5e-5)
    assert data["metrics"]["overshoot"] == pytest.approx(64.52, abs=0.01)


def test_gradient_tuner_lowers_the_cost_and_stays_in_range():
    plant = plants.BALL_BEAM
    scenario = acjax.load_ladder(plant.name)[0]
    result = gradtune(plant, "FSF", scenario, steps=15, samples=4)
    assert len(result.cost_curve) == 15
    assert min(result.cost_curve) < result.cost_curve[0]
    for name, (lo, hi) in plant.default_ranges("FSF").items():
        assert lo <= result.params[name] <= hi


def test_compare_json_rows(tmp_path):
    md = tmp_path / "cmp.md"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "acjax.cli",
            "compare",
            "--plant",
            "ball_beam",
            "--samples",
            "4",
            "--scenarios",
            "I",
            "--grad-steps",
            "3",
            "--json",
            "--markdown",
            str(md),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["plant"] == "ball_beam" and data["samples"] == 4
    sources = {r["source"] for r in data["rows"]}
    assert {"AgenticControl (paper)", "LQR"} <= sources
    for r in data["rows"]:
        assert set(r) == {
            "scenario",
            "controller",
            "source",
            "params",
            "metrics",
            "stable_fraction",
            "paper",
        }
    paper_row = next(r for r in data["rows"] if r["source"] == "AgenticControl (paper)")
    assert paper_row["paper"]["mse"] == 0.0498 and round(paper_row["metrics"]["mse"], 4) == 0.0498
    assert "| I | FSF | LQR |" in md.read_text()
