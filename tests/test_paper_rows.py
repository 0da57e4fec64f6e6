"""The paper's logged Appendix C rows, single nominal sample, `paper` profile, forward Euler."""

from __future__ import annotations

import numpy as np
import pytest

import acjax

DC_ROWS = [
    # Kp, MSE, Ts, OS %, ZC, CZC, CE, Tr
    (50.0, 0.9203, 4.78, 18.25, 8, 8, 9060.51, 1.89),
    (30.0, 0.9173, 4.22, 17.71, 6, 6, 6560.55, 1.90),
    (60.0, 0.9225, 5.50, 18.29, 9, 9, 10439.22, 1.89),
    (12.75, 0.9103, 3.76, 10.98, 4, 4, 4363.64, 2.08),
    (20.0, 0.9144, 3.39, 15.68, 5, 5, 5382.83, 1.94),
    (11.25, 0.9115, 3.85, 9.19, 3, 3, 4108.04, 2.17),
]

BB_ROWS = [
    # K1..K4, MSE, Ts, OS %, ZC, CZC, CE, Tr
    ((5, 10, 50, 5), 0.0728, 4.34, 0.55, 3, 13, 215.44, 4.51),
    ((10, 5, 100, 5), 0.0989, 16.59, 54.34, 5, 14, 346.60, 2.27),
    ((7, 15, 75, 7), 0.0765, 4.72, 0.25, 2, 11, 191.14, 4.93),
    ((6, 12, 45, 6), 0.0687, 4.76, 0.00, 0, 9, 228.26, 5.05),
]
#: The one logged value we cannot reach at the printed precision: with Table 1's g = 9.81 the
#: row gives 54.323 % (the log says 54.34). Every other figure of the row matches; we keep
#: Table 1's parameters instead of tuning g to the log.
BB_OVERSHOOT_TOLERANCE = {(10, 5, 100, 5): 0.02}


def _check(m: dict[str, float], mse, ts, os_, zc, czc, ce, tr, os_tol=0.01):
    assert round(m["mse"], 4) == pytest.approx(mse, abs=1e-9)
    assert m["settling_time"] == pytest.approx(ts, abs=0.01 + 1e-9)
    assert m["overshoot"] == pytest.approx(os_, abs=os_tol + 5e-3)
    assert m["zero_crossings"] == zc
    assert m["control_zero_crossings"] == czc
    assert m["control_effort"] == pytest.approx(ce, abs=0.2)
    assert m["rise_time"] == pytest.approx(tr, abs=0.05)
    assert m["stable"] == 1.0


def test_dc_motor_p_rows():
    scenario = acjax.load_ladder("dc_motor")[0]
    result = acjax.evaluate(
        "dc_motor", "P", [{"Kp": row[0]} for row in DC_ROWS], scenario, samples=1
    )
    for i, (_, *expected) in enumerate(DC_ROWS):
        _check(result.means(i), *expected)


def test_ball_beam_fsf_rows():
    scenario = acjax.load_ladder("ball_beam")[0]
    gains = np.array([row[0] for row in BB_ROWS], dtype=float)
    result = acjax.evaluate("ball_beam", "FSF", gains, scenario, samples=1)
    for i, (k, *expected) in enumerate(BB_ROWS):
        _check(result.means(i), *expected, os_tol=BB_OVERSHOOT_TOLERANCE.get(k, 0.01))


def test_ball_beam_lost_ball_row_is_unstable_and_finite():
    """Log row #3 (K = 1, 20, 10, 1): the ball leaves the beam; MSE 1.2373, Ts inf."""
    scenario = acjax.load_ladder("ball_beam")[0]
    result = acjax.evaluate(
        "ball_beam", "FSF", {"K1": 1, "K2": 20, "K3": 10, "K4": 1}, scenario, samples=1
    )
    m = result.means()
    assert m["stable"] == 0.0
    assert m["settling_time"] == np.inf and m["rise_time"] == np.inf
    assert m["mse"] == pytest.approx(1.2373, abs=5e-4)
    assert m["steady_state_error"] == pytest.approx(1.98, abs=0.005)
    assert m["control_effort"] == pytest.approx(638.64, abs=0.2)
    assert m["control_zero_crossings"] == 2


@pytest.mark.parametrize(
    ("controller", "params", "expected"),
    [
        # Table 3 re-computed with theta0 = 2 pi / 3 (120 degrees), T = 5 s
        ("FSF", {"K1": 10.50, "K2": 0.63}, (0.2567, 0.60, 1.45)),
        ("FSF", {"K1": 4.40, "K2": 0.28}, (0.2570, 0.60, 4.31)),
        ("PID", {"Kp": 8.50, "Ki": 1.60, "Kd": 0.15}, (0.2736, 2.30, 23.81)),
        ("PID", {"Kp": 1.18, "Ki": 1.94, "Kd": 0.18}, (0.4630, 2.75, 64.52)),
    ],
)
def test_inverted_pendulum_table3_recomputed(controller, params, expected):
    scenario = acjax.load_ladder("inverted_pendulum")[0]
    m = acjax.evaluate("inverted_pendulum", controller, params, scenario, samples=1).means()
    mse, ts, os_ = expected
    assert m["mse"] == pytest.approx(mse, abs=5e-5)
    assert m["settling_time"] == pytest.approx(ts, abs=0.01)
    assert m["overshoot"] == pytest.approx(os_, abs=0.01)


def test_ball_beam_table2_final_design_nominal():
    """Table 2's metrics belong to K = [7.8, 7.5, 35, 6.8], the design that passed every
    scenario: nominal -> 0.0498 / 3.83 / 11.85 (paper 11.87)."""
    scenario = acjax.load_ladder("ball_beam")[0]
    m = acjax.evaluate(
        "ball_beam", "FSF", {"K1": 7.8, "K2": 7.5, "K3": 35.0, "K4": 6.8}, scenario, samples=1
    ).means()
    assert round(m["mse"], 4) == 0.0498
    assert m["settling_time"] == pytest.approx(3.83, abs=0.01)
    assert m["overshoot"] == pytest.approx(11.85, abs=0.01)
