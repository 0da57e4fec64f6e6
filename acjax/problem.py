"""The design problem of any plant: the search ranges of a controller family (declared, or
derived from the linearisation) and the three-rung ladder built from a spec."""

from acjax._problem import (
    MARGIN_METRICS,
    MAX_ABS_GAIN,
    crossover,
    loop_margins,
    search_ranges,
    spec_ladder,
)

__all__ = [
    "MARGIN_METRICS",
    "MAX_ABS_GAIN",
    "crossover",
    "loop_margins",
    "search_ranges",
    "spec_ladder",
]
