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
