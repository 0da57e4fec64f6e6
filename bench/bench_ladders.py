"""Where each paper ladder's time goes: ``acjax run --plant P --json`` for every shipped plant
(builtin agents, defaults, seed 0), each in a fresh process, its verdicts, evaluations and
time profile, and the ratio of its wall time to its own Monte Carlo calls' (the target: at
most 2x). It then checks the README's verdict table against the verdicts the runs printed
(each row's verdict cell must say :func:`verdict_phrases` of its run, and every number it
quotes must be one of the run's summary at the precision quoted) and exits 1 where the table
is wrong.

Usage: python bench/bench_ladders.py [--plants dc_motor,inverted_pendulum] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from orchestrator.timing import PHASES

#: A ladder run's phases: the linear loop's, and the command's start-up (a run's profile
#: starts with its setup), are a design's and a study's only
RUN_PHASES = [p for p in PHASES if p not in ("startup", "loop_metrics", "judge")]

LADDERS = {
    "ball_beam": [],
    "dc_motor": [],
    "inverted_pendulum": [],
    "double_pendulum": ["--controllers", "FSF"],
}


README = Path(__file__).resolve().parent.parent / "README.md"
#: A row of the README's verdict table: `| \`acjax run --plant P ...\` | verdicts | time |`
README_ROW = re.compile(
    r"^\| `acjax run --plant (?P<plant>\w+)(?P<extra>[^`]*)` \| (?P<cell>[^|]+) \|")
RUNGS = ("I", "II", "III")
#: A number a verdict cell quotes: 24, 0.8926, 4e-9 (not the digits of a word)
QUOTED_NUMBER = re.compile(r"(?<![\w.])\d+(?:\.\d+)?(?:e-?\d+)?(?![\w.])")


def and_list(items: list[str]) -> str:
    """``a``, ``a and b``, ``a, b and c``."""
    return items[0] if len(items) == 1 else f"{', '.join(items[:-1])} and {items[-1]}"


def verdict_phrases(verdicts: dict[str, dict[str, str]]) -> list[str]:
    """What a verdict cell must say for a run's verdicts (controller -> rung -> verdict): for
    each controller ending every rung alike, grouped with the others that end so, ``PD meets
    I, II and III`` or ``P and PI not met``; otherwise ``FSF: I met, II not met``."""
    uniform: dict[str, list[str]] = {}
    phrases = []
    for controller, rows in verdicts.items():
        ends = set(rows.values())
        if len(ends) == 1:
            uniform.setdefault(ends.pop(), []).append(controller)
        else:
            phrases.append(f"{controller}: " + ", ".join(f"{r} {v}" for r, v in rows.items()))
    for verdict, controllers in uniform.items():
        if verdict == "met":
            rungs = [r for r in RUNGS if r in verdicts[controllers[0]]]
            phrases.append(f"{and_list(controllers)} meets {and_list(rungs)}")
        else:
            phrases.append(f"{and_list(controllers)} {verdict}")
    return phrases


def numbers(tree) -> list[float]:
    """Every number of a JSON tree."""
    if isinstance(tree, dict):
        return [x for v in tree.values() for x in numbers(v)]
    if isinstance(tree, list):
        return [x for v in tree for x in numbers(v)]
    if isinstance(tree, (int, float)) and not isinstance(tree, bool):
        return [float(tree)]
    return []


def unbacked_numbers(cell: str, summary: dict) -> list[str]:
    """The numbers ``cell`` quotes that no number of ``summary`` rounds to, at the quoted
    precision (decimals, or one significant digit for ``4e-9``)."""
    values = numbers(summary)

    def shown(value: float, quoted: str) -> bool:
        if "e" in quoted:
            return float(f"{value:.0e}") == float(quoted)
        decimals = len(quoted.split(".")[1]) if "." in quoted else 0
        return f"{value:.{decimals}f}" == quoted

    return [q for q in QUOTED_NUMBER.findall(cell) if not any(shown(v, q) for v in values)]


def readme_rows(text: str) -> dict[tuple[str, str], str]:
    """The README verdict table: (plant, extra arguments) -> its verdict cell."""
    rows = {}
    for line in text.splitlines():
        match = README_ROW.match(line)
        if match:
            rows[match["plant"], match["extra"].strip()] = match["cell"].strip()
    return rows


def run(plant: str, extra: list[str], out: Path) -> tuple[dict, float]:
    """One ladder's summary and the command's wall time (start-up included)."""
    argv = ["acjax", "run", "--plant", plant, *extra, "--out", str(out / f"{plant}.mcap"),
            "--json", "--quiet"]  # fmt: skip
    start = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    if done.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(argv)} failed:\n{done.stderr[-2000:]}")
    (out / f"{plant}.json").write_text(done.stdout)
    return json.loads(done.stdout), wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--plants", default=",".join(LADDERS))
    parser.add_argument("--out", help="where the logs go (default: a temporary folder)")
    args = parser.parse_args()
    if shutil.which("acjax") is None:
        raise SystemExit("acjax is not on PATH: pip install -e . first")
    out = Path(args.out or tempfile.mkdtemp(prefix="bench-ladders-"))
    out.mkdir(parents=True, exist_ok=True)
    header = ["plant", "verdicts", "evaluations", "command s", "run s", *RUN_PHASES,
              "run / monte_carlo"]  # fmt: skip
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    table = readme_rows(README.read_text())
    wrong = []
    for plant in args.plants.split(","):
        extra = LADDERS.get(plant, [])
        summary, wall = run(plant, extra, out)
        cell = table.get((plant, " ".join(extra)))
        missing = [p for p in verdict_phrases(summary["verdicts"]) if cell is None or p not in cell]
        if missing:
            row = "is missing" if cell is None else "does not say"
            wrong.append(f"{plant}: the README's row {row} {'; '.join(missing)!r}")
        unbacked = unbacked_numbers(cell or "", summary)
        if unbacked:
            wrong.append(f"{plant}: the README's row quotes {', '.join(unbacked)}, which the run "
                         "did not print")
        profile = summary.get("time_profile") or {}
        verdicts = "; ".join(f"{c}: {', '.join(f'{r} {v}' for r, v in rows.items())}"
                             for c, rows in summary["verdicts"].items())  # fmt: skip
        mc = profile.get("monte_carlo", 0.0)
        ratio = f"{profile['wall'] / mc:.2f}x" if mc else "-"
        cells = [plant, verdicts, str(summary["evaluations"]), f"{wall:.1f}",
                 f"{profile.get('wall', 0.0):.1f}",
                 *(f"{profile.get(name, 0.0):.2f}" for name in RUN_PHASES), ratio]  # fmt: skip
        print("| " + " | ".join(cells) + " |", flush=True)
    if wrong:
        raise SystemExit("README verdict table disagrees with the runs:\n" + "\n".join(wrong))
    print("README verdict table: every row says what its run printed")


if __name__ == "__main__":
    main()
