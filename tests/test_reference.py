"""The benchmark's NumPy baseline computes the same physics as the JAX plants."""

from __future__ import annotations

import numpy as np
import pytest

import acjax
import plants
from acjax._bench import BENCH_GAINS
from acjax._reference import VECTOR_FIELDS, numpy_euler_monte_carlo


@pytest.mark.parametrize("name", list(VECTOR_FIELDS))
def test_numpy_vector_fields_equal_jax(name):
    plant = plants.get_plant(name)
    rng = np.random.default_rng(1)
    p = np.asarray(plant.nominal_params)
    for _ in range(5):
        x = rng.uniform(-1, 1, plant.n_states)
        u = rng.uniform(-1, 1)
        ours = np.asarray(plant.vector_field(0.0, x, u, p))
        np.testing.assert_allclose(VECTOR_FIELDS[name](x, u, p), ours, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", list(VECTOR_FIELDS))
def test_numpy_loop_gives_the_same_nominal_metrics(name):
    plant = plants.get_plant(name)
    scenario = acjax.load_ladder(name)[0]
    gains = np.asarray(BENCH_GAINS[name], float)
    ref = numpy_euler_monte_carlo(plant, gains, scenario, 1)
    ours = acjax.evaluate(plant, "FSF", gains, scenario, samples=1).means()
    assert ours["mse"] == pytest.approx(ref["mse"][0], rel=1e-9)
    assert ours["settling_time"] == pytest.approx(ref["settling_time"][0])
    assert ours["overshoot"] == pytest.approx(ref["overshoot"][0], rel=1e-9, abs=1e-12)
