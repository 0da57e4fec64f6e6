"""Robustness over the whole uncertainty set and chance constraints: the linearised loop of
``acjax run`` at the nominal parameters, the box's vertices and every parameter vector the
Monte Carlo sampled (against python-control on each plant), ``acjax design``'s plants drawn
from the box (the batched evaluator against the judge), and chance bounds with their
Clopper-Pearson lower bound (against scipy's exact binomial interval)."""

from __future__ import annotations

import control
import jax
import numpy as np
import pytest
from scipy.stats import binomtest

import plants
from acjax import MonteCarloOptions, Spec, evaluate, make_controller
from acjax._simulate import ScenarioArrays, draw_samples
from acjax.errors import ConfigError
from acjax.linear import LoopEvaluator, judge, plant_task
from acjax.loops import LOOP_CONTROLLERS
from acjax.problem import sampled_parameters, spec_ladder, uncertainty_loops
from orchestrator.paper.context import spec_metric_lines
from orchestrator.paper.evaluation import RunEvaluator

OPTIONS = MonteCarloOptions(samples=20, seed=3)


@pytest.fixture(scope="module")
def motor_rung():
    """The DC motor's spec-built rung III: +-20 % on its uncertain parameters."""
    model = plants.get_plant("dc_motor")
    ladder = spec_ladder(model, Spec.parse("settling_time<=2, phase_margin>=45"))
    return model, ladder[-1]


def test_the_set_holds_the_monte_carlos_own_draws(motor_rung):
    model, rung = motor_rung
    assert rung.param_uncertainty == pytest.approx(0.2)
    params = sampled_parameters(model, rung, OPTIONS)
    n_steps = int(round((rung.horizon or model.horizon) / (rung.dt or model.dt)))
    _, want, _, _ = draw_samples(model, ScenarioArrays.from_scenario(rung, np.float64),
                                 jax.random.key(OPTIONS.seed), OPTIONS.samples, n_steps,
                                 np.float64)  # fmt: skip
    np.testing.assert_array_equal(params, np.asarray(want).T)
    loops = uncertainty_loops(model, rung, OPTIONS)
    n_vertices = 2 ** len(model.uncertain_params)
    assert loops.size == 1 + n_vertices + OPTIONS.samples
    assert loops.labels[0] == "nominal" and loops.labels[1].endswith("-20 %")
    assert loops.labels[-1].startswith(f"sample {OPTIONS.samples} (")


@pytest.mark.parametrize(("family", "gains"), [("PID", [20.0, 1.0, 2.0]), ("FSF", None)])
def test_each_metric_is_nominal_worst_and_tail_of_python_controls(motor_rung, family, gains):
    """Every plant of the set against python-control's margin; the worst, the nominal and
    the 5th percentile over the samples."""
    model, rung = motor_rung
    loops = uncertainty_loops(model, rung, OPTIONS)
    gains = np.array([gains if gains else [2.0] * model.n_states])
    spread = loops.spread(family, gains)["phase_margin"]
    num, den = loops.loops(family, gains)
    want = []
    for i in range(loops.size):
        if family == "FSF":  # K (sI - A)^-1 B, K with the plant's signs
            k = np.asarray(model.fsf_signs) * gains[0]
            sys = control.ss(loops.a[i], loops.b[i][:, None], k[None, :], 0.0)
        else:
            sys = control.tf(num[i], den[i])
        want.append(float(control.margin(sys)[1]))
    want = np.array(want)
    np.testing.assert_allclose(spread.nominal[0], want[0], rtol=1e-6)
    np.testing.assert_allclose(spread.worst[0], want.min(), rtol=1e-6)
    assert spread.at[0] == loops.labels[int(np.argmin(want))]
    samples = want[loops.size - OPTIONS.samples :]
    np.testing.assert_allclose(spread.tail[0], np.percentile(samples, 5, method="lower"),
                               rtol=1e-6)  # fmt: skip


