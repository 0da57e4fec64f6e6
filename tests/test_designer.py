"""The offline designer: noise-robust zero crossings (hysteresis), the CMA-ES Actor finds a
known optimum, an unreachable spec ends in a `not met` verdict with evidence, and an
agent's claim of success is recorded as a claim."""

from __future__ import annotations

import asyncio

import jax.numpy as jnp
import numpy as np
import pytest

import acjax
import plants
from acjax import PaperProfile, Spec, Targets
from acjax._metrics import crossings, sign_changes
from orchestrator import Attempt, PromptContext, RunConfig, run_ladder
from orchestrator.agents.answers import CriticAnswer
from orchestrator.paper import Actor


def _count(x, h, chunks=1):
    """Crossings of ``x`` folded chunk by chunk, as the simulator folds them."""
    x = jnp.asarray(x, jnp.float64)
    total, side = 0, jnp.zeros((), jnp.int32)
    for k, part in zip(
        np.array_split(np.arange(len(x)), chunks), np.array_split(np.asarray(x), chunks),
        strict=True,
    ):  # fmt: skip
        n, side = crossings(jnp.asarray(part), jnp.asarray(k > 0), jnp.asarray(h), side)
        total += int(n)
    return total


def test_hysteresis_counts_only_crossings_of_the_band():
    # the sides beyond +-0.1: +, -, (inside), (inside), +, -, (inside), - : 3 crossings
    x = [0.5, -0.5, 0.05, -0.05, 0.5, -0.5, 0.09, -0.3]
    assert _count(x, 0.1) == 3
    assert _count(x, 0.1, chunks=3) == 3  # the side carries across chunks
    assert _count(x, 0.0) == 7  # no band: every sign change
    assert _count(x, 1.0) == 0


def test_hysteresis_ignores_noise_around_a_settled_signal():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 10, 1000)
    clean = np.exp(-t) * np.cos(2 * np.pi * 0.5 * t)  # a damped oscillation: known crossings
    expected = int(np.sum(np.sign(clean[1:]) != np.sign(clean[:-1])))
    sigma = 0.01
    noisy = clean + rng.normal(0, sigma, t.size)
    raw = int(np.sum(np.sign(noisy[1:]) != np.sign(noisy[:-1])))
    assert raw > 10 * expected  # noise alone crosses zero all the time
    counted = _count(noisy, 3 * sigma, chunks=10)
    # crossings of the decaying part that still exceed the band are counted, noise is not
    assert 1 <= counted <= expected


def test_no_band_is_the_papers_sign_change_count():
    x = jnp.asarray([1.0, -1.0, 0.0, 2.0, -3.0])
    valid = jnp.ones(5, bool)
    counted = jnp.arange(5) > 0
    n, last = sign_changes(x, counted, valid, jnp.zeros((), jnp.int32))
    assert int(n) == 4 and int(last) == -1  # 0 is a sign of its own, as in the paper's logs


def test_noise_band_in_the_simulator():
    ladder = {s.id: s for s in acjax.load_ladder("ball_beam")}
    gains = {"K1": 10.0, "K2": 15.1, "K3": 44.25, "K4": 9.9}
    raw = acjax.evaluate("ball_beam", "FSF", gains, ladder["II"], samples=20)
    robust = acjax.evaluate(
        "ball_beam", "FSF", gains, ladder["II"], samples=20,
        profile=acjax.PaperProfile().noise_robust(),
    )  # fmt: skip
    r, n = raw.means(), robust.means()
    assert r["zero_crossings"] > 100 and n["zero_crossings"] <= 5
    assert n["overshoot"] < r["overshoot"] and n["settling_time"] <= r["settling_time"]
    assert n["mse"] == r["mse"]
    # noise-free, the band is zero and every number is the paper profile's
    nominal = acjax.evaluate("ball_beam", "FSF", gains, ladder["I"], samples=2)
    same = acjax.evaluate(
        "ball_beam", "FSF", gains, ladder["I"], samples=2,
        profile=acjax.PaperProfile().noise_robust(),
    )  # fmt: skip
    assert nominal.means() == same.means()


def _ctx(ranges, spec, history=(), strategy="EXPLORE", iteration=1):
    return PromptContext(
        plant=plants.DC_MOTOR, controller="P" if len(ranges) == 1 else "PD",
        ranges=dict(ranges), spec=spec,
        iteration=iteration, max_iterations=10, history=list(history),
        feedback=CriticAnswer(strategy=strategy, result_analysis="x"),
    )  # fmt: skip


def test_cma_actor_finds_a_known_optimum():
    optimum = np.array([0.23, 0.71])
    ranges = {"Kp": (10.0, 60.0), "Kd": (0.01, 15.0)}

    def evaluator(candidates):
        out = []
        for c in candidates:
            u = np.array([(c[n] - lo) / (hi - lo) for n, (lo, hi) in ranges.items()])
            out.append(Attempt(0, dict(c), {"mse": 1.0}, 1.0, float(np.sum((u - optimum) ** 2))))
        return out

    actor, history = Actor(evaluator), []
    for it in range(1, 6):
        ctx = _ctx(ranges, Spec(), history, "EXPLOIT" if it > 1 else "EXPLORE", it)
        answer = actor.validate(actor.policy(ctx), ctx)
        history.append(evaluator([answer])[0])
    best = np.array([(answer[n] - lo) / (hi - lo) for n, (lo, hi) in ranges.items()])
    assert np.allclose(best, optimum, atol=5e-3)  # 0.5 % of each range


