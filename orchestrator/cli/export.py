"""``acjax export``: the designed controller as the next tool takes it."""

from __future__ import annotations

import argparse

from acjax import _internal as commandline


def cmd_export(args: argparse.Namespace) -> int:
    from orchestrator.studies.export import export_text, final_design

    design = final_design(args.file)
    if args.json:
        from acjax.cli import emit_json
        from acjax.export import tustin

        if args.dt is not None and design["family"] != "FSF":
            b, a = tustin(design["num"], design["den"], args.dt)
            design["tustin"] = {"dt": args.dt, "b": b, "a": a}
        emit_json(design)
        return 0
    print(export_text(design, args.dt))
    return 0


def register_export(sub: argparse._SubParsersAction) -> None:
    exp = sub.add_parser(
        "export",
        help="the designed controller: C(s), its discrete form, or the FSF gain",
        description="Print the final design of a run's or a ControlEval task's MCAP log as "
        "the next tool takes it: C(s) = num(s) / den(s) of the output families (u = C(s) e, "
        "e = target - y), with --dt its Tustin discretisation as difference-equation "
        "coefficients (b, a in powers of z^-1, a[0] = 1); for FSF the gain K of u = -K x "
        "with the state names. orchestrator.load_design(path) returns it as a "
        "python-control TransferFunction.",
        **commandline.examples(
            "acjax export run.mcap",
            "acjax export run.mcap --dt 0.01",
            "acjax export controleval/run/builtin/higher_order/0-trial0.mcap --dt 0.001 --json",
        ),
    )
    exp.add_argument("file", help="a run's or a ControlEval task's .mcap")
    exp.add_argument("--dt", type=commandline.seconds, default=None,
                     help="sample time [s] of the Tustin discretisation")  # fmt: skip
    commandline.add_json(exp, "the design")
    exp.set_defaults(handler=cmd_export, uses_jax=False)
