"""ControlEval: the batched loop metrics against judging each candidate with python-control,
and the builtin agents on a folder of ControlEval tasks (the command a user runs).

1. Candidate throughput on one task of each plant kind: the same 576-candidate lead-lag
   screen judged by ``LoopEvaluator`` (margins, poles and step response in one JAX call)
   and, on a 24-candidate sample of it, by the python-control judge one design at a time
   (what a brute-force search with python-control does); ratio in candidates per second.
2. The robustness metrics (sensitivity and complementary peaks, disk and delay margins,
   bandwidth, noise gain, with the gain and phase margins) of 1,008 PID candidates on one
   task in one batched call, against python-control computing the same on a 24-candidate
   sample of them (``stability_margins``, ``disk_margins`` and the peaks of a
   ``frequency_response`` on 5,000 points); ratio in candidates per second.
3. ``acjax design`` with ``--uncertainty 0.2`` (the vertices and 100 plants drawn from the
   box) against the same design on the nominal plant, each in a fresh process.
4. ``acjax controleval TASKS`` in a fresh process, timed from the command's start (JAX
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

import control
import numpy as np

import acjax
from acjax.controleval import load_tasks
from acjax.internal import machine_speed_probe_s
from acjax.linear import LoopEvaluator, judge, plant_task, plant_tf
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


#: The robustness benchmark's candidates, spec and frequency grid for python-control
ROBUST_CANDIDATES = 1008
ROBUST_SPEC = ("sensitivity_peak<=2, complementary_peak<=1.5, disk_margin>=0.3, "
               "delay_margin>=0.05, bandwidth>=0.1, noise_gain<=100, phase_margin>=45")
ROBUST_GRID = np.logspace(-3, 3, 5000)


def _python_control_robustness(c, g) -> dict:
    """What the batched call computes, by python-control one candidate at a time."""
    loop = c * g
    gm, pm, _, _, wpc, wgc = control.stability_margins(loop, returnall=False)
    alpha = control.disk_margins(loop, ROBUST_GRID)[0]
    s = control.feedback(1, loop)
    peaks = [float(np.max(np.abs(control.frequency_response(sys, ROBUST_GRID).complex)))
             for sys in (s, loop * s, c * s)]  # fmt: skip
    return {"gm": gm, "pm": pm, "disk": alpha, "peaks": peaks}


def robustness_throughput() -> dict:
    task = plant_task("tf:[1]/[1,2,1]@0.3", ROBUST_SPEC)
    evaluator = LoopEvaluator(task, LOOP_CONTROLLERS["PID"])
    ranges = evaluator.default_ranges()
    rng = np.random.default_rng(0)
    values = np.stack([np.exp(rng.uniform(np.log(lo), np.log(hi), ROBUST_CANDIDATES))
                       for lo, hi in ranges.values()], axis=1)  # fmt: skip
    evaluator(values)  # compile
    start = time.perf_counter()
    evaluator(values)
    jax_s = time.perf_counter() - start
    g = plant_tf(task)
    sample = values[:: len(values) // JUDGED_SAMPLE][:JUDGED_SAMPLE]
    start = time.perf_counter()
    for v in sample:
        num, den = evaluator.transfer_function(dict(zip(evaluator.controller.params, v,
                                                        strict=True)))  # fmt: skip
        _python_control_robustness(control.tf(num, den), g)
    per_candidate = (time.perf_counter() - start) / len(sample)
    return {"task": task.file, "candidates": len(values), "batched ms": round(jax_s * 1e3, 1),
            "python-control ms/cand": round(per_candidate * 1e3, 2),
            "x": round(per_candidate * len(values) / jax_s)}  # fmt: skip


def design_run(args: list[str]) -> float:
    """``acjax design ARGS`` in a fresh process (a new output), its wall time."""
    work = Path(tempfile.mkdtemp())
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "acjax.cli", "design", *args, "--out", str(work),
                    "--quiet"], capture_output=True, text=True, check=True)  # fmt: skip
    return time.perf_counter() - start


def uncertainty_cost() -> list[dict]:
    base = ["tf:[4]/[1,2,4]", "--u-max", "2", "--spec", "phase_margin>=45, settling_time<=4"]
    nominal = design_run(base)
    robust = design_run([*base, "--uncertainty", "0.2"])
    return [{"design": "nominal", "wall s": round(nominal, 1), "x": 1.0},
            {"design": "--uncertainty 0.2", "wall s": round(robust, 1),
             "x": round(robust / nominal, 2)}]  # fmt: skip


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
    print("\n## Robustness metrics of 1,008 candidates\n")
    print(table([robustness_throughput()]))
    print("\n## acjax design under uncertainty (fresh processes)\n")
    print(table(uncertainty_cost()))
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
