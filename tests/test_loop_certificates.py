"""Loop certificates against python-control: where a family is certified to give no gain margin
of at least the spec's, no stabilising design of it (drawn over six decades of every
parameter) has a python-control gain margin of 1 or more; the bound on phase crossovers is
never below python-control's count; the uncertified cases stay uncertified; a ControlEval
task whose every family is certified ends ``infeasible`` with no search."""

from __future__ import annotations

import asyncio
import json

import control
import jax.numpy as jnp
import numpy as np
import pytest

from acjax.limits import certify_gain_margin, certify_loop
from acjax.loops import LOOP_CONTROLLERS
from orchestrator.controleval.study import ControlEvalConfig, run_controleval, task_outcomes

#: first-order unstable plants of ControlEval (num, den): every family is certified
FIRST_ORDER = [([16.388], [1.0, -7.0776]), ([9.575], [1.0, -0.3292]), ([7.023], [1.0, -18.33])]
#: second-order plants with one unstable pole and a1 > 0: P, PI and PD are certified
ONE_UNSTABLE = [([4.182], [1.0, 4.821, -251.66]), ([17.26], [1.0, 8.758, -134.64])]
#: two unstable poles (a1 < 0): P and PI cannot stabilise it; PD, PID and LEADLAG can have
#: two crossovers, and nothing is proven
TWO_UNSTABLE = ([10.64], [1.0, -1.931, 3.237])


def designs(family, num, den, count: int, rng) -> list[tuple[np.ndarray, np.ndarray]]:
    """``count`` controllers of ``family`` drawn log-uniformly over its default ranges
    widened a hundredfold each way."""
    w = 10.0 / abs(np.roots(den)).max()
    gain = abs(np.polyval(num, 1j * w) / np.polyval(den, 1j * w))
    ranges = family.ranges(w, gain)
    lo = np.log10([ranges[p][0] / 100 for p in family.params])
    hi = np.log10([ranges[p][1] * 100 for p in family.params])
    if family.name == "LEADLAG":  # beta >= 1 by definition
        lo[1:] = 0.0
    values = 10.0 ** rng.uniform(lo, hi, size=(count, len(lo)))
    c_num, c_den = family.tf(jnp.asarray(values), jnp.asarray(num, float),
                             jnp.asarray(den, float))  # fmt: skip
    return list(zip(np.asarray(c_num), np.asarray(c_den), strict=True))


def loop(num, den, c_num, c_den):
    return control.tf(np.polymul(num, c_num), np.polymul(den, c_den))


def stabilises(num, den, c_num, c_den) -> bool:
    closed = np.polyadd(np.polymul(den, c_den), np.polymul(num, c_num))
    return bool(np.all(np.roots(np.trim_zeros(closed, "f")).real < -1e-6))


CERTIFIED = [(plant, name) for plant in FIRST_ORDER for name in LOOP_CONTROLLERS] + [
    (plant, name) for plant in ONE_UNSTABLE for name in ("P", "PI", "PD")
]


@pytest.mark.parametrize(("plant", "name"), CERTIFIED, ids=lambda p: str(p))
def test_a_certified_family_has_no_stabilising_design_with_a_gain_margin_of_one(plant, name):
    num, den = plant
    family = LOOP_CONTROLLERS[name]
    certificate = certify_gain_margin(num, den, family, 2.0)
    assert certificate is not None and certificate.kind == "gain_margin"
    assert "python-control's gain margin is below 1 < 2" in certificate.reason
    stable = 0
    for c_num, c_den in designs(family, num, den, 300, np.random.default_rng(7)):
        if not stabilises(num, den, c_num, c_den):
            continue
        stable += 1
        gm = control.stability_margins(loop(num, den, c_num, c_den))[0]
        assert gm < 1.0, (name, c_num, c_den, gm)
    assert stable >= 20  # the check above ran on real designs


@pytest.mark.parametrize("name", list(LOOP_CONTROLLERS))
@pytest.mark.parametrize("plant", [*FIRST_ORDER, *ONE_UNSTABLE, TWO_UNSTABLE,
                                   ([2.0, 3.0], [1.0, 6.0, 11.0, 6.0])], ids=str)  # fmt: skip