def test_every_family_and_batch_shares_one_program_and_padding_changes_nothing(motor_rung):
    """The loop metrics of any family and any batch up to the smallest bucket run one
    compiled program (the loops padded in width and batch, the copies dropped); the margins
    are python-control's of the loops unpadded, over the nominal plant and over a set."""
    from acjax._loops import at_infinity, margins
    from acjax._robust import MIN_LOOP_BATCH

    def margins_agree(loops, family, gains, spread):
        num, den = loops.loops(family, gains)
        want = np.array([control.margin(control.tf(n, d))[:2]
                         for n, d in zip(num, den, strict=True)])  # fmt: skip
        for k, name in enumerate(("gain_margin", "phase_margin")):
            values = want[:, k].reshape(len(gains), loops.size)
            np.testing.assert_allclose(spread[name].nominal, values[:, 0], rtol=1e-6)
            np.testing.assert_allclose(spread[name].worst, values.min(axis=1), rtol=1e-6)

    model, rung = motor_rung
    nominal = uncertainty_loops(model)
    calls = [("P", [[3.0]]), ("PI", [[3.0, 1.0], [5.0, 2.0]]),
             ("PID", [[20.0, 1.0, 2.0], [5.0, 1.0, 0.5], [9.0, 3.0, 1.0]]),
             ("FSF", [[2.0] * model.n_states])]  # fmt: skip
    assert nominal.size * 3 <= MIN_LOOP_BATCH  # every call falls in the smallest bucket
    nominal.spread("P", np.array([[1.0]]))
    before = margins._cache_size()
    for family, gains in calls:
        gains = np.array(gains)
        margins_agree(nominal, family, gains, nominal.spread(family, gains))
    assert margins._cache_size() == before
    box = uncertainty_loops(model, rung, MonteCarloOptions(samples=1, seed=3))
    gains = np.array([[20.0, 1.0, 2.0], [9.0, 3.0, 1.0]])
    assert 2 * box.size > MIN_LOOP_BATCH  # a larger bucket, its copies dropped
    margins_agree(box, "PID", gains, box.spread("PID", gains))
    # a loop's value at infinite frequency, whatever the padding in front
    num, den = np.array([[0, 2.0, 1], [0, 0, 1], [1, 0, 0]]), np.array([[0, 1.0, 3], [1, 1, 1],
                                                                         [0, 1, 1]])  # fmt: skip
    np.testing.assert_array_equal(at_infinity(num, den), [2.0, 0.0, np.inf])


def test_a_runs_bound_on_a_loop_metric_holds_for_its_worst(motor_rung):
    """``acjax run``'s attempts under a phase-margin bound: the metric is the worst over the
    set, and the prompt says where it lies."""
    model, rung = motor_rung
    spec = Spec.parse("settling_time<=2, phase_margin>=45")
    evaluator = RunEvaluator(model, OPTIONS)
    attempt = evaluator.attempts("PID", [{"Kp": 20.0, "Ki": 1.0, "Kd": 2.0}], rung, spec)[0]
    spread = attempt.loop_metrics["phase_margin"]
    assert attempt.metrics["phase_margin"] == spread["worst"] < spread["nominal"]
    assert spread["p5"] >= spread["worst"]
    line = next(x for x in spec_metric_lines(attempt, spec, True) if "phase_margin" in x)
    assert f"at {spread['at']}" in line and "95% of the samples do better than" in line


def test_the_designs_drawn_plants_agree_with_the_judge():
    """``acjax design --uncertainty``: the plants drawn from the box, judged by the batched
    evaluator, against python-control's judge of the same plants."""
    task = plant_task("tf:[4]/[1,2,4]", "phase_margin>=45, settling_time<=4", uncertainty=0.2)
    assert len(task.samples) == 100 and len(task.extremes) == 8
    design = {"Kp": 1.95, "Ki": 1.93, "Kd": 0.5}
    c_num, c_den = LoopEvaluator(task, LOOP_CONTROLLERS["PID"]).transfer_function(design)
    judged = judge(task, c_num, c_den)
    spread = judged.spread["phase_margin"]
    assert spread["worst"] <= spread["p5"] <= spread["nominal"]
    few = task.model_copy(update={"extremes": task.samples[:3], "samples": []})
    by_judge = LoopEvaluator(few, LOOP_CONTROLLERS["PID"])
    batch = by_judge.per_plant(np.array([list(design.values())]))
    from acjax._linear import _judge_plant

    reference = [_judge_plant(few, control.tf(c_num, c_den), p) for p in few.plants()]
    for i, want in enumerate(reference):
        for name in ("phase_margin", "gain_margin", "sensitivity_peak", "overshoot"):
            assert batch[name][i, 0] == pytest.approx(want[name], rel=2e-3), name


