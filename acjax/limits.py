"""What a verdict of `infeasible` or `not met` rests on: certificates that no gains of a
family make the linearised loop Hurwitz or give a loop the gain margin its spec asks for, the
certified lower bound on the MSE of a plant affine in its state and input (whose program's
solution is the best input there), and the best input found within the actuator limit under
a Monte Carlo of any plant (not a bound)."""

from acjax._bound import MSEBound, is_affine, mse_lower_bound
from acjax._certify import Certificate, certify, certify_gain_margin, certify_loop
from acjax._limit import (
    InputLimit,
    OpenLoopInput,
    best_input,
    judge_inputs,
)

__all__ = [
    "Certificate",
    "InputLimit",
    "MSEBound",
    "OpenLoopInput",
    "best_input",
    "certify",
    "certify_gain_margin",
    "certify_loop",
    "is_affine",
    "judge_inputs",
    "mse_lower_bound",
]
