"""The problem engineers pose: a set-point step from rest. On transfer-function plants the
Monte Carlo's nominal settling time and overshoot are python-control's ``step_info`` of the
same sampled loop (the plant held over each step, the controller's exact C(z)); the paper's
regulation problem is unchanged; state feedback tracks the set-point through the plant's
rest point; a set-point scenario must start at rest."""

from __future__ import annotations

import control
import numpy as np
import pytest

import acjax
from acjax.export import pid_discrete_tf
from plants import transfer_function

DT = 0.01


def _random_loop(rng):
    """A stable plant of order 1 to 3 and a PI design whose sampled loop settles (PI: a
    PID's law starts without the derivative kick that C(z) from rest gives at the step, so
    its response is not C(z)'s step response at the first steps)."""
    while True:
        order = int(rng.integers(1, 4))
        poles = -rng.uniform(0.5, 4.0, order)
        den = np.real(np.poly(poles))
        num = [float(rng.uniform(0.5, 3.0) * np.prod(-poles))]  # static gain 0.5..3
        family = "PI"
        kp = rng.uniform(0.3, 2.0)
        params = {"Kp": kp, "Ki": kp * rng.uniform(0.3, 1.5) * min(-poles)}
        plant = control.c2d(control.tf(num, den), DT, "zoh")
        law = control.tf(*pid_discrete_tf(family, params, DT), DT)
        loop = control.feedback(law * plant, 1)
        if np.max(np.abs(control.poles(loop))) >= 0.999:
            continue
        info = control.step_info(loop, T=np.arange(0, 30.0, DT), SettlingTimeThreshold=0.02)
        if np.isfinite(info["SettlingTime"]) and info["SettlingTime"] < 15.0:
            return num, den.tolist(), family, params, info


def test_the_set_point_step_is_python_controls_step_response():
    rng = np.random.default_rng(7)
    profile = acjax.StandardProfile()
    for _ in range(8):  # each plant compiles its own simulator
        num, den, family, params, info = _random_loop(rng)
        plant = transfer_function(num, den, horizon=30.0, dt=DT)
        step = acjax.Scenario(id="step", initial_condition_range=(0.0, 0.0), reference=1.0,
                              horizon=30.0, dt=DT, solver="rk4")  # fmt: skip
        m = acjax.evaluate(plant, family, params, step, samples=1, profile=profile).means()
        assert abs(m["settling_time"] - info["SettlingTime"]) <= DT + 1e-9, (num, den, params)
        assert m["overshoot"] == pytest.approx(info["Overshoot"], abs=1.0), (num, den, params)


def test_a_set_point_step_starts_at_rest_and_regulation_is_unchanged():
    with pytest.raises(ValueError, match="starts the plant at rest"):
        acjax.Scenario(id="x", initial_condition_range=(1.0, 1.0), reference=1.0)
    plant = transfer_function([2.0], [1.0, 3.0, 2.0], horizon=10.0, dt=DT)
    regulate = acjax.Scenario(id="r", initial_condition_range=(1.0, 1.0), horizon=10.0, dt=DT)
    step = regulate.model_copy(update={"initial_condition_range": (0.0, 0.0), "reference": 1.0})
    params = {"Kp": 0.846, "Ki": 0.0327}  # the issue's PI: fast by regulation, slow by step
    r = acjax.evaluate(plant, "PI", params, regulate, samples=1, record=True)
    s = acjax.evaluate(plant, "PI", params, step, samples=1, record=True)
    assert r.y[0, 0, 0] == 1.0 and s.y[0, 0, 0] == 0.0
    assert r.means()["settling_time"] < 3.0 < s.means()["settling_time"]
    assert "set-point step" in step.problem() and "regulation" in regulate.problem()


def test_state_feedback_tracks_the_set_point_through_the_rest_point():
    plant = transfer_function([2.0], [1.0, 3.0, 2.0], horizon=10.0, dt=DT)
    step = acjax.Scenario(id="s", initial_condition_range=(0.0, 0.0), reference=0.5,
                          horizon=10.0, dt=DT, solver="rk4")  # fmt: skip
    run = acjax.evaluate(plant, "FSF", {"K1": 2.0, "K2": 1.0}, step, samples=1, record=True)
    assert run.y[0, 0, -1] == pytest.approx(0.5, abs=1e-6)  # no offset: the feedforward holds it
    assert run.means()["steady_state_error"] < 1e-6


