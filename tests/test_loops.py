"""Loop margins, closed-loop poles and step responses in JAX, batched, against python-control
on random stable and unstable loops (plants of order 1 to 5, some with a Pade delay, under P,
PI, PID and lead controllers)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from acjax._loops import closed_loop_poles, loop_tf, margins, pid_tf, step_metrics


def _random_loops(n: int, seed: int = 7):
    rng = np.random.default_rng(seed)
    loops = []
    while len(loops) < n:
        order = int(rng.integers(1, 6))
        poles = -rng.choice([-1, 1], order, p=[0.2, 0.8]) * 10 ** rng.uniform(-1.5, 1.5, order)
        plant = control.tf([float(10 ** rng.uniform(-1, 2))], np.poly(poles).real)
        if rng.random() < 0.25:
            pnum, pden = control.pade(float(rng.uniform(0.05, 1.0)), 3)
            plant = plant * control.tf(pnum, pden)
        kind = rng.choice(["P", "PI", "PID", "lead"])
        kp = 10 ** rng.uniform(-2, 1)
        if kind == "P":
            ctrl = control.tf([kp], [1])
        elif kind == "PI":
            ctrl = control.tf([kp, kp * 10 ** rng.uniform(-2, 0)], [1, 0])
        elif kind == "PID":
            ki, kd, tf = kp * 10 ** rng.uniform(-2, 0), kp * 10 ** rng.uniform(-2, 0), 0.01
            ctrl = control.tf([kd + kp * tf, kp + ki * tf, ki], [tf, 1, 0])
        else:
            z = 10 ** rng.uniform(-1, 1)
            ctrl = control.tf([kp / z, kp], [1 / (10 * z), 1])
        loop = plant * ctrl
        _, _, wpc, wgc = control.margin(loop)
        inside = [w for w in (wpc, wgc) if np.isfinite(w) and w > 0]
        if all(1e-5 <= w <= 1e5 for w in inside):  # crossovers within the grid (documented)
            loops.append(loop)
    return loops


def _padded(loops):
    width = max(len(loop.den[0][0]) for loop in loops)

    def pad(p):
        p = np.asarray(p, float)
        return np.concatenate([np.zeros(width - p.size), p])

    return (
        np.stack([pad(loop.num[0][0]) for loop in loops]),
        np.stack([pad(loop.den[0][0]) for loop in loops]),
    )


def test_margins_match_python_control_on_random_loops():
    loops = _random_loops(240)
    num, den = _padded(loops)
    got = {k: np.asarray(v) for k, v in margins(num, den).items()}
    checked_pm = checked_gm = 0
    for i, loop in enumerate(loops):
        gm, pm, wpc, wgc = control.margin(loop)
        if np.isfinite(pm):
            assert abs(got["phase_margin"][i] - pm) < 1e-6, (i, loop, got["phase_margin"][i], pm)
            assert abs(got["gain_crossover"][i] / wgc - 1) < 1e-9
            checked_pm += 1
        else:
            assert np.isinf(got["phase_margin"][i]), i
        if np.isfinite(gm):
            assert abs(got["gain_margin"][i] / gm - 1) < 1e-9, (i, loop, got["gain_margin"][i], gm)
            assert np.isclose(got["phase_crossover"][i], wpc, rtol=1e-9, atol=0)
            checked_gm += 1
        else:
            assert np.isinf(got["gain_margin"][i]), i
    assert checked_pm > 150 and checked_gm > 50  # the comparison covered both kinds


def test_closed_loop_poles_match_python_control():
    loops = _random_loops(200, seed=3)
    unstable = 0
    for order in sorted({len(loop.den[0][0]) for loop in loops}):  # one call per loop order
        group = [loop for loop in loops if len(loop.den[0][0]) == order]
        num, den = _padded(group)
        got = np.asarray(closed_loop_poles(num, den))
        for i, loop in enumerate(group):
            want = control.poles(control.feedback(loop, 1))
            assert np.isclose(got[i].real.max(), want.real.max(), rtol=1e-6, atol=1e-8), i
            unstable += want.real.max() > 0
    assert 0 < unstable < len(loops)  # both stable and unstable loops


def test_step_metrics_match_step_info_on_stable_loops():
    loops = [
        loop for loop in _random_loops(300, seed=11)
        if control.poles(control.feedback(loop, 1)).real.max() < -0.05
    ]  # fmt: skip
    dt, n_steps = 0.01, 6000
    t = np.arange(n_steps) * dt
    checked = 0
    for order in sorted({len(loop.den[0][0]) for loop in loops}):
        group = [loop for loop in loops if len(loop.den[0][0]) == order]
        num, den = _padded(group)
        got = {k: np.asarray(v) for k, v in step_metrics(num, den, dt, n_steps=n_steps).items()}
        for i, loop in enumerate(group):
            closed = control.feedback(loop, 1)
            response = control.step_response(closed, T=t)
            assert np.max(np.abs(got["y"][i] - response.outputs)) < 1e-8 * max(
                1.0, np.max(np.abs(response.outputs))
            )
            final = float(np.real(control.dcgain(closed)))
            ess = abs(1 - final)
            # the same response's metrics (step_info takes the samples and the final value)
            info = control.step_info(np.squeeze(response.outputs), T=t, yfinal=final)
            if np.isfinite(info["SettlingTime"]) and info["SettlingTime"] < t[-1] - dt:
                assert abs(got["settling_time"][i] - info["SettlingTime"]) <= dt + 1e-9
                assert (
                    abs(got["overshoot"][i] - info["Overshoot"]) < 1e-6 + 1e-6 * info["Overshoot"]
                )
                checked += 1
            assert abs(got["steady_state_error"][i] - ess) < 1e-9
    assert checked > 50


def test_pid_loops_are_python_controls():
    plant = control.tf([19.95], [1, 0.39]) * control.tf(*control.pade(0.1, 5))
    kp, ki, kd = np.array([0.5, 2.0, 0.1]), np.array([1.0, 0.0, 3.0]), np.array([0.0, 0.2, 0.05])
    tf = 0.1 * np.maximum(kd, 1e-3) / kp
    num, den = loop_tf(plant.num[0][0], plant.den[0][0], *pid_tf(kp, ki, kd, tf))
    got = margins(num, den)
    for i in range(3):
        ctrl = control.tf([kd[i] + kp[i] * tf[i], kp[i] + ki[i] * tf[i], ki[i]], [tf[i], 1, 0])
        loop = ctrl * plant
        for w in (0.1, 3.0, 40.0):
            want = loop(1j * w)
            assert abs(np.polyval(num[i], 1j * w) / np.polyval(den[i], 1j * w) - want) < 1e-9 * abs(
                want
            )
        _, pm, _, _ = control.margin(loop)
        assert abs(float(got["phase_margin"][i]) - pm) < 0.1


def test_two_gain_crossovers_close_together_are_both_found():
    """A lightly damped resonance lifts |L| above 1 between 22.55 and 22.89 rad/s (less than
    1 % apart): that crossing's phase margin (-58.9 deg) is the smallest in magnitude, so it
    is the loop's, as python-control says."""
    plant = control.tf([2311.8347248513264], [1.0, 19.452199178921468, 523.243494598562,
                                              9861.9845778548, 0.0, 0.0])  # fmt: skip
    ctrl = control.tf([92.09630788182669, 30.83183660040147, 2.187662755599089],
                      [1.0, 16.773762445488316, 0.0])  # fmt: skip
    loop = ctrl * plant
    gm, pm, wpc, wgc = control.margin(loop)
    num, den = _padded([loop])
    got = {k: float(np.asarray(v)[0]) for k, v in margins(num, den).items()}
    assert pm < -50 and abs(got["phase_margin"] - pm) < 1e-6
    assert abs(got["gain_crossover"] - wgc) < 1e-6 * wgc
    assert abs(got["gain_margin"] - gm) < 1e-6 * gm


