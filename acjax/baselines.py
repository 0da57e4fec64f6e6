"""The designs an agent's are compared with: LQR (checked by autodiff), the automatic PID
tuner, the gradient tuner, and the comparison table of every method."""

from acjax._compare import PAPER_ROWS, compare, markdown
from acjax._gradtune import GradTuneResult, gradtune
from acjax._lqr import DEFAULT_WEIGHTS, LQRResult, OptimalityError, linearize, lqr
from acjax._pidtune import PIDTuneResult, pidtune

__all__ = [
    "DEFAULT_WEIGHTS",
    "GradTuneResult",
    "LQRResult",
    "OptimalityError",
    "PAPER_ROWS",
    "PIDTuneResult",
    "compare",
    "gradtune",
    "linearize",
    "lqr",
    "markdown",
    "pidtune",
]
