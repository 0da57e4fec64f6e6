"""``acjax report``: the tables and figures of a sweep, a run or a ControlEval study."""

from __future__ import annotations

import argparse

from acjax import internal as commandline
from acjax.errors import ConfigError


def cmd_report(args: argparse.Namespace) -> int:
    from pathlib import Path

    from orchestrator.controleval.study import is_controleval_dir, write_controleval_report
    from orchestrator.studies.report import write_report

    if not Path(args.source).is_file() and is_controleval_dir(args.source):
        paths = write_controleval_report(args.source, args.out)
        print(open(paths["markdown"]).read())
        print("written: " + ", ".join(str(p) for p in paths.values()))
        return 0
    weights = tuple(float(w) for w in args.weights.split(","))
    if len(weights) != 3:
        raise ConfigError("--weights takes three numbers: MSE, overshoot, settling time")
    paths = write_report(args.source, args.out, weights=weights)
    print(open(paths["markdown"]).read())
    print("written: " + ", ".join(str(p) for p in paths.values()))
    return 0


def register_report(sub: argparse._SubParsersAction) -> None:
    rep = sub.add_parser(
        "report",
        help="paper-style tables and figures of a sweep or a run; a ControlEval study's table",
        description="For a ControlEval directory (acjax controleval --out): per-model, "
        "per-category ASR/AgSR tables. Otherwise: Table 4 layout (each model's best run by "
        "the weighted sum of MSE, overshoot and settling time) plus the LQR row, per-model "
        "statistics over seeds, CSV, Markdown and PNG figures like the paper's Fig. 6.",
        **commandline.examples("acjax report sweeps/dip", "acjax report controleval/cmp",
                               "acjax report run.mcap --out report/"),
    )  # fmt: skip
    rep.add_argument("source", help="a sweep directory or a run.mcap")
    rep.add_argument("--out", default=None, help="directory (default SOURCE/report)")
    rep.add_argument(
        "--weights",
        default="1,0.01,0.1",
        help="weights of MSE, overshoot %%, settling time s (default 1,0.01,0.1)",
    )
    rep.set_defaults(handler=cmd_report)
