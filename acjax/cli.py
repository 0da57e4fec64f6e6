"""The ``acjax`` command line: simulate, bench, plants (and, from the orchestrator, run/log)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence

from acjax._errors import AcjaxError, ConfigError

EXIT_USAGE = 2

Handler = Callable[[argparse.Namespace], int]
_COMMAND_MODULES = ("acjax._cli_core", "acjax._cli_baselines", "orchestrator._cli")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse's default prints usage too)
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="acjax",
        description=(
            "Automated controller design (AgenticControl) checked by a JAX Monte Carlo "
            "simulator. Every proposal is judged by N samples of noise, disturbance and "
            "parametric uncertainty in one compiled call."
        ),
        epilog="Run 'acjax COMMAND --help' for each command's options and examples.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    import importlib

    for name in _COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(sub)
    return parser


def emit_json(obj) -> None:
    """Print one strict JSON object (non-finite floats become null)."""

    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x) for x in v]
        return v

    print(json.dumps(clean(obj), indent=2, allow_nan=False))


def main(argv: Sequence[str] | None = None) -> int:
    from acjax._config import configure

    configure()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    if not getattr(args, "handler", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        return int(args.handler(args) or 0)
    except (ConfigError, KeyError) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"acjax: error: {message}", file=sys.stderr)
        return EXIT_USAGE
    except AcjaxError as exc:
        print(f"acjax: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("acjax: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. piped into head
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
