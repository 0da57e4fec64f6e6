"""The certified MSE lower bound: the affinity check is exact (the DC motor and every ``tf:``
plant are affine, the pendulums and the ball and beam are not); on a small ``tf:`` problem
each sample's bound lies within the duality gap below an independent bounded-least-squares
solve (scipy's BVLS on the dense problem, from an Euler rollout written here); the Monte
Carlo itself reproduces the solver input's MSE; the bound is below every input tried and
below every design; and a ``tf:`` run ends ``infeasible`` with the bound as its proof where
the target is below it, and without a proof where it is not."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import lsq_linear

import acjax
import plants
from acjax import MonteCarloOptions, Scenario, evaluate
from acjax._limit import without_disturbance
from acjax._simulate import ScenarioArrays, batch_simulator
from acjax.cli import main
from acjax.limits import OpenLoopInput, is_affine, mse_lower_bound
from acjax.metrics import METRIC_NAMES


@pytest.fixture(scope="module", autouse=True)
def _x64():
    acjax.configure()


PLANT = plants.transfer_function([2.0], [1.0, 3.0, 2.0], u_max=0.6, horizon=3.0, dt=0.05)
SCENARIO = Scenario(id="I", initial_condition_range=(0.5, 1.0), randomness_level=0.02,
                    disturbance_level=0.3, param_uncertainty=0.2, horizon=3.0, dt=0.05,
                    solver="euler")  # fmt: skip
OPTIONS = MonteCarloOptions(samples=6, seed=4)


@pytest.mark.parametrize(("name", "affine"), [
    ("dc_motor", True), ("tf:[2]/[1,3,2]", True), ("tf:[1,2]/[1,3,2]@0.2", True),
    ("inverted_pendulum", False), ("double_pendulum", False), ("ball_beam", False),
])  # fmt: skip
def test_affinity_is_read_from_the_traced_step(name, affine):
    plant = plants.get_plant(name)
    assert is_affine(plant, "euler") is affine and is_affine(plant, "rk4") is affine


def _dense_problem(x0, params, noise, sigma, target, n_steps, dt):
    """e(u) = M u + c by an Euler rollout written here, of the plant's vector field read at
    the unit vectors (it is affine and time-invariant: f = A x + B u + f0)."""
    n = len(x0)

    def field(x, u):
        return np.asarray(PLANT.vector_field(0.0, np.asarray(x, float), u, params), float)

    f0 = field(np.zeros(n), 0.0)
    a = np.stack([field(np.eye(n)[i], 0.0) - f0 for i in range(n)], axis=1)
    b = field(np.zeros(n), 1.0) - f0

    def errors(u):
        x, out = np.array(x0, float), []
        for k in range(n_steps):
            out.append(target - (x[PLANT.output_index] + sigma * noise[k]))
            x = x + dt * (a @ x + b * u[k] + f0)
        return np.array(out)

    c = errors(np.zeros(n_steps))
    m = np.stack([errors(np.eye(n_steps)[j]) - c for j in range(n_steps)], axis=1)
    return m, c


def test_the_bound_is_within_its_gap_of_an_independent_solve_and_below_every_input():
    bound = mse_lower_bound(PLANT, SCENARIO, OPTIONS)
    dt, n_steps = SCENARIO.dt, int(round(SCENARIO.horizon / SCENARIO.dt))
    quiet = without_disturbance(SCENARIO)
    sim = batch_simulator(PLANT, OpenLoopInput(n_steps), solver="euler",
                          profile=OPTIONS.profile, n_steps=n_steps, n_samples=OPTIONS.samples)
    x0s, params, noise, _ = sim.draws(ScenarioArrays.from_scenario(quiet), OPTIONS.seed,
                                      np.float64)  # fmt: skip
    x0s, params = np.asarray(x0s).T, np.asarray(params).T
    noise = np.asarray(noise)[:, PLANT.output_index, :].T
    assert len({row.tobytes() for row in params}) == OPTIONS.samples  # uncertain, all differ
    rng = np.random.default_rng(0)
    for j in range(OPTIONS.samples):
        m, c = _dense_problem(x0s[j], params[j], noise[j], SCENARIO.randomness_level, 0.0,
                              n_steps, dt)  # fmt: skip
        best = lsq_linear(m, -c, bounds=(-PLANT.u_max, PLANT.u_max), method="bvls", tol=1e-14)
        optimum = float(np.mean((m @ best.x + c) ** 2))
        assert bound.bound[j] <= optimum <= bound.primal[j] + 1e-9
        assert bound.primal[j] - bound.bound[j] <= 1e-6 * max(optimum, 1e-3)
        for u in rng.uniform(-PLANT.u_max, PLANT.u_max, size=(20, n_steps)):
            assert np.mean((m @ u + c) ** 2) >= bound.bound[j]
    # the Monte Carlo itself gives the solver's inputs the MSE the bound starts from
    replay = evaluate(PLANT, OpenLoopInput(n_steps), bound.inputs, quiet, OPTIONS)
    assert np.allclose(np.diag(replay.per_sample["mse"]), bound.primal, rtol=1e-9, atol=0)
    # and no design does better than the bound, on any sample (disturbance included)
    for gains in ({"Kp": 1.0, "Ki": 0.5}, {"Kp": 30.0, "Ki": 20.0}):
        design = evaluate(PLANT, "PI", gains, SCENARIO, OPTIONS)
        assert np.all(design.per_sample["mse"][0] >= bound.bound)


def test_the_general_solver_takes_over_where_the_barrier_method_stops_short(monkeypatch):
    """Every sample the batched barrier method leaves with a gap above BARRIER_GAP is solved
    again by Clarabel: forced for all, the bound is the barrier's within both gaps."""
    import acjax._bound as bound_module

    barrier = mse_lower_bound(PLANT, SCENARIO, OPTIONS)
    solved = []
    clarabel = bound_module._solve
    monkeypatch.setattr(bound_module, "_solve", lambda *a: solved.append(1) or clarabel(*a))
    assert mse_lower_bound(PLANT, SCENARIO, OPTIONS).bound.tolist() == barrier.bound.tolist()
    assert not solved  # converged: the barrier's inputs stand
    monkeypatch.setattr(bound_module, "BARRIER_GAP", -1.0)
    general = mse_lower_bound(PLANT, SCENARIO, OPTIONS)
    assert len(solved) == OPTIONS.samples
    assert np.all(np.abs(general.bound - barrier.bound) <= 1e-6 * np.maximum(barrier.primal, 1e-3))
    assert np.all(barrier.primal - barrier.bound <= 1e-7 * np.maximum(barrier.primal, 1e-3))