def test_the_blocked_step_response_is_the_step_a_sample_recursion():
    """:func:`held_step_response` (blocks of about sqrt(n) samples) against x_{k+1} = phi x_k +
    gamma stepped one sample at a time, for lengths that are and are not a block's multiple."""
    import jax

    from acjax._loops import held_step_response

    respond = jax.jit(held_step_response, static_argnums=3)
    rng = np.random.default_rng(5)
    for m in (1, 7):
        a = rng.normal(size=(6, m, m))
        phi = 0.97 * a / np.abs(np.linalg.eigvals(a)).max(axis=1)[:, None, None]  # stable
        gamma, d = rng.normal(size=(6, m)), rng.normal(size=6)
        for n in (1, 5, 63, 64, 65, 4000):
            x, want = np.zeros((6, m)), []
            for _ in range(n):
                want.append(x[:, 0] + d)
                x = np.einsum("pij,pj->pi", phi, x) + gamma
            got = np.asarray(respond(phi, gamma, d, n))
            assert got.shape == (6, n)
            np.testing.assert_allclose(got, np.stack(want, axis=1), rtol=1e-10, atol=1e-12)


def test_the_step_metrics_are_differentiable():
    """Reverse mode through the step response (its zero-order hold's matrix exponential
    squares in a loop of fixed length), against a central difference."""
    import jax

    num, den = np.array([[0.0, 2.0, 1.0]]), np.array([[1.0, 3.0, 0.0]])

    def total(k):
        return step_metrics(num * k, den, 0.01, n_steps=500)["y"].sum()

    grad = float(jax.grad(total)(1.0))
    step = 1e-6
    assert grad == pytest.approx(float(total(1.0 + step) - total(1.0 - step)) / (2 * step),
                                 rel=1e-6)  # fmt: skip