def test_the_spec_built_ladder_is_a_set_point_step():
    from acjax.problem import spec_ladder

    plant = transfer_function([1.0], [1.0, 1.0])
    ladder = spec_ladder(plant, acjax.Spec.parse("settling_time<=2"), step=2.5)
    assert all(s.reference == 2.5 and s.initial_condition_range == (0.0, 0.0) for s in ladder)
    assert ladder[1].randomness_level == pytest.approx(0.025)  # 1 % of the step
    with pytest.raises(acjax.ConfigError, match="--step"):
        spec_ladder(plant, acjax.Spec.parse("settling_time<=2"), step=0.0)


def test_a_load_step_on_the_input_is_python_controls_load_response():
    plant = transfer_function([2.0], [1.0, 3.0, 2.0], horizon=8.0, dt=DT)
    load = acjax.Scenario(id="l", initial_condition_range=(0.0, 0.0), load_step=0.5,
                          load_time=1.0, horizon=8.0, dt=DT, solver="rk4")  # fmt: skip
    for family, params in (("P", {"Kp": 2.0}), ("PI", {"Kp": 2.0, "Ki": 1.0})):
        run = acjax.evaluate(plant, family, params, load, samples=1, record=True)
        y = run.y[0, 0]
        # the sampled loop from the load at the input to the output: G / (1 + C G)
        g = control.c2d(control.tf([2.0], [1.0, 3.0, 2.0]), DT, "zoh")
        c = control.tf(*pid_discrete_tf(family, params, DT), DT)
        t = np.arange(800) * DT
        d = np.where(t >= 1.0, 0.5, 0.0)
        want = control.forced_response(control.feedback(g, c), T=t, U=d).outputs
        np.testing.assert_allclose(y, np.squeeze(want), atol=1e-6)
        p_offset = 0.5 * 1.0 / (1.0 + 2.0 * 1.0)  # G(0) = 1: P leaves load G(0) / (1 + Kp G(0))
        if family == "P":
            assert y[-1] == pytest.approx(p_offset, abs=2e-3)
        else:  # the integral takes it away
            assert abs(y[-1]) < 0.1 * p_offset
    assert "load step of 0.5" in load.problem()


def test_the_actor_and_the_critic_are_told_the_problem_the_paper_prompts_are_not():
    import plants
    from orchestrator.agents.analysis import Attempt
    from orchestrator.paper.actor import Actor
    from orchestrator.paper.context import PromptContext
    from orchestrator.paper.critic import Critic

    step = acjax.Scenario(id="s", initial_condition_range=(0.0, 0.0), reference=1.0)
    for problem in ("", step.problem("y")):
        ctx = PromptContext(plant=plants.get_plant("tf:[1]/[1,1]"), controller="PI",
                            ranges={"Kp": (0.1, 10.0), "Ki": (0.1, 10.0)},
                            spec=acjax.Spec.parse("settling_time<=2"), problem=problem)  # fmt: skip
        ctx.current = Attempt(1, {"Kp": 1.0, "Ki": 1.0}, dict.fromkeys(acjax.METRIC_NAMES, 0.1),
                              1.0, 0.5)  # fmt: skip
        ctx.history = [ctx.current]
        actor = "\n".join(m["content"] for m in Actor(lambda *a, **k: []).messages(ctx))
        critic = "\n".join(m["content"] for m in Critic().messages(ctx))
        assert ("- Problem: a set-point step" in actor) == bool(problem)
        assert ("PROBLEM: a set-point step" in critic) == bool(problem)


def test_the_critic_is_told_the_law_beyond_the_papers():
    import plants
    from orchestrator.agents.analysis import Attempt
    from orchestrator.paper.context import PromptContext
    from orchestrator.paper.critic import Critic

    ctx = PromptContext(plant=plants.get_plant("tf:[1]/[1,1]"), controller="PI",
                        ranges={"Kp": (0.1, 10.0), "Ki": (0.1, 10.0)},
                        spec=acjax.Spec.parse("settling_time<=2"), anti_windup="clamp",
                        sample_time=0.02, compute_delay=True)  # fmt: skip
    ctx.current = Attempt(1, {"Kp": 1.0, "Ki": 1.0}, dict.fromkeys(acjax.METRIC_NAMES, 0.1),
                          1.0, 0.5)  # fmt: skip
    ctx.history = [ctx.current]
    critic = "\n".join(m["content"] for m in Critic().messages(ctx))
    assert "every 0.02 s" in critic and "ANTI-WINDUP: clamp" in critic
    assert "COMPUTATION DELAY" in critic
