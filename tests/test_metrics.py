"""Metrics: the `standard` profile against python-control's step_info on a linear plant,
the paper profile's conventions, and divergence handling."""

from __future__ import annotations

import control
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import acjax
import plants
from acjax import _montecarlo
from tests._linear_plant import ESCAPE, HIDDEN_GROWTH, MASS_SPRING


@pytest.mark.parametrize("kp", [0.5, 3.0, 15.0])
def test_standard_profile_matches_control_step_info(kp):
    """Regulating x(0) = 1 to 0 is the step response z = 1 - x from 0 to 1.

    The reference is python-control's exact zero-order-hold discretisation of the plant
    (c2d) with the sampled P law u_k = -Kp x_k, i.e. the sampled-data loop we simulate.
    """
    m, k, c = MASS_SPRING.nominal_params
    dt = MASS_SPRING.dt
    plant = control.ss([[0.0, 1.0], [-k / m, -c / m]], [[0.0], [1.0 / m]], [[1.0, 0.0]], 0.0)
    sampled = control.c2d(plant, dt, method="zoh")
    closed = control.ss(
        sampled.A - sampled.B @ (kp * sampled.C), np.zeros((2, 1)), sampled.C, 0.0, dt
    )
    n = int(round(MASS_SPRING.horizon / dt))
    t = np.arange(n) * dt
    x = control.initial_response(closed, T=t, X0=[1.0, 0.0]).outputs
    info = control.step_info(1.0 - x, T=t, yfinal=1.0)

    scenario = acjax.Scenario(id="step", initial_condition_range=(1.0, 1.0))
    ours = acjax.evaluate(
        MASS_SPRING, "P", {"Kp": kp}, scenario, samples=1, solver="rk4", profile="standard"
    ).means()
    assert ours["overshoot"] == pytest.approx(info["Overshoot"], abs=1e-4)
    assert ours["rise_time"] == pytest.approx(info["RiseTime"], abs=dt + 1e-9)
    if np.isnan(info["SettlingTime"]):
        assert ours["settling_time"] == np.inf
    else:
        assert ours["settling_time"] == pytest.approx(info["SettlingTime"], abs=dt + 1e-9)
    assert ours["control_effort"] == pytest.approx(np.sum(np.abs(kp * x)) * dt, rel=1e-6)


def test_paper_and_standard_profiles_differ_where_documented():
    scenario = acjax.load_ladder("dc_motor")[0]
    paper = acjax.evaluate("dc_motor", "P", {"Kp": 12.75}, scenario, samples=1).means()
    std = acjax.evaluate(
        "dc_motor", "P", {"Kp": 12.75}, scenario, samples=1, profile="standard"
    ).means()
    assert std["control_effort"] == pytest.approx(paper["control_effort"] * 0.01)
    assert std["settling_time"] > paper["settling_time"]  # 2 % band is tighter than 5 %
    assert std["mse"] == paper["mse"]


def test_diverging_sample_is_unstable_with_finite_metrics():
    scenario = acjax.Scenario(id="escape", initial_condition_range=(1.0, 1.0))
    result = acjax.evaluate(ESCAPE, "P", {"Kp": 0.0}, scenario, samples=1)
    m = result.means()
    assert m["stable"] == 0.0
    for name in ("mse", "rmse", "overshoot", "control_effort", "steady_state_error"):
        assert np.isfinite(m[name]), name
    assert m["settling_time"] == np.inf


@pytest.mark.parametrize("chunk", [1, 50, 100])  # per step, padded, one chunk
def test_a_state_that_fails_on_the_last_step_is_caught(chunk):
    """The hidden state x' = x (Euler, dt 0.01, from 1) first exceeds its bound of 2 at step
    70, while the output has long settled. The loop checks each state at the step after the
    one that reached it, and the state after the last step once the loop is done: whatever
    the chunking, 70 steps fail and 69 do not."""
    x, first = 1.0, 0
    while x <= 2.0:
        x, first = x + HIDDEN_GROWTH.dt * x, first + 1
    controller = acjax.make_controller("P", HIDDEN_GROWTH)
    scen = acjax.ScenarioArrays.from_scenario(
        acjax.Scenario(id="hidden", initial_condition_range=(1.0, 1.0))
    )
    for n_steps, stable in ((first - 1, 1.0), (first, 0.0)):
        fn = acjax.batch_simulator(
            HIDDEN_GROWTH,
            controller,
            solver="euler",
            profile="paper",
            n_steps=n_steps,
            n_samples=1,
            metric_chunk=chunk,
        )
        dt = np.asarray(HIDDEN_GROWTH.dt)
        out = fn(np.zeros((1, 1)), scen, jax.random.key(0), dt, np.asarray(0.0))
        metrics = dict(zip(acjax.METRIC_NAMES, np.asarray(out["metrics"])[:, 0, 0], strict=True))
        assert metrics["stable"] == stable, n_steps
        assert np.isfinite(metrics["mse"])