def test_a_chance_bound_reads_and_prints():
    spec = Spec.parse("settling_time <= 2 @ 95%, overshoot in [0, 5] @ 0.9, mse <= 0.1")
    assert spec.describe() == ("settling_time <= 2 @ 95%, 0 <= overshoot <= 5 @ 90%, "
                               "mse <= 0.1")  # fmt: skip
    assert Spec.parse(spec.describe()) == spec
    assert [b.key for b in spec.chances()] == ["P[settling_time <= 2]", "P[0 <= overshoot <= 5]"]
    for bad in ("settling_time <= 2 @ 100%", "settling_time <= 2 @ 0", "mse <= 1 @ 1.5"):
        with pytest.raises(ConfigError):
            Spec.parse(bad)


@pytest.mark.parametrize("count", [0, 1, 50, 94, 97, 100])
def test_the_lower_bound_is_the_exact_binomial_interval(count):
    """The one-sided 95 % Clopper-Pearson bound is the lower end of the exact two-sided 90 %
    interval (scipy's binomtest)."""
    per_sample = {"settling_time": np.r_[np.ones(count), 5 * np.ones(100 - count)][None, :]}
    spec = Spec.parse("settling_time <= 2 @ 95%")
    out = spec.fractions(per_sample, np.ones((1, 100), bool))
    want = binomtest(count, 100).proportion_ci(confidence_level=0.90, method="exact").low
    assert out["P[settling_time <= 2]"][0] == pytest.approx(want, abs=1e-12)
    assert out["P[settling_time <= 2] observed"][0] == count / 100
    met = spec.met({k: float(v[0]) for k, v in out.items()})
    assert met is (want >= 0.95)


def test_a_run_checks_a_chance_bound_on_its_samples(motor_rung):
    """The fraction a run's attempt carries is the Monte Carlo's own, its unstable samples
    outside; the verdict uses the lower bound."""
    model, rung = motor_rung
    spec = Spec.parse("settling_time <= 1.5 @ 90%, overshoot <= 5")
    params = {"Kp": 20.0, "Ki": 1.0, "Kd": 2.0}
    attempt = RunEvaluator(model, OPTIONS).attempts("PID", [params], rung, spec)[0]
    result = evaluate(model, make_controller("PID", model), [params], rung, OPTIONS)
    inside = (result.per_sample["settling_time"][0] <= 1.5) & (result.per_sample["stable"][0] > 0)
    assert attempt.metrics["P[settling_time <= 1.5] observed"] == inside.mean()
    every = inside & (result.per_sample["overshoot"][0] <= 5)
    assert attempt.metrics["all_bounds_fraction"] == every.mean()
    met = attempt.metrics["P[settling_time <= 1.5]"] >= 0.9
    assert spec.only(attempt.metrics).met(attempt.metrics) is (
        met and attempt.metrics["overshoot"] <= 5)


def test_a_chance_bound_is_refused_where_nothing_samples_it():
    with pytest.raises(ConfigError, match="per-sample metric"):
        Spec.parse("phase_margin >= 45 @ 95%")
    with pytest.raises(ConfigError, match="not on Monte Carlo samples"):
        plant_task("tf:[1]/[1,1]", "settling_time <= 3 @ 95%")
    # a chance bound limits the samples, not the mean: the mean's limits ignore it
    spec = Spec.parse("1 <= settling_time <= 2 @ 95%, mse <= 0.1")
    assert spec.upper("settling_time") == float("inf")
    assert spec.with_upper("settling_time", 3).describe() == (
        "1 <= settling_time <= 2 @ 95%, mse <= 0.1, settling_time <= 3")  # fmt: skip
