"""A designed controller handed over: the discrete law the Monte Carlo ran (its update,
start, saturation and C(z)), as C and Python code too; C(s) of an output family; the gain
vector of state feedback; a sampled loop design's C(z); and a C(s)'s Tustin discretisation
as difference-equation coefficients."""

from acjax._codegen import c_source, python_source
from acjax._export import (
    controller_design,
    controller_tf,
    delayed,
    difference_equation,
    discrete_law,
    loop_law,
    pid_discrete_tf,
    tustin,
)

__all__ = [
    "c_source",
    "controller_design",
    "controller_tf",
    "delayed",
    "difference_equation",
    "discrete_law",
    "loop_law",
    "pid_discrete_tf",
    "python_source",
    "tustin",
]
