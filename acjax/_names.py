"""The names the command line offers before anything heavy is imported: controller kinds,
metric profiles, solvers and loop-controller families. The registries they name
(``acjax._controllers``, ``acjax._metrics.PROFILES``, ``acjax._solvers.SOLVERS``,
``acjax._loopcontrollers.LOOP_CONTROLLERS``) are keyed by exactly these (a test checks)."""

from __future__ import annotations

#: The controller kinds of a design run: on the measured output's error, or full-state feedback
CONTROLLER_KINDS = ("P", "PI", "PD", "PID", "FSF")
#: The metric profiles' names (paper: reproduces the paper's logs; standard: the textbook's)
PROFILE_NAMES = ("paper", "standard")
#: The solvers' names at the command line and in YAML
SOLVER_NAMES = ("euler", "rk4", "tsit5")
#: The loop controllers' families of a linear loop design (ControlEval, acjax design)
LOOP_CONTROLLER_NAMES = ("PI", "PID", "LEADLAG", "P", "PD")
#: The Monte Carlo's samples per candidate unless told otherwise (the paper's 100)
DEFAULT_SAMPLES = 100
#: The anti-windup laws of the families with an integral (acjax.PIDController)
ANTI_WINDUP = ("none", "clamp", "back-calculation")
#: The most Monte Carlo samples a call (and ``--samples``) takes
MAX_SAMPLES = 100_000
#: The largest gain magnitude the simulator takes (a larger one is an input error; search
#: ranges, the Juror's included, stay within it)
MAX_ABS_GAIN = 1e6
#: The metrics of a Monte Carlo run (acjax._metrics computes them in this order)
METRIC_NAMES = (
    "mse",
    "rmse",
    "settling_time",
    "overshoot",
    "rise_time",
    "zero_crossings",
    "control_zero_crossings",
    "control_effort",
    "steady_state_error",
    "stable",
)
#: The frequency-domain metrics of a design run's loop, linearised at the operating point
#: (each from L alone: the loop C G at the output, or K (sI - A)^-1 B at the input for FSF)
MARGIN_METRICS = ("gain_margin", "phase_margin", "delay_margin", "sensitivity_peak",
                  "complementary_peak", "disk_margin", "bandwidth")  # fmt: skip
#: The values each metric can take (least, greatest): a bound outside them can never be met
METRIC_RANGES = {
    **{name: (0.0, float("inf")) for name in METRIC_NAMES},
    "stable": (0.0, 1.0),  # the fraction of samples that stayed within bounds and settled
    "gain_margin": (0.0, float("inf")),  # a ratio
}
#: The metrics of a linear loop a spec of ``acjax design`` may bound (the judge measures them)
LOOP_METRICS = (
    "max_pole_real", "phase_margin", "gain_margin", "steady_state_error", "settling_time",
    "overshoot", "control_peak", "sensitivity_peak", "complementary_peak", "delay_margin",
    "disk_margin", "bandwidth", "noise_gain", "load_iae",
)  # fmt: skip

#: The monitoring event a compiled simulator read from disk reports (its duration), so that
#: a time profile counts it as compilation (see :mod:`acjax._programs`)
PROGRAM_LOAD_EVENT = "/acjax/program_load_duration"
