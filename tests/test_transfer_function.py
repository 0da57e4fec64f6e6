"""Transfer-function plants: the realisation and the Pade delay against python-control, and
the closed loop simulated by the batched simulator against `control.initial_response`."""

from __future__ import annotations

import control
import numpy as np
import pytest

import acjax
from acjax.errors import ConfigError
from plants import (
    get_plant,
    parse_transfer_function,
    parse_transfer_function_text,
    transfer_function,
)
from plants._transfer_function import balanced_form, observable_form, pade


@pytest.mark.parametrize(
    ("num", "den"),
    [
        ([19.95], [1, 0.39]),
        ([2.0, 1.0], [1, 3, -2]),
        ([1.0], [1, 2, 3, 4, 5]),
        ([0.5, 0, 1], [1, 1, 4, 0.5]),
    ],
)
def test_realisation_is_the_transfer_function(num, den):
    A, b = observable_form(num, den)
    n = A.shape[0]
    c = np.zeros((1, n))
    c[0, 0] = 1.0
    tf = control.ss2tf(control.ss(A, b[:, None], c, 0))
    got = np.polydiv(np.asarray(tf.num[0][0]), 1.0)[0]
    assert np.allclose(np.polyval(got, 1.7j) / np.polyval(tf.den[0][0], 1.7j),
                       np.polyval(num, 1.7j) / np.polyval(den, 1.7j))  # fmt: skip


def test_balanced_form_is_the_same_transfer_function():
    num, den = (
        np.polymul([4.0], control.pade(0.2, 5)[0]),
        np.polymul([1, 2, 1], control.pade(0.2, 5)[1]),
    )
    alpha, beta, couplings = balanced_form(num, den)
    A = np.diag(couplings, 1)
    A[:, 0] = -alpha
    n = alpha.size
    got = control.ss2tf(control.ss(A, beta[:, None], np.eye(1, n), 0))
    for s in (0.3j, 2.0j, 11.0j):
        want = np.polyval(num, s) / np.polyval(den, s)
        assert abs(got(s) - want) < 1e-9 * max(1.0, abs(want))
    assert max(abs(couplings)) / min(abs(couplings)) < max(abs(alpha)) / min(abs(alpha))


def test_pade_matches_python_control():
    for tau, order in ((0.1, 5), (1.3, 3)):
        num, den = pade(tau, order)
        cnum, cden = control.pade(tau, order)
        assert np.allclose(num, cnum) and np.allclose(den, cden)


@pytest.mark.parametrize("spec", ["tf:[19.95]/[1,0.39]", "tf:[2,1]/[1,3,-2]", "tf:[4]/[1,2,1]@0.2"])
def test_closed_loop_matches_python_control(spec):
    plant = get_plant(spec)
    kp = 3.0
    n = plant.n_states
    alpha, beta = (np.asarray(v) for v in plant.coefficients(plant.params_array()))
    A = np.diag(plant.couplings, 1)
    A[:, 0] = -alpha
    b = beta[:, None]
    c = np.eye(1, n)
    # the simulator holds the command over each step: a sampled-data loop, so the reference
    # is the plant discretised with a zero-order hold, under discrete feedback
    sampled = control.c2d(control.ss(A, b, c, 0), 0.01, "zoh")
    closed = control.feedback(sampled, kp)
    scenario = acjax.Scenario(
        id="t", initial_condition_range=(1.0, 1.0), horizon=2.0, dt=0.01, solver="tsit5"
    )
    result = acjax.evaluate(plant, "P", {"Kp": kp}, scenario, samples=1, record=True)
    t = np.arange(200) * 0.01
    x0 = np.eye(n)[0] + np.asarray(plant.rest or np.zeros(n))  # at rest with output 1
    u = np.linalg.lstsq(b, -A @ x0, rcond=None)[0]  # the constant input that holds it there
    assert np.allclose(A @ x0 + b @ u, 0.0, atol=1e-9)
    reference = control.initial_response(closed, T=t, X0=x0).outputs
    assert np.max(np.abs(result.y[0, 0] - reference)) < 1e-8


