"""Linear loops in JAX, batched over candidates: the loop controllers (PI, PID, lead-lag) as
transfer functions, the loop C G, its gain and phase margins, closed-loop poles and exact
step-response metrics (python-control's conventions)."""

from acjax._loopcontrollers import (
    LOOP_CONTROLLERS,
    PI,
    PID,
    LoopController,
)
from acjax._loops import (
    closed_loop_poles,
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
    "loop_metrics",
    "loop_tf",
    "margins",
    "pid_tf",
    "step_metrics",
]
