"""ControlEval tasks read from their own files, as Specs, and the python-control judge with
ControlEval's defects fixed (delay in the stability test, whole numerators, unsettled
responses failed)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from acjax import ConfigError
from acjax._controleval import load_tasks
from acjax._linear import judge

TASK = {
    "id": 3, "num": [2.0], "den": [1.0, 1.0], "phase_margin_min": 60.0,
    "settling_time_min": 0.5, "settling_time_max": 3.0, "steadystate_error_max": 0.01,
    "gain_margin_min": 2.0, "overshoot_max": 5.0, "scenario": "x", "metadata": "",
}  # fmt: skip


def _files(tmp_path, **override):
    path = tmp_path / "first_order_stable_fast_data.json"
    path.write_text(json.dumps([TASK | override, TASK | {"id": 4}]))
    return tmp_path


def test_tasks_load_with_their_category_and_spec(tmp_path):
    tasks = load_tasks([_files(tmp_path)], ids=[3])
    (task,) = tasks
    assert task.category == "first_order_stable_fast" and task.file.endswith("_data.json")
    assert task.spec().describe() == (
        "max_pole_real <= -0.01, phase_margin >= 60, 0.5 <= settling_time <= 3, "
        "steady_state_error <= 0.01"
    )
    assert "overshoot <= 5" in task.spec(strict=True).describe()
    assert load_tasks([tmp_path], categories=["higher_order"]) == []
    with pytest.raises(ConfigError, match="no ControlEval file"):
        load_tasks([tmp_path / "missing"])
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "x_data.json").write_text(json.dumps([{**TASK, "den": "1"}]))
    with pytest.raises(ConfigError, match="task 3: field den"):
        load_tasks([bad])


def test_judge_passes_a_known_design_and_names_misses(tmp_path):
    (task,) = load_tasks([_files(tmp_path)], ids=[3])
    # pole-zero cancellation: C = kp (s + 1) / s gives L = 2 kp / s, a first-order loop with
    # settling time ln(50) / (2 kp), phase margin 90 deg and no steady-state error
    kp = math.log(50) / (2 * 1.5)
    verdict = judge(task, [kp, kp], [1.0, 0.0])
    assert verdict.success, verdict.misses
    assert verdict.metrics["settling_time"] == pytest.approx(1.5, abs=0.05)  # step_info's own grid
    assert verdict.metrics["phase_margin"] == pytest.approx(90.0, abs=1e-6)
    slow = judge(task, [kp / 10, kp / 10], [1.0, 0.0])  # settles in 15 s
    assert not slow.success and [m.metric for m in slow.misses] == ["settling_time"]
    proportional = judge(task, [1.0], [1.0])  # steady-state error 1/3
    assert "steady_state_error" in [m.metric for m in proportional.misses]


def test_judge_checks_stability_with_the_delay(tmp_path):
    # stable without the delay (L = 20 / (s + 1) has PM 90 deg), unstable with 0.5 s of it
    (task,) = load_tasks([_files(tmp_path, num=[20.0], tau=0.5)], ids=[3])
    verdict = judge(task, [1.0], [1.0])
    assert not verdict.success and verdict.metrics["max_pole_real"] > 0
    assert "max_pole_real" in [m.metric for m in verdict.misses]


def test_judge_keeps_the_whole_numerator(tmp_path):
    # G = (s + 10) / (s + 1)^2: ControlEval's num[0] would judge 1 / (s + 1)^2 instead
    (task,) = load_tasks([_files(tmp_path, num=[1.0, 10.0], den=[1.0, 2.0, 1.0])], ids=[3])
    verdict = judge(task, [1.0], [1.0])
    assert verdict.metrics["steady_state_error"] == pytest.approx(1 / 11, rel=1e-9)
    assert np.isfinite(verdict.metrics["settling_time"])


SHARED = __import__("pathlib").Path(__file__).resolve().parents[2] / "shared" / "controleval"


@pytest.mark.skipif(
    not SHARED.is_dir(), reason="the shared ControlEval subset is not beside the checkout"
)
def test_the_shared_subset_loads():
    tasks = load_tasks([SHARED])
    assert len(tasks) == 100
    by_category: dict[str, int] = {}
    for t in tasks:
        by_category[t.category] = by_category.get(t.category, 0) + 1
    assert len(by_category) == 10 and set(by_category.values()) == {10}
    assert any(t.tau > 0 for t in tasks) and any(len(t.num) > 1 for t in tasks)


def test_batched_metrics_agree_with_the_judge():
    """The JAX metrics of 40 random PI designs per task give the judge's verdicts (designs
    within a sample of a settling-window edge or 0.2 deg of the phase margin aside)."""
    from acjax._controleval import Task
    from acjax._linear import evaluate_designs

    tasks = [
        Task(file="f", category="c", id=0, num=[19.95], den=[1, 0.39], phase_margin_min=60,
             settling_time_min=0.1, settling_time_max=2.0, steadystate_error_max=0.01),
        Task(file="f", category="c", id=1, num=[1.264], den=[1, 12.731], tau=0.047,
             phase_margin_min=37.9, settling_time_min=0.215, settling_time_max=2.1,
             steadystate_error_max=0.01),
        Task(file="f", category="c", id=2, num=[2.0, 3.0], den=[1, 3, 2, 0.5],
             phase_margin_min=45, settling_time_min=1.0, settling_time_max=20.0,
             steadystate_error_max=0.05),
    ]  # fmt: skip
    rng = np.random.default_rng(5)
    compared = 0
    for task in tasks:
        kp, ki = 10 ** rng.uniform(-2, 1, 40), 10 ** rng.uniform(-2, 1.5, 40)
        num, den = np.stack([kp, ki], 1), np.tile([1.0, 0.0], (40, 1))
        batch = evaluate_designs(task, num, den)
        spec = task.spec()
        for i in range(40):
            verdict = judge(task, num[i], den[i])
            m = {k: float(v[i]) for k, v in batch.items()}
            ts, window = (
                verdict.metrics["settling_time"],
                (task.settling_time_min, task.settling_time_max),
            )
            edge = math.isfinite(ts) and min(abs(ts - w) for w in window) < 0.02 * window[1]
            if edge or abs(verdict.metrics["phase_margin"] - task.phase_margin_min) < 0.2:
                continue
            assert spec.met(m) == verdict.success, (task.id, i, m, verdict.metrics)
            compared += 1
    assert compared > 100


def test_an_empty_settling_window_is_a_clear_error(tmp_path):
    folder = tmp_path / "bad"
    folder.mkdir()
    (folder / "x_data.json").write_text(json.dumps([{**TASK, "settling_time_min": 5.0}]))
    with pytest.raises(ConfigError, match=r"task 3: .*settling-time window \[5.0, 3.0\]"):
        load_tasks([folder])
