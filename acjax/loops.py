"""Linear loops in JAX, batched over candidates: the loop controllers (PI, PID, lead-lag) as
transfer functions, the loop C G, its gain, phase and delay margins (continuous or
sampled), closed-loop poles, exact step-response metrics and the robustness metrics
(sensitivity peaks, disk margin, bandwidth, noise gain, load IAE), in python-control's
conventions."""

from acjax._loopcontrollers import (
    LOOP_CONTROLLERS,
    PI,
    PID,
    LoopController,
)
from acjax._loops import (
    closed_loop_poles,
    frequency_grid,
    frequency_metrics,
    load_iae,
    loop_metrics,
    loop_tf,
    margins,
    pid_tf,
    step_metrics,
)

__all__ = [
    "LOOP_CONTROLLERS",
    "LoopController",
    "PI",
    "PID",
    "closed_loop_poles",
    "frequency_grid",
    "frequency_metrics",
    "load_iae",
    "loop_metrics",
    "loop_tf",
    "margins",
    "pid_tf",
    "step_metrics",
]
