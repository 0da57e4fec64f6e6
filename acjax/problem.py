"""The design problem of any plant: the search ranges of a controller family (declared, or
derived from the linearisation) and the three-rung ladder built from a spec."""

from acjax._problem import (
    CROSSOVER_PER_HORIZON,
    DISTURBANCE_FRACTION,
    MARGIN_METRICS,
    MAX_ABS_GAIN,
    NOISE_FRACTION,
    UNCERTAINTY,
    crossover,
    linear_loops,
    loop_margins,
    search_ranges,
    spec_ladder,
)
from acjax._scenario import has_shipped_ladder

__all__ = [
    "CROSSOVER_PER_HORIZON",
    "DISTURBANCE_FRACTION",
    "MARGIN_METRICS",
    "MAX_ABS_GAIN",
    "NOISE_FRACTION",
    "UNCERTAINTY",
    "crossover",
    "has_shipped_ladder",
    "linear_loops",
    "loop_margins",
    "search_ranges",
    "spec_ladder",
]
