"""The orchestrator's commands of ``acjax``, one module each: its options and its handler."""

from __future__ import annotations

import argparse

from orchestrator.cli.compare import register_compare
from orchestrator.cli.controleval import register_controleval
from orchestrator.cli.design import register_design
from orchestrator.cli.export import register_export
from orchestrator.cli.log import register_log
from orchestrator.cli.plot import register_plot
from orchestrator.cli.report import register_report
from orchestrator.cli.run import register_run
from orchestrator.cli.serve_local import register_serve_local
from orchestrator.cli.sweep import register_sweep


def register(sub: argparse._SubParsersAction) -> None:
    """Every command of the orchestrator, in the order ``acjax --help`` lists them."""
    register_run(sub)
    register_sweep(sub)
    register_report(sub)
    register_design(sub)
    register_controleval(sub)
    register_plot(sub)
    register_serve_local(sub)
    register_compare(sub)
    register_export(sub)
    register_log(sub)
