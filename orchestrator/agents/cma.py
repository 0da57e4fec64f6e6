"""The builtin Actors' optimiser: CMA-ES (``cma``) in the unit cube of the parameter ranges,
each generation's candidates scored in one batched call."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import cma
import numpy as np

#: Candidates per generation of a loop task's search (ControlEval, acjax design), each
#: generation one batched evaluation (a ladder's Monte Carlo search sizes it to its
#: dimension: :func:`population_for`)
POPULATION = 16
#: Generations per iteration (so population * GENERATIONS evaluations an iteration) ...
GENERATIONS = 6
#: ... and of a ladder's Monte Carlo search, whose population is its dimension's: every
#: paper ladder reaches the verdicts of 6 with a sixth fewer evaluations
LADDER_GENERATIONS = 5
#: The initial step of an EXPLORE iteration, in unit-cube coordinates ...
EXPLORE_SIGMA = 0.3
#: ... and the smallest step an EXPLOIT iteration shrinks to
EXPLOIT_SIGMA_MIN = 0.02


def population_for(dimension: int) -> int:
    """CMA-ES's default population for a search of ``dimension`` parameters, ``cma``'s
    ``popsize`` default 4 + floor(3 ln n): 4 for one, 6 for two, 7 for three, 8 for four."""
    return 4 + int(3 * math.log(max(dimension, 1)))


def exploit_sigma(start: float, iteration: int, max_iterations: int) -> float:
    """An EXPLOIT iteration's step: ``start`` shrinking linearly with the iterations, never
    below ``EXPLOIT_SIGMA_MIN``."""
    progress = iteration / max(max_iterations, 1)
    return max(EXPLOIT_SIGMA_MIN, start * (1.0 - progress))


def strategy_sigma(strategy: str, exploit_start: float, iteration: int,
                   max_iterations: int) -> float:  # fmt: skip
    """The initial step the Critic's ``strategy`` asks for: EXPLORE_SIGMA, or on EXPLOIT
    :func:`exploit_sigma` from ``exploit_start``."""
    if strategy == "EXPLOIT":
        return exploit_sigma(exploit_start, iteration, max_iterations)
    return EXPLORE_SIGMA


def cma_refine(
    centre: np.ndarray,
    centre_score: float,
    sigma: float,
    scores_of: Callable[[np.ndarray], Sequence[float]],
    *,
    seed: Sequence[int],
    population: int = POPULATION,
    generations: int = GENERATIONS,
) -> tuple[np.ndarray | None, float, int]:
    """:func:`cma_search` from ``centre`` (whose score is ``centre_score``; inf when it was
    not judged): the best candidate found if it beats the centre (None: the centre stays),
    the better score, and the number of candidates scored."""
    found, found_score, evaluations = cma_search(centre, sigma, scores_of, seed=seed,
                                                 population=population,
                                                 generations=generations)  # fmt: skip
    if found is not None and found_score < centre_score:
        return found, found_score, evaluations
    return None, centre_score, evaluations


def proposal_in_ranges(values: Mapping[str, float], ranges: Mapping[str, tuple[float, float]]):
    """An Actor's proposal from ``values``: ten significant digits, each kept inside its
    range (which may be narrow after the Juror)."""
    return {n: min(max(float(f"{values[n]:.10g}"), lo), hi) for n, (lo, hi) in ranges.items()}


def cma_search(
    centre: np.ndarray,
    sigma: float,
    scores_of: Callable[[np.ndarray], Sequence[float]],
    *,
    seed: Sequence[int],
    generations: int = GENERATIONS,
    population: int = POPULATION,
) -> tuple[np.ndarray | None, float, int]:
    """CMA-ES in the unit cube from ``centre`` with step ``sigma``: each generation's
    candidates [population, n] scored in one call of ``scores_of`` (lower is better). Returns
    the best candidate seen, its score and the number of candidates scored. Seeded by
    ``seed`` through a private generator: cma's default reseeds and draws from NumPy's global
    one, which concurrent runs share."""
    rng = np.random.default_rng(list(seed))
    options = {
        "bounds": [0.0, 1.0],
        "popsize": population,
        "randn": lambda *shape: rng.standard_normal(shape),
        "seed": math.nan,  # the generator above is the seed
        "verbose": -9,
    }
    if len(centre) == 1:
        # cma caps each coordinate's step at a third of the bounds, which fails in one
        # dimension (its per-coordinate scaling is not set up there); the bounds still hold
        options["maxstd"] = 10.0
    es = cma.CMAEvolutionStrategy(np.clip(centre, 0.0, 1.0).tolist(), sigma, options)
    best, best_score, evaluations = None, math.inf, 0
    for _ in range(generations):
        asked = es.ask()
        units = np.clip(np.asarray(asked), 0.0, 1.0)
        scores = [float(v) for v in scores_of(units)]
        evaluations += len(units)
        # told as asked: cma recognises its own (mirrored) samples by their arrays, and one
        # rebuilt from a list in one dimension is not found ("orphaned injected solution")
        es.tell(asked, scores)
        i = int(np.argmin(scores))
        if scores[i] < best_score:
            best, best_score = units[i], scores[i]
    return best, best_score, evaluations
