"""Monte Carlo: seeded and reproducible, and the scenario models reproduce Table 2's rows."""

from __future__ import annotations

import numpy as np
import pytest

import acjax

FINAL_DESIGN = {"K1": 7.8, "K2": 7.5, "K3": 35.0, "K4": 6.8}


def test_same_seed_same_numbers_other_seed_other_numbers():
    scenario = acjax.load_ladder("ball_beam")[1]
    a = acjax.evaluate("ball_beam", "FSF", FINAL_DESIGN, scenario, samples=10, seed=3)
    b = acjax.evaluate("ball_beam", "FSF", FINAL_DESIGN, scenario, samples=10, seed=3)
    c = acjax.evaluate("ball_beam", "FSF", FINAL_DESIGN, scenario, samples=10, seed=4)
    assert np.array_equal(a.per_sample["mse"], b.per_sample["mse"])
    assert not np.array_equal(a.per_sample["mse"], c.per_sample["mse"])
    assert np.unique(a.per_sample["mse"]).size == 10  # samples differ from each other


@pytest.mark.parametrize(
    ("scenario_index", "paper"),
    [
        (1, (0.0500, 4.24, 13.89)),  # noise 0.01 + 5 Hz disturbance of amplitude 1
        (2, (0.0508, 3.89, 12.78)),  # +-20 % on m, R, J
    ],
)
def test_table2_robust_rows_with_100_samples(scenario_index, paper):
    """The paper's MC (100 runs) numbers; the seeds differ, so agreement is statistical."""
    scenario = acjax.load_ladder("ball_beam")[scenario_index]
    result = acjax.evaluate("ball_beam", "FSF", FINAL_DESIGN, scenario, samples=100, seed=0)
    m = result.means()
    mse, ts, os_ = paper
    assert m["mse"] == pytest.approx(mse, rel=0.02)
    assert m["settling_time"] == pytest.approx(ts, abs=0.3)
    assert m["overshoot"] == pytest.approx(os_, abs=1.5)
    assert result.stable_fraction() == 1.0


def test_json_summary_shape():
    scenario = acjax.load_ladder("ball_beam")[0]
    result = acjax.evaluate(
        "ball_beam", "FSF", {"K1": 1, "K2": 20, "K3": 10, "K4": 1}, scenario, samples=3
    )
    data = result.to_json()
    assert set(data) == {
        "plant",
        "controller",
        "params",
        "scenario",
        "samples",
        "profile",
        "metrics",
        "stable_fraction",
    }
    assert set(data["metrics"]) == set(acjax.METRIC_NAMES)
    assert set(data["metrics"]["mse"]) == {"mean", "std", "p05", "p50", "p95", "worst"}
    assert data["metrics"]["settling_time"]["mean"] is None  # never settles -> null
    assert data["stable_fraction"] == 0.0


def test_bad_parameters_are_clear_errors():
    scenario = acjax.load_ladder("dc_motor")[0]
    with pytest.raises(acjax.ConfigError, match="P takes parameters Kp; unknown: Kd"):
        acjax.evaluate("dc_motor", "P", {"Kp": 1.0, "Kd": 2.0}, scenario, samples=1)
    with pytest.raises(acjax.ConfigError, match="missing: Ki"):
        acjax.evaluate("dc_motor", "PI", {"Kp": 1.0}, scenario, samples=1)
    with pytest.raises(acjax.ConfigError, match="finite"):
        acjax.evaluate("dc_motor", "P", {"Kp": float("nan")}, scenario, samples=1)
    with pytest.raises(acjax.ConfigError, match="valid: P, PI, PD, PID, FSF"):
        acjax.evaluate("dc_motor", "LQG", {"Kp": 1.0}, scenario, samples=1)


def test_the_monte_carlo_options_travel_whole_and_are_checked_once():
    scenario = acjax.load_ladder("dc_motor")[1]
    options = acjax.MonteCarloOptions(samples=6, seed=3, profile="standard", solver="rk4")
    assert options.profile == acjax.StandardProfile() and options.solver == acjax.RK4()
    with pytest.raises(AttributeError):
        options.samples = 7  # immutable: one object shared by every holder
    whole = acjax.evaluate("dc_motor", "PI", {"Kp": 20.0, "Ki": 5.0}, scenario, options)
    keywords = acjax.evaluate("dc_motor", "PI", {"Kp": 20.0, "Ki": 5.0}, scenario, samples=6,
                              seed=3, profile="standard", solver="rk4")  # fmt: skip
    assert whole.samples == 6 and whole.seed == 3 and whole.solver == "rk4"
    np.testing.assert_array_equal(whole.per_sample["mse"], keywords.per_sample["mse"])
    # a keyword overrides its field of the options, the others stand
    other = acjax.evaluate("dc_motor", "PI", {"Kp": 20.0, "Ki": 5.0}, scenario, options, seed=4)
    assert other.seed == 4 and other.samples == 6 and other.profile == "standard"
    assert not np.array_equal(other.per_sample["mse"], whole.per_sample["mse"])
    bad_fields = [({"samples": 0}, "samples must be in"), ({"seed": -1}, "seed"),
                  ({"samples": 2.5}, "integer"), ({"profile": "nosuch"}, "profile"),
                  ({"solver": "nosuch"}, "solver"), ({"dtype": "float16"}, "dtype")]
    for bad, message in bad_fields:
        with pytest.raises(acjax.ConfigError, match=message):
            acjax.MonteCarloOptions(**bad)
        with pytest.raises(acjax.ConfigError, match=message):
            options.replace(**bad)


def test_a_runs_options_give_its_monte_carlo():
    from orchestrator import RunConfig

    options = RunConfig(plant="dc_motor", samples=12, seed=5, profile="standard").monte_carlo()
    assert (options.samples, options.seed) == (12, 5)
    assert options.profile == acjax.StandardProfile().noise_robust()


@pytest.mark.parametrize(("profile", "robust"), [("paper", False), ("paper", True),
                                               ("standard", True)])  # fmt: skip
def test_paired_gains_simulate_each_sample_as_the_full_batch_does(profile, robust):
    """``paired``: sample j of candidate p runs with its own gains[p, j], the diagonal of the
    full P*N x N batch (with noise bands per sample under a noise-robust profile, and with
    none)."""
    from acjax._metrics import profile_named
    from acjax._montecarlo import MonteCarloOptions, _simulate
    from acjax.metrics import METRIC_NAMES

    plant = acjax.resolve_plant("dc_motor")
    scenario = acjax.load_ladder("dc_motor")[2]  # noise, disturbance and uncertainty
    n = 8
    chosen = profile_named(profile)
    options = MonteCarloOptions(samples=n, seed=5,
                                profile=chosen.noise_robust() if robust else chosen)
    gains = np.random.default_rng(1).uniform([20.0, 2.0], [60.0, 15.0], (2, n, 2))
    controller = acjax.make_controller("PD", plant)
    paired = _simulate(plant, controller, gains, scenario, options, record=False, paired=True)
    full = _simulate(plant, controller, gains.reshape(-1, 2), scenario, options, record=False)
    diagonal = np.arange(n)
    for name in METRIC_NAMES:
        want = full.per_sample[name].reshape(2, n, n)[:, diagonal, diagonal]
        np.testing.assert_allclose(paired.per_sample[name], want, rtol=1e-12, atol=1e-12)
    assert np.unique(paired.per_sample["mse"]).size == 2 * n
