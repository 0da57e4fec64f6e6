"""``acjax plot``: PNG pictures of a design from its MCAP log."""

from __future__ import annotations

import argparse

from acjax import internal as commandline


def cmd_plot(args: argparse.Namespace) -> int:
    from orchestrator.studies.plot import plot_log

    for path in plot_log(args.file, args.out):
        print(path)
    return 0


def register_plot(sub: argparse._SubParsersAction) -> None:
    plot = sub.add_parser(
        "plot",
        help="PNG pictures of a design from its MCAP log",
        description="Draw a run's or a ControlEval task's MCAP as PNG files and print their "
        "paths. A design run: per scenario, the final design's output and command (mean and "
        "5-95 %% band over the Monte Carlo samples) with the settling band and the overshoot "
        "target; per iteration, the parameters and metrics with scenario boundaries and "
        "target lines. A ControlEval task: the closed loop's step response with the "
        "settling-time window and the steady-state bound, and the Bode plot of C G with its "
        "gain and phase margins.",
        **commandline.examples(
            "acjax plot bb.mcap                       # writes bb/scenario-I-FSF.png, ...",
            "acjax plot controleval/run/builtin/higher_order/15-trial0.mcap --out pics",
        ),
    )
    plot.add_argument("file", help="a run's or a ControlEval task's .mcap")
    plot.add_argument("--out", help="directory (default: beside the log, named after it)")
    plot.set_defaults(handler=cmd_plot)
