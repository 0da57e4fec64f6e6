"""The metrics of a step response and the profiles that define them: the paper's
conventions (:class:`PaperProfile`) or the textbook ones (:class:`StandardProfile`), each
with a noise-robust variant for judging noisy runs."""

from acjax._metrics import (
    METRIC_NAMES,
    MetricProfile,
    PaperProfile,
    StandardProfile,
)

__all__ = [
    "METRIC_NAMES",
    "MetricProfile",
    "PaperProfile",
    "StandardProfile",
]
