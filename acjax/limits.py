"""What a verdict of `unreachable` rests on: certificates that no gains of a family make the
linearised loop Hurwitz, and the best input within the actuator limit under a Monte Carlo."""

from acjax._certify import Certificate, certify
from acjax._limit import (
    InputLimit,
    OpenLoopInput,
    best_input,
)

__all__ = [
    "Certificate",
    "InputLimit",
    "OpenLoopInput",
    "best_input",
    "certify",
]
