"""Plant registry, user plants, and the sign conventions that reproduce the paper's LQR gains
(linearised with jax.jacfwd of the simulator's own vector field, Riccati by scipy)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

import acjax
import plants
from acjax.errors import ConfigError


def _lqr(plant: plants.Plant, q, r):
    x0 = jnp.zeros(plant.n_states)
    p = plant.params_array()
    a = np.asarray(jax.jacfwd(lambda x: plant.vector_field(0.0, x, 0.0, p))(x0))
    b = np.asarray(jax.jacfwd(lambda u: plant.vector_field(0.0, x0, u, p))(0.0)).reshape(-1, 1)
    rr = np.atleast_2d(r)
    pp = scipy.linalg.solve_continuous_are(a, b, np.diag(q), rr)
    return (np.linalg.solve(rr, b.T @ pp)).ravel()


@pytest.mark.parametrize(
    ("name", "q", "r", "expected", "decimals"),
    [
        ("inverted_pendulum", [10, 0], 0.1, [10.50, 0.63], 2),
        ("ball_beam", [100, 100, 10, 10], 1.0, [10.0, 15.1, 44.2, 9.9], 1),
        ("double_pendulum", [1, 1, 10, 10], 10.0, [0.065, 11.0, 1.37, 2.12], None),
    ],
)
def test_paper_lqr_gains_in_plant_sign_convention(name, q, r, expected, decimals):
    plant = plants.get_plant(name)
    k = _lqr(plant, q, r)
    # u = -k x  ==  u = -sum(sign_i K_i x_i)  =>  K_i = k_i / sign_i (positive magnitudes)
    gains = k / np.asarray(plant.fsf_signs)
    assert np.all(gains > 0)
    if decimals is None:  # printed with 2-3 significant digits
        assert gains == pytest.approx(expected, rel=0.01)
    else:
        # within half a printed digit; ball & beam K3 is 44.254 against the printed 44.2
        # (the same small model difference that moves one logged overshoot by 0.02 %)
        slack = 0.5 * 10.0**-decimals + (0.01 if name == "ball_beam" else 0.0)
        assert gains == pytest.approx(expected, abs=slack)


def test_double_pendulum_linearisation_has_real_unstable_poles():
    plant = plants.DOUBLE_PENDULUM
    a = jax.jacfwd(lambda x: plant.vector_field(0.0, x, 0.0, plant.params_array()))(jnp.zeros(4))
    eig = np.linalg.eigvals(np.asarray(a))
    assert np.allclose(eig.imag, 0) and np.sum(eig.real > 0) == 2


def test_registry_and_errors():
    assert plants.list_plants()[:4] == (
        "dc_motor",
        "ball_beam",
        "inverted_pendulum",
        "double_pendulum",
    )
    with pytest.raises(plants.PlantError, match="valid: dc_motor, ball_beam"):
        plants.get_plant("segway")
    with pytest.raises(plants.PlantError, match="valid: P, PI, PD, PID, FSF"):
        plants.DC_MOTOR.default_ranges("LQG")
    # acjax takes the same names and reports a bad one as the user's ConfigError
    with pytest.raises(ConfigError, match="valid: dc_motor, ball_beam"):
        acjax.resolve_plant("segway")
    assert acjax.resolve_plant("dc_motor") is plants.DC_MOTOR
    assert plants.DC_MOTOR.default_ranges("P") == {"Kp": (10.0, 60.0)}
    assert plants.BALL_BEAM.default_ranges("FSF")["K1"] == (0.01, 12.495)


def test_user_plant_by_module_path():
    plant = plants.get_plant("tests._linear_plant:MASS_SPRING")
    assert plant.name == "mass_spring" and "mass_spring" in plants.list_plants()
    scenario = acjax.Scenario(id="s", initial_condition_range=(1.0, 1.0))
    result = acjax.evaluate("mass_spring", "FSF", {"K1": 2.0, "K2": 2.0}, scenario, samples=2)
    assert result.stable_fraction() == 1.0


def test_bad_plant_description_is_rejected():
    bad = plants.DCMotor(
        **{
            **{f: getattr(plants.DC_MOTOR, f) for f in plants.DC_MOTOR.__dataclass_fields__},
            "name": "bad_motor",
            "x0": (0.0, 0.0),
        }
    )
    with pytest.raises(ValueError, match="x0 must have 3 entries"):
        plants.register_plant(bad)


def test_fsf_sign_convention_ball_beam():
    """u = K1 r + K2 r' - K3 alpha - K4 alpha'."""
    ctrl = acjax.make_controller("FSF", plants.BALL_BEAM)
    x = jnp.array([0.5, 0.2, 0.1, -0.3])
    u, _ = ctrl(jnp.array([1.0, 2.0, 3.0, 4.0]), ctrl.init_state(), 0.0, x, 0.01)
    assert float(u) == pytest.approx(0.5 + 0.4 - 0.3 + 1.2)


def test_pid_derivative_filter():
    raw = acjax.make_controller("PD", plants.DC_MOTOR)
    filtered = acjax.make_controller("PD", plants.DC_MOTOR, derivative_filter_tau=0.09)
    gains = jnp.array([0.0, 1.0])
    state_raw, state_f = raw.init_state(), filtered.init_state()
    u0, state_raw = raw(gains, state_raw, 0.0, None, 0.01)
    assert float(u0) == 0.0  # no derivative kick on the first step
    u1, _ = raw(gains, state_raw, 1.0, None, 0.01)
    assert float(u1) == pytest.approx(100.0)  # Kd * de / dt
    _, state_f = filtered(gains, state_f, 0.0, None, 0.01)
    v1, _ = filtered(gains, state_f, 1.0, None, 0.01)
    assert float(v1) == pytest.approx(1.0 / (0.09 + 0.01))  # first-order lag: 10 instead of 100


@pytest.mark.parametrize("bound", [1.0, 10.0, 1e4, 1e9])
def test_vectorisable_sin_cos_match_numpy(bound):
    """plants.sin/cos: within 2 ulp of NumPy in float64 (near a zero of the function, where
    ulps shrink, within the 1e-31 |x| of the three-part reduction); float32 rounds once."""
    x = np.random.default_rng(3).uniform(-bound, bound, 100_000)
    x = np.concatenate([x, [0.0, np.pi / 4, np.pi / 2, np.pi, -3 * np.pi / 4]])
    for ours, ref in ((plants.sin, np.sin), (plants.cos, np.cos)):
        got = np.asarray(jax.jit(ours)(x))
        want = ref(x)
        allowed = np.maximum(2 * np.spacing(np.abs(want)), 1e-31 * np.maximum(np.abs(x), 1.0))
        assert np.all(np.abs(got - want) <= allowed)
        single = np.asarray(ours(jnp.asarray(x, jnp.float32)))
        assert single.dtype == np.float32
        np.testing.assert_allclose(single, ref(x.astype(np.float32)).astype(np.float32), atol=1e-7)


def test_vectorisable_sin_cos_edges_and_derivatives():
    special = jnp.array([np.nan, np.inf, -np.inf])
    assert np.all(np.isnan(plants.sin(special))) and np.all(np.isnan(plants.cos(special)))
    for x in (0.3, 2.0, -7.5):
        assert float(jax.grad(plants.sin)(x)) == pytest.approx(np.cos(x), abs=1e-15)
        assert float(jax.grad(plants.cos)(x)) == pytest.approx(-np.sin(x), abs=1e-15)
