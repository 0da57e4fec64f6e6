"""Spec: upper and lower bounds, windows, misses with their distance, and the paper's targets
as a Spec that judges exactly as the targets did."""

from __future__ import annotations

import math

import pytest
from pydantic import ValidationError

from acjax import Bound, Spec, Targets


def test_upper_lower_and_window_bounds():
    spec = Spec.of(
        Bound.at_most("overshoot", 5.0),
        Bound.at_least("phase_margin", 45.0),
        Bound.within("settling_time", 1.0, 4.0),
    )
    ok = {"overshoot": 4.0, "phase_margin": 50.0, "settling_time": 2.0}
    assert spec.met(ok) and spec.misses(ok) == []
    bad = {"overshoot": 6.5, "phase_margin": 40.0, "settling_time": 0.5}
    misses = spec.misses(bad)
    assert [(m.metric, m.relation, m.limit) for m in misses] == [
        ("overshoot", "<=", 5.0),
        ("phase_margin", ">=", 45.0),
        ("settling_time", ">=", 1.0),
    ]
    assert [m.by for m in misses] == pytest.approx([1.5, 5.0, 0.5])
    assert str(misses[0]) == "overshoot 6.5 (needs <= 5)"
    assert not spec.met(bad | {"settling_time": 4.5})
    assert spec.upper("settling_time") == 4.0 and spec.lower("phase_margin") == 45.0
    assert spec.upper("mse") == math.inf and spec.lower("mse") == -math.inf


def test_non_finite_values():
    spec = Spec.of(Bound.at_most("settling_time", 3.0), Bound.at_least("gain_margin", 2.0))
    # null in a log is a time that never happens: +inf, which misses an upper bound...
    miss = spec.misses({"settling_time": None, "gain_margin": math.inf})
    assert [(m.metric, m.by) for m in miss] == [("settling_time", math.inf)]
    # ...and NaN misses every bound
    assert len(spec.misses({"settling_time": math.nan, "gain_margin": math.nan})) == 2


def test_bad_bounds_and_metrics_are_errors():
    with pytest.raises(ValidationError, match="lower or an upper"):
        Bound(metric="mse")
    with pytest.raises(ValidationError, match="lower 2.0 > upper 1.0"):
        Bound.within("mse", 2.0, 1.0)
    with pytest.raises(Exception, match="'phase_margin'"):
        Spec.of(Bound.at_least("phase_margin", 45)).misses({"mse": 1.0})


def test_paper_targets_as_a_spec():
    spec = Spec.from_targets(Targets(mse=0.9, settling_time=3.0, overshoot=10.0))
    m = {"mse": 0.85, "settling_time": 2.9, "overshoot": 9.0, "stable": 1.0}
    assert spec.met(m)
    assert [x.metric for x in spec.misses(m | {"stable": 0.99})] == ["stable"]
    assert [x.metric for x in spec.misses(m | {"mse": 0.91, "overshoot": 10.5})] == [
        "mse",
        "overshoot",
    ]
    assert Spec.from_targets(None).describe() == "stable >= 1"
    assert (
        spec.with_bounds(Bound.at_most("zero_crossings", 5))
        .describe()
        .endswith("zero_crossings <= 5")
    )
