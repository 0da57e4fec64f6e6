"""Prompts rendered from a known state equal the stored golden texts (edit deliberately:
regenerate with ACJAX_UPDATE_GOLDEN=1), and the agents' analyses equal the paper's numbers."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import plants
from acjax import Spec, Targets
from orchestrator.agents.analysis import (
    Attempt,
    exploration_statistics,
    improvement_analysis,
    parameter_convergence,
)
from orchestrator.agents.answers import CriticAnswer
from orchestrator.paper import Actor, Critic, Juror, PromptContext, Scenarist, Selector, Terminator

GOLDEN = Path(__file__).parent / "golden"

# the first three DC motor iterations of the paper's log (Appendix C, Case I)
ROWS = [
    (50.0, 0.920269, 4.78, 18.2480, 8, 8, 9060.5072),
    (30.0, 0.917260, 4.22, 17.7074, 6, 6, 6560.5487),
    (60.0, 0.922464, 5.50, 18.2861, 9, 9, 10439.2154),
]


def _attempt(i, row) -> Attempt:
    kp, mse, ts, os_, zc, czc, ce = row
    metrics = {
        "mse": mse,
        "rmse": mse**0.5,
        "settling_time": ts,
        "overshoot": os_,
        "rise_time": 1.89,
        "zero_crossings": zc,
        "control_zero_crossings": czc,
        "control_effort": ce,
        "steady_state_error": 0.0,
        "stable": 1.0,
    }
    return Attempt(i, {"Kp": kp}, metrics, 1.0, mse / 0.9, strategy="EXPLORE")


def _context() -> PromptContext:
    history = [_attempt(i + 1, r) for i, r in enumerate(ROWS)]
    return PromptContext(
        plant=plants.DC_MOTOR,
        controller="P",
        ranges={"Kp": (10.0, 60.0)},
        spec=Spec.from_targets(Targets(mse=0.9, settling_time=3.0, overshoot=10.0)),
        iteration=3,
        max_iterations=30,
        min_iterations=6,
        samples=100,
        history=history,
        current=history[-1],
        feedback=CriticAnswer(
            strategy="EXPLORE",
            result_analysis="Early exploration is needed.",
            suggested_improvements=["Test Kp=60.00"],
        ),
        available_controllers={
            "P": {"Kp": (10.0, 60.0)},
            "PI": {"Kp": (10.0, 60.0), "Ki": (0.01, 15.0)},
        },
    )


def _render(messages) -> str:
    return "\n\n".join(f"### {m['role']}\n{m['content']}" for m in messages) + "\n"


@pytest.mark.parametrize(
    "role", ["actor", "critic", "terminator", "juror", "selector", "scenarist"]
)
def test_prompt_equals_golden(role):
    agent = {
        "actor": Actor(lambda candidates: []),
        "critic": Critic(),
        "terminator": Terminator(),
        "juror": Juror(),
        "selector": Selector(),
        "scenarist": Scenarist(),
    }[role]
    assert agent.role == role
    text = _render(agent.messages(_context()))
    path = GOLDEN / f"{role}.txt"
    if os.environ.get("ACJAX_UPDATE_GOLDEN"):
        path.write_text(text)  # the update mode writes; it never also passes the comparison
        pytest.skip(f"golden text {path.name} rewritten; review the diff and rerun")
    assert text == path.read_text(), f"prompt {role} changed; regenerate deliberately"


def test_improvement_and_convergence_reproduce_the_papers_log():
    history = [_attempt(i + 1, r) for i, r in enumerate(ROWS)]
    imp = improvement_analysis(history)
    assert imp == {
        "mse_change": -0.2385,
        "settling_time_change": -15.0628,
        "overshoot_change": -0.2088,
        "iterations_analyzed": 3,
    }
    conv = parameter_convergence(history)
    assert conv["parameter_changes"] == {"Kp": 70.0} and conv["converged"] is False
    late = [
        _attempt(i, (kp, 0.91, 3.7, 10.0, 4, 4, 4300.0))
        for i, kp in enumerate([13.0, 12.5, 13.0, 12.5, 12.25])
    ]
    conv = parameter_convergence(late)
    assert conv["max_change_percent"] == pytest.approx(3.4231) and conv["converged"] is True


def test_juror_statistics():
    history = [_attempt(i + 1, r) for i, r in enumerate(ROWS)]
    stats = exploration_statistics(history, {"Kp": (10.0, 60.0)})
    kp = stats["parameters"]["Kp"]
    assert (kp["min"], kp["max"], kp["mean"]) == (30.0, 60.0, pytest.approx(46.666667))
    assert kp["coverage"] == 0.6 and kp["best_at_boundary"] is None and stats["stable_rate"] == 1.0


def _tf_context() -> PromptContext:
    """A user's transfer-function plant under a spec with a margin bound, its PI ranges
    derived from the plant."""
    from acjax.problem import search_ranges

    plant = plants.get_plant("tf:[1]/[1,1]")
    ranges = search_ranges(plant, "PI", horizon=6.0)
    spec = Spec.parse("settling_time<=2, overshoot<=10, phase_margin>=45")
    current = Attempt(1, {"Kp": 2.0, "Ki": 3.0}, {**_attempt(1, ROWS[0]).metrics,
                      "phase_margin": 71.2, "gain_margin": None}, 1.0, 1.2)  # fmt: skip
    return PromptContext(plant=plant, controller="PI", ranges=ranges, spec=spec, iteration=1,
                         max_iterations=20, min_iterations=5, samples=20, history=[current],
                         current=current)  # fmt: skip


@pytest.mark.parametrize("role", ["actor", "critic", "terminator"])
def test_a_transfer_function_plants_prompt_equals_golden(role):
    agent = {"actor": Actor(lambda candidates: []), "critic": Critic(),
             "terminator": Terminator()}[role]  # fmt: skip
    text = _render(agent.messages(_tf_context()))
    if role != "critic":  # the plant by its transfer function (the Critic sees no plant)
        assert "G(s) = [1.0]/[1.0, 1.0]" in text
    if role != "actor":  # the spec's margin bound beside the paper's metrics
        assert "phase_margin: 71.2000 (Target: phase_margin >= 45)" in text
    path = GOLDEN / f"{role}_tf.txt"
    if os.environ.get("ACJAX_UPDATE_GOLDEN"):
        path.write_text(text)
        pytest.skip(f"golden text {path.name} rewritten; review the diff and rerun")
    assert text == path.read_text(), f"prompt {role} changed; regenerate deliberately"