def test_the_crossover_bound_is_never_below_python_controls_count(plant, name):
    from acjax._certify import phase_crossover_bound

    num, den = plant
    family = LOOP_CONTROLLERS[name]
    bound = phase_crossover_bound(num, den, family)
    assert bound is not None
    for c_num, c_den in designs(family, num, den, 100, np.random.default_rng(3)):
        gm, *_ = control.stability_margins(loop(num, den, c_num, c_den), returnall=True)
        assert len(gm) <= bound, (name, c_num, c_den, gm)


def test_what_is_not_proven_stays_uncertified():
    num, den = TWO_UNSTABLE
    for name in ("PD", "PID", "LEADLAG"):  # up to two crossovers: an upper margin may exist
        assert certify_loop(num, den, LOOP_CONTROLLERS[name], gain_margin_min=5.0) is None
    for name in ("P", "PI"):  # a1 < 0 stays in the characteristic polynomial
        certificate = certify_loop(num, den, LOOP_CONTROLLERS[name], gain_margin_min=5.0)
        assert certificate is not None and certificate.kind == "not_stabilizable"
    pi = LOOP_CONTROLLERS["PI"]
    num, den = FIRST_ORDER[0]
    assert certify_gain_margin(num, den, pi, 1.0) is None  # a margin of 1 asks nothing
    assert certify_gain_margin(num, [1.0, 7.0776], pi, 5.0) is None  # open-loop stable
    assert certify_gain_margin([1.0, 2.0], [1.0, -3.0], pi, 5.0) is None  # biproper plant
    assert certify_loop(num, den, pi) is None  # no gain-margin bound: PI can stabilise it


def test_a_task_every_family_of_which_is_certified_ends_infeasible_without_a_search(tmp_path):
    row = {"id": 0, "num": [16.388], "den": [1.0, -7.0776], "gain_margin_min": 7.2,
           "phase_margin_min": 62.1, "settling_time_min": 0.0004, "settling_time_max": 0.172,
           "overshoot_max": 19.5, "steadystate_error_max": 1e-4, "scenario": "x",
           "metadata": ""}  # fmt: skip
    folder = tmp_path / "ControlEval"
    folder.mkdir()
    (folder / "first_order_unstable_data.json").write_text(json.dumps([row]))
    out = tmp_path / "strict"
    config = ControlEvalConfig(paths=[str(folder)], out=str(out), strict=True)
    (o,) = task_outcomes(asyncio.run(run_controleval(config, show_progress=False)))
    assert o.verdict == "infeasible" and not o.success and o.controller is None
    assert o.evaluations == 0 and set(o.certificates) == {"PI", "LEADLAG", "PID"}
    assert all(v == "infeasible" for v in o.families.values())
    summary = (out / "summary.md").read_text()
    assert "## Infeasible (proven)" in summary and "first_order_unstable#0" in summary
    assert "| first_order_unstable | 1 | 1 | 0.0% | 0.0% | 1 |" in summary
    # ControlAgent's rule has no gain-margin bound: the same task is searched and met
    config = ControlEvalConfig(paths=[str(folder)], out=str(tmp_path / "plain"))
    (o,) = task_outcomes(asyncio.run(run_controleval(config, show_progress=False)))
    assert o.success and o.verdict == "met" and not o.certificates


def test_exact_coefficients_are_kept_and_signs_are_exact():
    # a tiny damping term is the plant's own, not round-off: P makes this loop Hurwitz
    assert certify_loop([1.0], [1.0, 0.03, 1e8], LOOP_CONTROLLERS["P"]) is None
    assert certify_loop([1.0], [1.0, 0.03, 1e8], LOOP_CONTROLLERS["PI"]) is None
    # a coefficient whose terms differ by ten decades still has a sign that depends on the
    # parameters: Descartes allows two crossovers, and nothing is certified
    den = np.polymul([1.0, 1.03e-5], [1.0, -1.30e-5])
    assert certify_gain_margin([0.665], den, LOOP_CONTROLLERS["PID"], 2.0) is None
