"""The designs an agent's are compared with: LQR (checked by autodiff), the automatic PID
tuner, the gradient tuner, and the comparison table of every method."""

from acjax._compare import compare, markdown
from acjax._gradtune import gradtune
from acjax._lqr import DEFAULT_WEIGHTS, linearize, lqr
from acjax._pidtune import pidtune

__all__ = [
    "DEFAULT_WEIGHTS",
    "compare",
    "gradtune",
    "linearize",
    "lqr",
    "markdown",
    "pidtune",
]