def test_an_affine_plants_limit_is_the_programs_solution_and_no_design_searches_again(
        monkeypatch):  # fmt: skip
    """For a plant affine in state and input the limit is the bound's primal (the clairvoyant
    optimum, judged by the Monte Carlo itself), said so in its note; a design that beats it
    on a sample by round-off is taken sample for sample, with no search."""
    import asyncio

    import orchestrator.paper.references as references
    from orchestrator.paper.references import ScenarioReferences, SharedReferences

    refs = ScenarioReferences(SharedReferences(), OPTIONS, PLANT)
    monkeypatch.setattr(references, "best_input", lambda *a, **k: pytest.fail("searched"))
    design = evaluate(PLANT, "PI", {"Kp": 1.0, "Ki": 0.5}, SCENARIO, OPTIONS, record=True)
    _, limit = asyncio.run(refs.limit(SCENARIO, design))
    bound = asyncio.run(refs.bound(SCENARIO))
    assert limit.optimal and "clairvoyant optimum" in limit.to_json()["note"]
    assert np.allclose(limit.per_sample["mse"], bound.primal, rtol=1e-9, atol=0)
    assert np.all(limit.per_sample["mse"] >= bound.bound)
    assert np.all(limit.per_sample["mse"] <= design.per_sample["mse"][0])