def test_cma_actor_finds_the_simulators_optimum():
    """The MSE-optimal P gain of the DC motor (scenario I), against a dense grid scan, in the
    few iterations the design loop gives it (each one from the best so far, exploiting)."""
    scenario = acjax.load_ladder("dc_motor")[0]
    spec = Spec.from_targets(Targets(mse=10.0, settling_time=100.0, overshoot=100.0))
    grid = np.linspace(10.0, 60.0, 201)
    scan = acjax.evaluate("dc_motor", "P", [{"Kp": k} for k in grid], scenario, samples=1)
    grid_best = grid[int(np.argmin(scan.per_sample["mse"][:, 0]))]

    def evaluator(candidates):
        result = acjax.evaluate("dc_motor", "P", list(candidates), scenario, samples=1)
        return [
            Attempt(0, result.params_dict(i), result.means(i), 1.0, result.means(i)["mse"])
            for i in range(result.population)
        ]

    history: list[Attempt] = []
    for iteration in range(1, 5):
        strategy = "EXPLOIT" if history else "EXPLORE"
        ctx = _ctx({"Kp": (10.0, 60.0)}, spec, history, strategy, iteration)
        answer = Actor(evaluator).policy(ctx)
        (attempt,) = evaluator([{"Kp": answer["Kp"]}])
        history.append(Attempt(iteration, attempt.params, attempt.metrics, 1.0, attempt.score))
    best = min(history, key=lambda a: a.score)
    assert best.params["Kp"] == pytest.approx(grid_best, abs=0.25)


def test_an_unreachable_spec_ends_with_a_verdict_and_evidence(tmp_path):
    config = RunConfig(
        plant="dc_motor", controllers=["P"], scenarios=["I"], out=str(tmp_path / "dc.mcap"),
        samples=10,
    )  # fmt: skip
    summary = asyncio.run(run_ladder(config))
    (s,) = summary.scenarios
    assert s.verdict == "not met" and not s.success and not summary.success
    assert summary.verdicts == {"P": {"I": "not met"}}
    assert s.misses and {m["metric"] for m in s.misses} <= {
        "mse",
        "settling_time",
        "overshoot",
    }
    ref = s.reference
    assert ref["design"] == "LQR" and set(ref["params"]) == {"K1", "K2", "K3"}
    assert s.iterations < 60  # not 10 reconsiderations of the same ranges
    # the run's time profile: every phase, summing to its wall time, the Monte Carlo and the
    # limit search among them, no LLM
    from orchestrator.timing import PHASES

    profile = summary.time_profile
    assert set(profile) == {*PHASES, "wall"} and profile["llm"] == 0.0
    assert sum(profile[name] for name in PHASES) == pytest.approx(profile["wall"], abs=0.02)
    assert profile["monte_carlo"] > 0 and profile["limit"] > 0 and profile["agents"] > 0
    assert profile["wall"] >= summary.wall_s - 0.05  # the run's setup included


def test_the_offline_designer_meets_the_ball_and_beam_ladder(tmp_path):
    config = RunConfig(plant="ball_beam", controllers=["FSF"], out=str(tmp_path / "bb.mcap"))
    summary = asyncio.run(run_ladder(config))
    assert summary.success and summary.verdicts == {
        "FSF": dict.fromkeys(("I", "II", "III"), "met")
    }
    for s in summary.scenarios:
        m = s.best_metrics
        assert s.verdict == "met" and s.success
        assert m["mse"] <= 0.2 and m["settling_time"] <= 6.0 and m["overshoot"] <= 5.0
    # one LQR reference: the report's LQR row is the workflow's, judged with the run's
    # noise-robust profile under the run's Monte Carlo (met scenarios carry it too)
    from orchestrator.studies.report import write_report

    first = summary.scenarios[0]
    reference = first.reference
    scenario = acjax.load_ladder("ball_beam")[0]
    profile = PaperProfile().noise_robust()
    again = acjax.evaluate(plants.get_plant("ball_beam"), "FSF", reference["params"], scenario,
                           samples=100, seed=0, profile=profile).means()  # fmt: skip
    assert reference["metrics"]["mse"] == pytest.approx(again["mse"], rel=1e-12)
    paths = write_report(tmp_path / "bb.mcap", tmp_path / "report")
    rows = paths["table_csv"].read_text().splitlines()
    lqr = next(r for r in rows if r.startswith("LQR,")).split(",")
    header = rows[0].split(",")
    assert float(lqr[header.index("MSE")]) == pytest.approx(reference["metrics"]["mse"])


def test_the_pendulums_limit_is_at_most_lqr_the_same_for_every_family_and_below_worse_designs(
    tmp_path,
):
    config = RunConfig(
        plant="inverted_pendulum", controllers=["P", "PD"], scenarios=["I", "III"],
        samples=20, max_iterations=5, min_iterations=5, max_reconsiderations=0,
        out=str(tmp_path / "ip.mcap"),
    )  # fmt: skip
    summary = asyncio.run(run_ladder(config))
    designs = summary.designs
    assert {d.controller for d in designs} == {"P", "PD"}
    for scenario in ("I", "III"):
        rows = [d for d in designs if d.id == scenario]
        assert len(rows) == 2 and all(d.verdict != "met" for d in rows)
        limits = [d.limit["metrics"]["mse"] for d in rows]
        assert limits[0] == limits[1]  # one limit per Monte Carlo, whatever the family
        lqr_mse = rows[0].reference["metrics"]["mse"]
        assert limits[0] <= lqr_mse
        for d in rows:
            if d.best_metrics["mse"] > lqr_mse:
                assert limits[0] < d.best_metrics["mse"]