@pytest.mark.parametrize("spec", ["tf:[4]/[1,2,1]@0.2", "tf:[1.287]/[1,1.657]@0.251"])
def test_a_plant_starts_at_rest_at_its_initial_output(spec):
    """Released from rest at output 1 (u = 0 from t = 0), the output is 1 - s(t) / G(0), s
    the unit step response: python-control's, of its own realisation of the same delay."""
    num, den, tau = parse_transfer_function_text(spec)
    scenario = acjax.Scenario(
        id="t", initial_condition_range=(1.0, 1.0), horizon=4.0, dt=0.01, solver="tsit5"
    )
    result = acjax.evaluate(get_plant(spec), "P", {"Kp": 0.0}, scenario, samples=1, record=True)
    delayed = control.tf(num, den) * control.tf(*control.pade(tau, 5))
    t = np.arange(400) * 0.01
    step = control.step_response(delayed, T=t).outputs
    want = 1.0 - np.squeeze(step) / control.dcgain(delayed)
    assert np.max(np.abs(result.y[0, 0] - want)) < 1e-6
    assert result.y[0, 0].min() > 0 and result.y[0, 0].max() < 1.01  # no free overshoot


def test_bad_transfer_functions_are_clear_errors():
    with pytest.raises(ConfigError, match="tf:\\[b0,b1,...\\]"):
        acjax.resolve_plant("tf:19.95/1,0.39")
    with pytest.raises(ConfigError, match="strictly proper"):
        acjax.resolve_plant("tf:[1,2]/[1,3]")
    with pytest.raises(ValueError, match="tau"):
        transfer_function([1.0], [1.0, 1.0], tau=-1)
    assert parse_transfer_function("tf:[1]/[1,1]@0.5").n_states == 6  # 1 + Pade order 5


def test_uncertainty_perturbs_the_physical_parameters():
    """A sample of +-20 % uncertainty is the plant with its gain, time constants, natural
    frequencies, dampings and delay perturbed: its response is python-control's of that
    perturbed transfer function (the delay by the same Pade approximation)."""
    plant = transfer_function([4.0], [1.0, 3.0, 6.0, 4.0], tau=0.1)  # (s + 1)(s^2 + 2 s + 4)
    assert plant.param_names == ("K", "T1", "wn1", "zeta1", "tau")
    assert plant.uncertain_params == plant.param_names
    np.testing.assert_allclose(plant.nominal_params, [1.0, 1.0, 2.0, 0.5, 0.1], atol=1e-12)
    scenario = acjax.Scenario(id="u", initial_condition_range=(0.0, 0.0), reference=1.0,
                              param_uncertainty=0.2, horizon=4.0, dt=0.01, solver="rk4")
    run = acjax.evaluate(plant, "P", {"Kp": 0.5}, scenario, samples=4, record=True)
    sim = acjax.batch_simulator(plant, acjax.make_controller("P", plant), solver="rk4",
                                profile="paper", n_steps=400, n_samples=4)
    _, params, _, _ = sim.draws(acjax.ScenarioArrays.from_scenario(scenario), 0, np.float64)
    params = np.asarray(params).T  # [N, p]
    assert np.all(np.abs(params / np.asarray(plant.nominal_params) - 1) <= 0.2 + 1e-12)
    for j in range(4):
        k, t1, wn, zeta, tau = params[j]
        g = control.tf([k], np.polymul([t1, 1.0], [1 / wn**2, 2 * zeta / wn, 1.0]))
        g = g * control.tf(*control.pade(tau, 5))
        loop = control.feedback(0.5 * control.c2d(g, 0.01, "zoh"), 1)
        want = control.step_response(loop, T=np.arange(400) * 0.01).outputs
        np.testing.assert_allclose(run.y[0, j], np.squeeze(want), atol=1e-6)