def test_samples_of_the_same_draws_are_one_program_and_share_its_bound(monkeypatch):
    import acjax._bound as bound_module

    same = Scenario(id="I", initial_condition_range=(0.7, 0.7), horizon=3.0, dt=0.05,
                    solver="euler")  # fmt: skip
    solved = []
    barrier = bound_module._barrier
    monkeypatch.setattr(bound_module, "_barrier",
                        lambda out: lambda *a: solved.append(len(a[0])) or barrier(out)(*a))
    bound = mse_lower_bound(PLANT, same, OPTIONS)
    assert solved == [1]  # six samples, one program
    assert len(set(bound.bound.tolist())) == 1 and bound.solved


def test_a_limit_saved_before_optimal_was_recorded_loads_as_a_search(tmp_path):
    from orchestrator.paper.references import _load_limit

    per_sample = {name: np.ones(3) for name in METRIC_NAMES}
    np.savez(tmp_path / "old.npz", inputs=np.zeros((3, 4)), **per_sample)
    assert _load_limit(tmp_path / "old.npz").optimal is False


def test_the_affinity_check_refuses_what_it_cannot_read_as_linear():
    import jax
    import jax.numpy as jnp

    from acjax._bound import _affine_outputs

    def affine(f):
        x, u = jnp.zeros(2), jnp.zeros(())
        return _affine_outputs(jax.make_jaxpr(f)(x, u).jaxpr, [True, True]) is not None

    assert affine(lambda x, u: jnp.stack([2.0 * x[0] - x[1] / 3.0, x[0] + u]))
    assert affine(lambda x, u: jax.jit(lambda a: a * 4.0)(x) + u)
    assert not affine(lambda x, u: x * x + u)
    assert not affine(lambda x, u: jnp.sin(x) + u)
    assert not affine(lambda x, u: (3.7 * x).astype(jnp.int32).astype(x.dtype) + u)
    assert not affine(lambda x, u: jnp.where(x > 0, x, 0.0) + u)
    # a loop whose carry becomes x only later: refused, not read once
    assert not affine(lambda x, u: jax.lax.fori_loop(
        0, 2, lambda i, c: (c[0] * c[0] + c[1], c[1]), (jnp.zeros(2), x + u))[0])


def test_a_nonlinear_plant_gets_no_bound():
    with pytest.raises(acjax.ConfigError, match="not affine"):
        mse_lower_bound(plants.get_plant("inverted_pendulum"), SCENARIO, OPTIONS)


def _run(tmp_path, capsys, target: float) -> dict:
    code = main(["run", "--plant", "tf:[2]/[1,3,2]", "--u-max", "0.6", "--controllers", "P",
                 "--spec", f"mse<={target}, settling_time<=8", "--scenarios", "I",
                 "--samples", "8", "--max-iterations", "2", "--min-iterations", "1",
                 "--out", str(tmp_path / f"run-{target}"), "--quiet", "--json"])  # fmt: skip
    assert code in (0, 1)
    return json.loads(capsys.readouterr().out)


def test_a_target_below_the_bound_is_infeasible_and_one_above_it_is_not_proven(tmp_path, capsys):
    low = _run(tmp_path, capsys, 1e-4)
    (rung,) = low["scenarios"]
    assert rung["verdict"] == "infeasible"
    assert "certified lower bound" in rung["limit"]["proof"]
    assert rung["limit"]["bound"]["mse_lower_bound"] > 1e-4
    bound = rung["limit"]["bound"]["mse_lower_bound"]
    # a target just above the bound: nothing proven, whatever the search reaches
    high = _run(tmp_path, capsys, bound * 1.001)
    (rung,) = high["scenarios"]
    assert rung["verdict"] in ("met", "not met", "not converged")
    if rung["verdict"] != "met":
        limit = rung["limit"]
        assert "proof" not in limit
        # the bound is computed only where the best input found misses the target too
        found = limit["metrics"]["mse"]
        assert ("bound" in limit) == (found > bound * 1.001), (found, limit.get("bound"))
