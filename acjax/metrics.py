"""The metrics of a step response and the profiles that define them: the paper's
conventions (:class:`PaperProfile`) or the textbook ones (:class:`StandardProfile`), each
with a noise-robust variant for judging noisy runs."""

from acjax._metrics import (
    HIGHER_IS_BETTER,
    METRIC_NAMES,
    NOISE_BAND_SIGMAS,
    PROFILES,
    MetricProfile,
    PaperProfile,
    StandardProfile,
    profile_named,
)

__all__ = [
    "HIGHER_IS_BETTER",
    "METRIC_NAMES",
    "MetricProfile",
    "NOISE_BAND_SIGMAS",
    "PROFILES",
    "PaperProfile",
    "StandardProfile",
    "profile_named",
]
