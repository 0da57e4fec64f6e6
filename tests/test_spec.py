"""Spec: upper and lower bounds, windows, misses with their distance, and the paper's targets
as a Spec that judges exactly as the targets did."""

from __future__ import annotations

import math
import re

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


def test_a_spec_parses_from_the_text_its_bounds_and_misses_print():
    from acjax import Bound, Miss, Spec

    spec = Spec.parse("settling_time<=2, overshoot <= 5, mse<=0.1")
    assert spec == Spec.of(Bound.at_most("settling_time", 2.0), Bound.at_most("overshoot", 5.0),
                           Bound.at_most("mse", 0.1))  # fmt: skip
    both = Spec.parse("phase_margin>=45, gain_margin>=2, steady_state_error<=0.01, "
                      "settling_time in [1, 4]")  # fmt: skip
    assert both.bounds[-1] == Bound.within("settling_time", 1.0, 4.0)
    for s in (spec, both):  # the round trip: describe() writes what parse() reads
        assert Spec.parse(s.describe()) == s
        for bound in s.bounds:
            assert Spec.parse(str(bound)).bounds == (bound,)
    miss = Miss(metric="overshoot", value=6.5, relation="<=", limit=5.0, by=1.5)
    assert Spec.parse(miss.requirement).bounds == (Bound.at_most("overshoot", 5.0),)
    assert Spec.parse("steady_state_error = 0").bounds[0] == Bound.within(
        "steady_state_error", 0.0, 0.0
    )


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("rise <= 1", "unknown metric 'rise'"),
        ("mse <= fast", "cannot read the bound 'mse <= fast'"),
        ("settling_time in [4, 1]", "empty window"),
        ("mse <= 0.1, mse >= 0.2", "contradict"),
        ("", "empty"),
        ("mse <= 1,, overshoot <= 5", "empty bound"),
    ],
)
def test_a_bad_spec_names_its_token(text, says):
    from acjax import ConfigError, Spec

    with pytest.raises(ConfigError, match=re.escape(says)):
        Spec.parse(text, known=("mse", "settling_time", "overshoot"))
