"""What a verdict of `unreachable` rests on: certificates that no gains of a family make the
linearised loop Hurwitz, and the best input within the actuator limit under a Monte Carlo."""

from acjax._certify import Certificate, certify
from acjax._limit import (
    LEARNING_RATE,
    NOTE,
    STEPS,
    InputLimit,
    OpenLoopInput,
    best_input,
    monte_carlo_fingerprint,
    without_disturbance,
)

__all__ = [
    "Certificate",
    "InputLimit",
    "LEARNING_RATE",
    "NOTE",
    "OpenLoopInput",
    "STEPS",
    "best_input",
    "certify",
    "monte_carlo_fingerprint",
    "without_disturbance",
]
