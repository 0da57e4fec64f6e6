"""The design problem of any plant: the search ranges of a controller family (declared, or
derived from the linearisation), the three-rung ladder built from a spec, and the loop
linearised over a rung's whole uncertainty set."""

from acjax._montecarlo import sampled_parameters
from acjax._names import MARGIN_METRICS
from acjax._problem import (
    MAX_ABS_GAIN,
    crossover,
    loop_margins,
    search_ranges,
    spec_ladder,
)
from acjax._robust import LoopSpread, RobustLoops, box_vertices, uncertainty_loops

__all__ = [
    "LoopSpread",
    "MARGIN_METRICS",
    "MAX_ABS_GAIN",
    "RobustLoops",
    "box_vertices",
    "crossover",
    "loop_margins",
    "sampled_parameters",
    "search_ranges",
    "spec_ladder",
    "uncertainty_loops",
]