def test_population_with_one_diverging_candidate_keeps_the_others():
    scenario = acjax.load_ladder("ball_beam")[0]
    gains = np.array([[1.0, 20.0, 10.0, 1.0], [5.0, 10.0, 50.0, 5.0]])
    result = acjax.evaluate("ball_beam", "FSF", gains, scenario, samples=2)
    assert result.stable_fraction(0) == 0.0
    assert result.stable_fraction(1) == 1.0
    assert all(np.isfinite(result.per_sample["mse"]).ravel())


def test_summary_statistics():
    values = np.array([1.0, 2.0, 3.0, 4.0, np.inf])
    stats = _montecarlo.summarize("settling_time", values)
    assert stats["mean"] == np.inf and stats["worst"] == np.inf and stats["std"] == np.inf
    assert stats["p50"] == 3.0
    finite = _montecarlo.summarize("mse", np.arange(101.0))
    assert finite["p05"] == pytest.approx(5.0) and finite["p95"] == pytest.approx(95.0)
    assert _montecarlo.summarize("stable", np.array([1.0, 0.0]))["worst"] == 0.0


def _run(plant_name, gains, scenario, *, samples, chunk, record=False):
    plant = plants.get_plant(plant_name)
    controller = acjax.make_controller("FSF", plant)
    n_steps = int(round((scenario.horizon or plant.horizon) / plant.dt))
    fn = acjax.batch_simulator(
        plant,
        controller,
        solver="euler",
        profile="paper",
        n_steps=n_steps,
        n_samples=samples,
        record=record,
        metric_chunk=chunk,
    )
    out = fn(
        jnp.asarray(gains, jnp.float64),
        acjax.ScenarioArrays.from_scenario(scenario),
        jax.random.key(7),
        jnp.asarray(plant.dt),
        jnp.asarray(0.0),
    )
    return jax.tree_util.tree_map(np.asarray, out)


@pytest.mark.parametrize("chunk", [1, 37, 2000])
def test_metrics_do_not_depend_on_the_chunking(chunk):
    """Folding the metrics a chunk at a time (37 does not divide 2000 steps: the last chunk
    is padded) gives what folding them one step at a time gives, on noisy samples and on a
    candidate that loses the ball part-way (K1 = 1 drops it after about 5 s)."""
    scenario = acjax.load_ladder("ball_beam")[1]
    gains = [[5.0, 10.0, 50.0, 5.0], [1.0, 20.0, 10.0, 1.0]]
    ref = _run("ball_beam", gains, scenario, samples=4, chunk=100)
    ours = _run("ball_beam", gains, scenario, samples=4, chunk=chunk)
    stable = ref["metrics"][list(acjax.METRIC_NAMES).index("stable")]
    assert stable[0].all() and not stable[1].any()
    np.testing.assert_allclose(ours["metrics"], ref["metrics"], rtol=1e-12, atol=1e-12)


def test_recorded_trajectory_holds_after_failure():
    """A lost ball's recorded output and command keep their last valid values."""
    scenario = acjax.load_ladder("ball_beam")[0]
    out = _run("ball_beam", [[1.0, 20.0, 10.0, 1.0]], scenario, samples=1, chunk=100, record=True)
    y, u = out["y"][0, 0], out["u"][0, 0]
    beyond = np.nonzero(np.abs(y) > 2.0)[0]
    assert beyond.size == 0  # the frozen output is the last state inside the bounds
    last = np.nonzero(np.diff(y) != 0)[0][-1] + 1
    assert last < y.size - 100  # it did fail well before the horizon
    assert np.all(y[last:] == y[last]) and np.all(u[last:] == u[last])
    assert abs(y[last]) > 1.9
