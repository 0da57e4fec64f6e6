"""``acjax export``: the designed controller as the next tool takes it."""

from __future__ import annotations

import argparse
from pathlib import Path

from acjax import internal as commandline


def cmd_export(args: argparse.Namespace) -> int:
    from orchestrator.studies.export import design_code, export_text, final_design, law_at

    design = final_design(args.file)
    check = None
    simulated = "law" in design and design["law"]["form"] != "transfer function"
    if args.dt is not None and simulated and args.format == "text":
        from orchestrator.studies.export import recheck

        check = recheck(args.file, args.dt)
    if args.format != "text":
        text = design_code(design, args.format, args.dt)
    elif args.json:
        from acjax.export import tustin

        if args.dt is not None and "law" in design:
            design["at_dt"], design["check"] = law_at(design, args.dt), check
        elif args.dt is not None and design["family"] != "FSF":
            b, a = tustin(design["num"], design["den"], args.dt)
            design["tustin"] = {"dt": args.dt, "b": b, "a": a}
        from acjax.cli import json_text

        text = json_text(design)
    else:
        from orchestrator.studies.export import recheck_lines

        text = "\n".join([export_text(design, args.dt), *recheck_lines(check or [])]) + "\n"
    if args.output:
        Path(args.output).parent.mkdir(parents=True, exist_ok=True)
        Path(args.output).write_text(text)
        print(f"written: {args.output}")
    else:
        print(text, end="")
    return 0


def register_export(sub: argparse._SubParsersAction) -> None:
    exp = sub.add_parser(
        "export",
        help="the designed controller: the checked discrete law, as text, JSON, C or Python",
        description="Hand over the final design of a run's or a loop task's MCAP log. A "
        "run's design is the law its Monte Carlo ran, at its sample time (the simulation "
        "step, or --controller-dt): its update, the state it starts from, the saturation at "
        "the actuator limit and its anti-windup, and its linear part C(z) (u_k = C(z) e_k, "
        "e = target - y; powers of z, highest first) with its difference equation; C(s) is "
        "printed only as the proper approximation it is. --format c writes a C99 header "
        "(acjax_ctrl, acjax_ctrl_init, acjax_ctrl_step(c, measurement, target)), --format "
        "python a "
        "module with a class Controller (reset(), step(measurement, target=0.0)); the "
        "measurement is the measured output, or the state vector for FSF. --dt TS gives the "
        "same law at TS and re-checks it there: every rung of the run's ladder simulated "
        "again on the same draws with the controller sampling every TS, each rung's metrics "
        "and verdict (in --json as check). A loop task's design "
        "(ControlEval, acjax design) is the C(s) judged in continuous time, with --dt its "
        "Tustin form. orchestrator.load_design(path) returns C(z) (or C(s)) as a "
        "python-control TransferFunction.",
        **commandline.examples(
            "acjax export run.mcap",
            "acjax export run.mcap --format c --output controller.h",
            "acjax export run.mcap --format python --output controller.py",
            "acjax export run.mcap --json",
            "acjax export controleval/run/builtin/higher_order/0-trial0.mcap --dt 0.001 --json",
        ),
    )
    exp.add_argument("file", help="a run's or a loop task's .mcap")
    exp.add_argument("--format", choices=("text", "c", "python"), default="text",
                     help="text (default), a C99 header or a Python module")  # fmt: skip
    exp.add_argument("--output", metavar="FILE", help="write it there (default: stdout)")
    exp.add_argument("--dt", type=commandline.seconds, default=None,
                     help="sample time [s]: a run's law at it (as text or --json, re-checked "
                     "on the run's ladder where it is a whole number of integration steps); "
                     "a loop task's Tustin form")  # fmt: skip
    commandline.add_json(exp, "the design")
    exp.set_defaults(handler=cmd_export)  # an older log's law is rebuilt, in float64
