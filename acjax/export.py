"""A designed controller handed over: C(s) of an output family, the gain vector of state
feedback, and C(s)'s Tustin discretisation as difference-equation coefficients."""

from acjax._export import (
    controller_design,
    controller_tf,
    difference_equation,
    tustin,
)

__all__ = [
    "controller_design",
    "controller_tf",
    "difference_equation",
    "tustin",
]
