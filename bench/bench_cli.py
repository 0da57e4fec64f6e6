"""How fast the command line answers: ``acjax --help``, ``acjax run --help`` and a usage
error, each against ``python -c "import jax"`` timed in the same run (fresh processes,
median of --repeats).

Usage: python bench/bench_cli.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import time

CASES = {
    "python -c 'import jax'": [sys.executable, "-c", "import jax"],
    "acjax --help": ["acjax", "--help"],
    "acjax run --help": ["acjax", "run", "--help"],
    "acjax run --plant nosuch": ["acjax", "run", "--plant", "nosuch"],
    "acjax controleval --help": ["acjax", "controleval", "--help"],
}


def timed(argv: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(argv, capture_output=True, check=False)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    if shutil.which("acjax") is None:
        raise SystemExit("acjax is not on PATH: pip install -e . first")
    for argv in CASES.values():  # warm the file cache
        timed(argv)
    rows = {name: statistics.median(timed(argv) for _ in range(args.repeats))
            for name, argv in CASES.items()}  # fmt: skip
    baseline = rows["python -c 'import jax'"]
    print(json.dumps({name: {"s": round(t, 3), "of import jax": round(t / baseline, 3)}
                      for name, t in rows.items()}, indent=2))  # fmt: skip


if __name__ == "__main__":
    main()
