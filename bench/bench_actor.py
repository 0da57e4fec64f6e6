"""The builtin Actor's search against the random screen it replaced, on the same budget of
Monte Carlo evaluations: evaluations until a proposal meets the spec, and the best score
when the budget is spent. Both run the same loop (the Critic's schedule: EXPLORE for the
first 30 % of iterations, then EXPLOIT), judged by the same 100-sample Monte Carlo.

Usage: python bench/bench_actor.py [--budget 960] [--seeds 3] [--samples 100]
"""

from __future__ import annotations

import argparse
import functools
import json
import statistics
import time

import numpy as np

import acjax
from acjax import Spec
from orchestrator.agents import cma as actor_module
from orchestrator.agents.agent import recommended_strategy
from orchestrator.agents.analysis import Attempt, score
from orchestrator.agents.answers import CriticAnswer
from orchestrator.paper import Actor, PromptContext
from plants import get_plant

acjax.configure()

PROBLEMS = (
    ("ball_beam", "FSF", "II"),
    ("ball_beam", "FSF", "III"),
    ("double_pendulum", "FSF", "II"),
    ("dc_motor", "PD", "I"),
    ("dc_motor", "PID", "II"),
    ("dc_motor", "P", "I"),  # not met: the closest design counts
    ("inverted_pendulum", "FSF", "I"),  # not met likewise
    ("inverted_pendulum", "PID", "II"),
)
SCREEN_POPULATION = 24  #: the random screen's candidates per iteration
SCREEN_SIGMA_START, SCREEN_SIGMA_MIN = 0.15, 0.02


def random_screen(evaluator, ctx: PromptContext) -> dict:
    """The previous builtin Actor: EXPLORE draws candidates uniformly over the ranges (and
    keeps the middle and the best so far), EXPLOIT draws them around the best with a step
    that shrinks with the iterations; the best of one Monte Carlo call is proposed."""
    ranges = ctx.ranges
    lo = np.array([r[0] for r in ranges.values()])
    hi = np.array([r[1] for r in ranges.values()])
    rng = np.random.default_rng([ctx.seed, ctx.iteration, 17])
    best = min(ctx.history, key=lambda a: a.score) if ctx.history else None
    centre = None if best is None else (np.array(list(best.params.values())) - lo) / (hi - lo)
    if ctx.feedback.strategy == "EXPLOIT" and centre is not None:
        progress = ctx.iteration / ctx.max_iterations
        sigma = max(SCREEN_SIGMA_MIN, SCREEN_SIGMA_START * (1 - progress))
        units = np.clip(centre + sigma * rng.standard_normal((SCREEN_POPULATION, len(lo))), 0, 1)
        units[0] = centre
    else:
        units = rng.uniform(0, 1, (SCREEN_POPULATION, len(lo)))
        units[0] = 0.5
        if centre is not None:
            units[1] = centre
    candidates = [dict(zip(ranges, lo + u * (hi - lo), strict=True)) for u in units]
    results = evaluator(candidates)
    return candidates[int(np.argmin([r.score for r in results]))]


def run(problem, policy: str, budget: int, seed: int, samples: int) -> dict:
    plant_name, kind, scenario_id = problem
    plant = get_plant(plant_name)
    scenario = next(s for s in acjax.load_ladder(plant_name) if s.id == scenario_id)
    spec = scenario.spec()
    profile = acjax.PaperProfile().noise_robust()
    used = [0]

    def evaluator(candidates) -> list[Attempt]:
        used[0] += len(candidates)
        result = acjax.evaluate(plant, kind, list(candidates), scenario, samples=samples,
                                seed=seed, profile=profile)  # fmt: skip
        return [
            Attempt(0, result.params_dict(i), result.means(i), result.stable_fraction(i),
                    score(result.means(i), result.stable_fraction(i), spec))
            for i in range(result.population)
        ]  # fmt: skip

    per_iteration = (
        SCREEN_POPULATION if policy == "random screen"
        else actor_module.population_for(len(plant.default_ranges(kind)))
        * actor_module.LADDER_GENERATIONS
    )  # fmt: skip
    iterations = budget // per_iteration
    ctx = PromptContext(plant=plant, controller=kind, ranges=plant.default_ranges(kind),
                        spec=spec, max_iterations=iterations,
                        samples=samples, seed=seed)  # fmt: skip
    propose = (
        functools.partial(random_screen, evaluator) if policy == "random screen"
        else Actor(evaluator).policy
    )  # fmt: skip
    reached, started = None, time.perf_counter()
    for it in range(1, iterations + 1):
        ctx.iteration = it
        ctx.feedback = CriticAnswer(strategy=recommended_strategy(ctx), result_analysis="")
        proposal = {k: v for k, v in propose(ctx).items() if k != "reasoning"}
        attempt = evaluator([proposal])[0]
        attempt.iteration = it
        ctx.history.append(attempt)
        ctx.current = attempt
        if reached is None and Spec.met(spec, attempt.metrics):
            reached = used[0]
    best = min(ctx.history, key=lambda a: a.score)
    return {
        "evaluations_to_target": reached,
        "best_score": best.score,
        "best_mse": best.metrics["mse"],
        "met": spec.met(best.metrics),
        "wall_s": time.perf_counter() - started,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--budget", type=int, default=960)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--samples", type=int, default=100)
    args = parser.parse_args()
    rows = []
    for problem in PROBLEMS:
        for policy in ("random screen", "CMA-ES"):
            runs = [run(problem, policy, args.budget, s, args.samples) for s in range(args.seeds)]
            reached = [r["evaluations_to_target"] for r in runs if r["evaluations_to_target"]]
            rows.append({
                "problem": " ".join(problem),
                "policy": policy,
                "reached_target": f"{len(reached)}/{len(runs)}",
                "evaluations_to_target_median": statistics.median(reached) if reached else None,
                "best_score_median": round(statistics.median(r["best_score"] for r in runs), 4),
                "best_mse_median": round(statistics.median(r["best_mse"] for r in runs), 5),
                "wall_s_median": round(statistics.median(r["wall_s"] for r in runs), 1),
            })  # fmt: skip
            print(json.dumps(rows[-1]), flush=True)
    cols = list(rows[0])
    print("\n| " + " | ".join(cols) + " |\n|" + "---|" * len(cols))
    for r in rows:
        print("| " + " | ".join("-" if r[c] is None else str(r[c]) for c in cols) + " |")


if __name__ == "__main__":
    main()
