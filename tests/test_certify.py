"""Stabilisability certificates: the ball and beam's output families (and the double
pendulum's, whose theta1 has a right-half-plane zero) are certified, the DC motor's and the
inverted pendulum's are not, and on random plants and gains a certificate never contradicts a
direct eigenvalue check of the linearised loop."""

from __future__ import annotations

import numpy as np
import pytest

import plants
from acjax._certify import (
    certify,
    certify_polynomial,
    certify_state_feedback,
    closed_loop_terms,
    output_transfer_function,
)
from acjax._lqr import linearize

OUTPUT_FAMILIES = ("P", "PI", "PD", "PID")


def closed_loop_matrix(a, b, out: int, kind: str, gains: dict, tau: float) -> np.ndarray | None:
    """The linearised loop's state matrix, built directly (not from the polynomial): plant
    state, the integral of the error (I), the derivative filter's state (D, tau > 0)."""
    n = a.shape[0]
    b = b.reshape(-1)
    c = np.eye(n)[out]
    kp, ki, kd = (gains.get(k, 0.0) for k in ("Kp", "Ki", "Kd"))
    has_i, has_d = "I" in kind, "D" in kind
    filt = has_d and tau > 0
    m = n + has_i + filt
    # u = ux . x + uz z + uw w, with e = -c x
    ux, uz, uw = -kp * c, (ki if has_i else 0.0), 0.0
    if has_d and filt:  # Kd s / (tau s + 1) e = (Kd / tau) (e - w), w' = (e - w) / tau
        ux = ux - kd / tau * c
        uw = -kd / tau
    elif has_d:  # a pure derivative: e' = -c (A x + B u)
        denom = 1.0 + kd * (c @ b)
        if abs(denom) < 1e-6:
            return None
        ux, uz = (ux - kd * (c @ a)) / denom, uz / denom
    u_row = np.concatenate([ux, [uz] if has_i else [], [uw] if filt else []])
    acl = np.zeros((m, m))
    acl[:n, :n] = a
    acl[:n] += np.outer(b, u_row)
    if has_i:
        acl[n, :n] = -c
    if filt:
        acl[-1, :n] = -c / tau
        acl[-1, -1] = -1.0 / tau
    return acl


def _gains(rng, kind: str) -> dict:
    names = {"P": ["Kp"], "PI": ["Kp", "Ki"], "PD": ["Kp", "Kd"], "PID": ["Kp", "Ki", "Kd"]}
    return {k: rng.choice([-1, 1]) * 10 ** rng.uniform(-3, 3) for k in names[kind]}


@pytest.mark.parametrize("kind", OUTPUT_FAMILIES)
def test_ball_and_beam_output_families_are_certified(kind):
    cert = certify(plants.get_plant("ball_beam"), kind)
    assert cert is not None and cert.kind == "not_stabilizable"
    assert "zero" in cert.reason and "for every gain" in cert.reason
    assert certify(plants.get_plant("ball_beam"), "FSF") is None


@pytest.mark.parametrize("name", ["dc_motor", "inverted_pendulum"])
def test_dc_motor_and_inverted_pendulum_are_not_certified(name):
    plant = plants.get_plant(name)
    assert all(certify(plant, kind) is None for kind in (*OUTPUT_FAMILIES, "FSF"))


def test_double_pendulum_theta1_has_a_right_half_plane_zero_no_gain_overcomes():
    plant = plants.get_plant("double_pendulum")
    a, b = linearize(plant)
    num, _ = output_transfer_function(a, b, plant.output_index)
    assert num[0] * num[-1] < 0  # c s^2 + d with c d < 0: a real zero in the right half-plane
    rng = np.random.default_rng(1)
    for kind in OUTPUT_FAMILIES:
        assert certify(plant, kind) is not None
        for _ in range(300):
            acl = closed_loop_matrix(a, b, plant.output_index, kind, _gains(rng, kind), 0.0)
            assert acl is None or np.max(np.linalg.eigvals(acl).real) > -1e-9


def test_the_transfer_function_matches_python_control():
    import control

    rng = np.random.default_rng(2)
    for _ in range(20):
        n = int(rng.integers(2, 6))
        a, b = rng.normal(size=(n, n)), rng.normal(size=(n, 1))
        num, den = output_transfer_function(a, b, 0)
        tf = control.ss2tf(control.ss(a, b, np.eye(n)[[0]], 0))
        ref_num, ref_den = np.trim_zeros(tf.num[0][0], "f"), tf.den[0][0]
        assert np.allclose(den, ref_den, atol=1e-8)
        assert np.allclose(np.pad(num, (len(ref_num) - len(num), 0)), ref_num, atol=1e-7)


def _random_plant(rng, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A companion-form plant (an input to a chain), some coefficients zero (integrators,
    no damping), the output a state picked at random, sometimes a random similar form."""
    coeffs = rng.normal(size=n) * (rng.random(n) < 0.5)
    a = np.zeros((n, n))
    a[:-1, 1:] = np.eye(n - 1)
    a[-1] = -coeffs[::-1]
    b = np.zeros((n, 1))
    b[-1] = 1.0
    return a, b


def test_on_random_plants_a_certificate_never_contradicts_the_eigenvalues():
    rng = np.random.default_rng(0)
    certified = inconclusive = 0
    for _ in range(150):
        n = int(rng.integers(1, 6))
        a, b = _random_plant(rng, n)
        out = int(rng.integers(0, n))
        num, den = output_transfer_function(a, b, out)
        for kind in OUTPUT_FAMILIES:
            tau = float(rng.choice([0.0, 0.05]))
            cert = certify_polynomial(closed_loop_terms(num, den, kind, tau), "loop")
            if cert is None:
                inconclusive += 1
                continue
            certified += 1
            for _ in range(40):
                acl = closed_loop_matrix(a, b, out, kind, _gains(rng, kind), tau)
                if acl is not None:
                    assert np.max(np.linalg.eigvals(acl).real) > -1e-9, (a, out, kind, tau)
    assert certified > 100 and inconclusive > 100  # both sides of the test were exercised


def test_the_polynomial_is_the_loops_characteristic_polynomial():
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(1, 5))
        a, b = rng.normal(size=(n, n)), rng.normal(size=(n, 1))
        out = int(rng.integers(0, n))
        num, den = output_transfer_function(a, b, out)
        for kind in OUTPUT_FAMILIES:
            tau = 0.05 if "D" in kind else 0.0
            g = _gains(rng, kind)
            terms = closed_loop_terms(num, den, kind, tau)
            poly = terms[""] + sum(g[k] * terms[k] for k in g)
            acl = closed_loop_matrix(a, b, out, kind, g, tau)
            expected = np.real(np.poly(acl))
            top = np.flatnonzero(poly)[0]
            assert np.allclose(poly[top:] / poly[top], expected, rtol=1e-6, atol=1e-6)


def test_state_feedback_certificate_is_the_pbh_test():
    a = np.diag([1.0, -2.0])
    assert certify_state_feedback(a, np.array([[0.0], [1.0]])) is not None  # s = 1 unreachable
    assert certify_state_feedback(a, np.array([[1.0], [0.0]])) is None  # s = -2 is stable
    assert certify_state_feedback(a, np.array([[1.0], [1.0]])) is None
