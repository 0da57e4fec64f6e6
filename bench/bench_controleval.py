"""ControlEval: the batched loop metrics against judging each candidate with python-control,
and the builtin agents on a folder of ControlEval tasks (the command a user runs).

1. Candidate throughput on one task of each plant kind: the same 576-candidate lead-lag
   screen judged by ``LoopEvaluator`` (margins, poles and step response in one JAX call)
   and, on a 24-candidate sample of it, by the python-control judge one design at a time
   (what a brute-force search with python-control does); ratio in candidates per second.
2. ``acjax controleval TASKS`` in a fresh process, timed from the command's start (JAX
   start-up and every compilation included): per-category ASR and the wall time.

Usage: python bench/bench_controleval.py [TASKS_DIR] (default ../shared/controleval)
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import acjax
from acjax.controleval import load_tasks
from acjax.internal import machine_speed_probe_s
from acjax.linear import LoopEvaluator, judge
from acjax.loops import LOOP_CONTROLLERS
from orchestrator.linear.actor import from_unit
from orchestrator.linear.actor import screen as actor_screen

acjax.configure()

KINDS = ("first_order_stable_fast", "first_order_w_delay", "second_order_unstable",
         "higher_order")  # fmt: skip
JUDGED_SAMPLE = 24  #: candidates the python-control judge times


def screen(task) -> tuple[LoopEvaluator, np.ndarray]:
    """The builtin Actor's first lead-lag screen on ``task`` (its own grid)."""
    evaluator = LoopEvaluator(task, LOOP_CONTROLLERS["LEADLAG"])
    return evaluator, from_unit(actor_screen(3), evaluator.default_ranges())


def throughput(tasks) -> list[dict]:
    rows = []
    for kind in KINDS:
        task = next(t for t in tasks if t.category == kind)
        evaluator, values = screen(task)
        controller = evaluator.controller
        evaluator(values)  # compile
        start = time.perf_counter()
        repeats = 5
        for _ in range(repeats):
            evaluator(values)
        jax_s = (time.perf_counter() - start) / repeats
        sample = values[:: len(values) // JUDGED_SAMPLE][:JUDGED_SAMPLE]
        start = time.perf_counter()
        for v in sample:
            num, den = evaluator.transfer_function(dict(zip(controller.params, v, strict=True)))
            judge(task, num, den)
        judge_s = (time.perf_counter() - start) / len(sample)
        per_s = len(values) / jax_s
        rows.append({
            "task": f"{kind}#{task.id}", "candidates": len(values),
            "batched ms": round(jax_s * 1e3, 1), "batched cand/s": round(per_s),
            "python-control ms/cand": round(judge_s * 1e3, 2),
            "python-control cand/s": round(1 / judge_s, 1), "x": round(per_s * judge_s),
        })  # fmt: skip
    return rows


def full_run(folder: Path) -> tuple[float, dict]:
    """The command in a fresh process, cold: a new output and an empty compilation cache."""
    work = Path(tempfile.mkdtemp())
    env = {**os.environ, "ACJAX_CACHE_DIR": str(work / "cache")}
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "acjax.cli", "controleval", str(folder), "--out",
         str(work / "run"), "--json", "--quiet"],
        capture_output=True, text=True, check=True, env=env,
    )  # fmt: skip
    wall = time.perf_counter() - start
    return wall, json.loads(done.stdout)


def table(rows: list[dict]) -> str:
    head = list(rows[0])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(r[h]) for h in head) + " |" for r in rows]
    return "\n".join(lines)


def main() -> None:
    here = Path(__file__).resolve().parent
    folder = Path(sys.argv[1]) if len(sys.argv) > 1 else here.parent.parent / "shared/controleval"
    tasks = load_tasks([folder])
    print(f"machine_speed_probe_s: {machine_speed_probe_s():.3f}")
    print("\n## Candidates judged per second\n")
    print(table(throughput(tasks)))
    wall, data = full_run(folder)
    rows = [
        {"category": c, "tasks": s["tasks"], "ASR": f"{s['asr']:.0%}",
         "iterations": s["iterations"], "wall s/task": s["wall_s"]}
        for c, s in data["categories"].items()
    ]  # fmt: skip
    o = data["overall"]
    rows.append({"category": "**overall**", "tasks": o["tasks"], "ASR": f"{o['asr']:.0%}",
                 "iterations": o["iterations"], "wall s/task": o["wall_s"]})  # fmt: skip
    print(f"\n## acjax controleval {folder.name}: {len(data['tasks'])} tasks, {wall:.1f} s "
          "from the command's start\n")  # fmt: skip
    print(table(rows))


if __name__ == "__main__":
    main()
