"""The loop's robustness metrics (sensitivity and complementary peaks, delay and disk margins,
bandwidth, noise gain, load IAE) in JAX against python-control: on python-control's own
margin test systems and on 50 random stable and unstable loops, with and without a delay;
and through ``acjax design``'s evaluator and judge, worst case over the uncertainty set."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from acjax._linear import delayed_plant
from acjax._loops import frequency_grid, frequency_metrics, load_iae, margins, pid_tf
from acjax.linear import LoopEvaluator, judge, plant_task
from acjax.loops import LOOP_CONTROLLERS

s = control.tf("s")
#: loops of python-control's margin tests (its expected margins are its own)
PYTHON_CONTROL_LOOPS = [
    control.tf([1], [1, 2, 3, 4]),
    (8.75 * (4 * s**2 + 0.4 * s + 1)) / ((100 * s + 1) * (s**2 + 0.22 * s + 1))
    / (s**2 / 10.0**2 + 2 * 0.04 * s / 10.0 + 1),
    0.01 * (10 - s) / (2 + s) / (1 + s),
    (s + 0.1) / s / (s + 1),
    2.0 / (s + 1) ** 3,
    5000 * 0.002 * (s + 0.02) * (s + 0.05) * (s + 5) * (s + 10)
    / ((s - 0.0005) * (s + 0.0001) * (s + 0.01) * (s + 0.2) * (s + 1) * (s + 100) ** 2),
]
#: the frequencies the tests sweep python-control over, around a crossover of 1 rad/s, each
#: peak swept again on LOCAL points between its sweep neighbours
DENSE, LOCAL = np.logspace(-4, 5, 5001), 2001


def _coefficients(system):
    return np.asarray(system.num[0][0], float), np.asarray(system.den[0][0], float)


def _row(poly, width):
    return np.pad(poly, (width - len(poly), 0))[None, :]


def _jax_metrics(controller, plant, dt=None):
    """The JAX metrics of C on G, each a float."""
    c_num, c_den = _coefficients(controller)
    g_num, g_den = _coefficients(plant)
    cw, gw = max(len(c_num), len(c_den)), max(len(g_num), len(g_den))
    c_num, c_den, g_num, g_den = (_row(c_num, cw), _row(c_den, cw), _row(g_num, gw),
                                  _row(g_den, gw))  # fmt: skip
    out = frequency_metrics(c_num, c_den, g_num, g_den, frequency_grid(1.0, dt), dt)
    loop_num, loop_den = np.polymul(c_num[0], g_num[0]), np.polymul(c_den[0], g_den[0])
    width = max(len(loop_num), len(loop_den))
    out.update(margins(_row(loop_num, width), _row(loop_den, width), dt))
    return {k: float(np.asarray(v)[0]) for k, v in out.items()}, (c_num, c_den, g_num, g_den)


def _python_control_metrics(controller, plant):
    """The same metrics, by python-control over DENSE."""
    loop = controller * plant
    sens, comp = control.feedback(1, loop), control.feedback(loop, 1)
    noise = control.feedback(controller, plant)

    def around(system, shift=0.0):
        values = np.abs(control.frequency_response(system, DENSE).complex - shift)
        i = int(np.argmax(values))
        return np.geomspace(DENSE[max(i - 1, 0)], DENSE[min(i + 1, len(DENSE) - 1)], LOCAL)

    def peak(system):
        return float(np.max(np.abs(control.frequency_response(
            system, np.concatenate([DENSE, around(system)])).complex)))  # fmt: skip

    _, pms, _, _, wgcs, _ = control.stability_margins(loop, returnall=True)
    delays = [math.radians(pm % 360) / w for pm, w in zip(pms, wgcs, strict=True) if w > 0]
    return {
        "sensitivity_peak": peak(sens),
        "complementary_peak": peak(comp),
        "noise_gain": max(peak(noise), abs(float(control.ss(noise).D[0, 0]))),
        "disk_margin": float(control.disk_margins(loop, around(sens, 0.5))[0]),
        "bandwidth": float(control.bandwidth(comp)),
        "delay_margin": min(delays) if delays else math.inf,
    }


def _agree(got, want):
    for name, value in want.items():
        if math.isinf(value) or math.isnan(value):
            assert got[name] == value or (math.isnan(value) and math.isnan(got[name])), name
        else:  # the JAX peaks are refined: at least python-control's dense sweep, and close
            assert got[name] == pytest.approx(value, rel=2e-4, abs=1e-9), name


@pytest.mark.parametrize("index", range(len(PYTHON_CONTROL_LOOPS)))
def test_python_controls_margin_systems(index):
    loop = PYTHON_CONTROL_LOOPS[index]
    got, _ = _jax_metrics(control.tf([1.0], [1.0]), loop)
    _agree(got, _python_control_metrics(control.tf([1.0], [1.0]), loop))


def _random_loop(rng, delay: bool):
    """A third-order plant (its poles stable or not) and a filtered PID."""
    poles = -rng.uniform(0.2, 5.0, 3) * rng.choice([1.0, -0.2], 3, p=[0.8, 0.2])
    plant = control.tf([float(rng.uniform(0.5, 5.0) * np.prod(np.abs(poles)))],
                       np.real(np.poly(poles)).tolist())  # fmt: skip
    if delay:
        plant = plant * delayed_plant([1.0], [1.0], float(rng.uniform(0.05, 0.5)))
    kp, ki, kd = (float(v) for v in rng.uniform([0.2, 0.0, 0.0], [3.0, 2.0, 0.5]))
    num, den = pid_tf(kp, ki, kd, max(0.1 * kd / kp, 0.01))
    return control.tf(np.asarray(num).tolist(), np.asarray(den).tolist()), plant


def _batch(loops):
    """The JAX metrics of the loops (C, G) of one shape, in one call each."""
    rows = [[_coefficients(c)[0], _coefficients(c)[1], *_coefficients(g)] for c, g in loops]
    width = [max(len(r[k]) for r in rows) for k in range(4)]
    c_num, c_den, g_num, g_den = (np.concatenate([_row(r[k], max(width[k], width[k ^ 1]))
                                                  for r in rows]) for k in range(4))  # fmt: skip
    out = frequency_metrics(c_num, c_den, g_num, g_den, frequency_grid(1.0))
    loop_num = np.stack([np.polymul(a, b) for a, b in zip(c_num, g_num, strict=True)])
    loop_den = np.stack([np.polymul(a, b) for a, b in zip(c_den, g_den, strict=True)])
    out.update(margins(loop_num, loop_den))
    t = np.linspace(0.0, 20.0, 4001)
    out["load_iae"] = load_iae(c_num, c_den, g_num, g_den, t[1], len(t))
    return [{k: float(np.asarray(v)[i]) for k, v in out.items()} for i in range(len(loops))], t


def test_fifty_random_loops_stable_and_unstable_with_and_without_delay():
    rng = np.random.default_rng(34)
    stable = unstable = 0
    for delay in (False, True):
        loops = [_random_loop(rng, delay) for _ in range(25)]
        batch, t = _batch(loops)
        for (controller, plant), got in zip(loops, batch, strict=True):
            _agree(got, _python_control_metrics(controller, plant))
            closed = control.feedback(controller * plant, 1)
            if np.max(control.poles(closed).real) >= 0:
                unstable += 1
                continue
            stable += 1
            y = control.step_response(control.feedback(plant, controller), T=t).outputs
            assert got["load_iae"] == pytest.approx(np.trapezoid(np.abs(y), t), rel=1e-6)
    assert stable >= 10 and unstable >= 5  # both kinds were checked


@pytest.mark.parametrize(("num", "den", "gm"), [([1.0], [1.0, -1.0], 2.0),
                                                ([1.5], [1.0, -0.5], 1.0),
                                                ([0.4], [1.0, 0.2], 2.0)])  # fmt: skip
def test_a_sampled_gain_margin_at_the_nyquist_frequency(num, den, gm):
    """python-control's Nyquist cases: L(-1) < 0 is a phase crossover at pi / dt."""
    loop = control.tf(num, den, 1.0)
    got, _ = _jax_metrics(control.tf([1.0], [1.0], 1.0), loop, dt=1.0)
    assert got["gain_margin"] == pytest.approx(gm, rel=1e-9)
    assert got["phase_crossover"] == pytest.approx(math.pi, rel=1e-12)


def test_a_sampled_loops_peaks_and_delay_margin():
    plant = control.sample_system(control.tf([1.1 * 4 * np.pi**2],
                                             [1, 2 * 0.2 * 2 * np.pi, 4 * np.pi**2]), 0.05, "zoh")
    one = control.tf([1.0], [1.0], 0.05)
    got, _ = _jax_metrics(one, plant, dt=0.05)
    w = np.linspace(1e-4, math.pi / 0.05, 20_001)
    sens = control.feedback(1, plant)
    assert got["sensitivity_peak"] == pytest.approx(
        np.max(np.abs(control.frequency_response(sens, w).complex)), rel=1e-5)
    assert got["disk_margin"] == pytest.approx(control.disk_margins(plant, w)[0], rel=1e-5)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(plant)
    assert got["phase_margin"] == pytest.approx(pm, rel=1e-5)
    assert got["delay_margin"] == pytest.approx(math.radians(pm) / wgc, rel=1e-5)


def test_design_judges_the_robustness_metrics_worst_case():
    """``acjax design``'s evaluator and its judge agree on each robustness metric of a PID on
    4 / (s^2 + 2 s + 4), worst over +-20 % on K, wn and zeta."""
    task = plant_task("tf:[4]/[1,2,4]", "sensitivity_peak<=1.6, load_iae<=1, delay_margin>=0.1",
                      uncertainty=0.2)  # fmt: skip
    evaluator = LoopEvaluator(task, LOOP_CONTROLLERS["PID"])
    batch = {k: float(v[0]) for k, v in evaluator(np.array([[1.95, 1.93, 0.5]])).items()}
    judged = judge(task, *evaluator.transfer_function({"Kp": 1.95, "Ki": 1.93, "Kd": 0.5}))
    for name in ("sensitivity_peak", "complementary_peak", "delay_margin", "disk_margin",
                 "bandwidth", "noise_gain", "load_iae"):  # fmt: skip
        assert batch[name] == pytest.approx(judged.metrics[name], rel=1e-4), name
    assert judged.success is True
    assert "sensitivity_peak" in judged.worst_at


@pytest.mark.parametrize(("plant", "family", "gains"), [("dc_motor", "PID", [20.0, 1.0, 2.0]),
                                                         ("inverted_pendulum", "FSF", [30.0, 5.0])])
def test_a_design_runs_linearised_loop_has_the_margins_of_python_control(plant, family, gains):
    """``acjax run``'s margins: the loop linearised at the operating point, S and T of L."""
    import plants
    from acjax._robust import uncertainty_loops
    from acjax.problem import MARGIN_METRICS, loop_margins

    model = plants.get_plant(plant)
    got = {k: float(v[0]) for k, v in loop_margins(model, family, np.array([gains])).items()}
    num, den = uncertainty_loops(model).loops(family, np.array([gains]))
    want = _python_control_metrics(control.tf([1.0], [1.0]), control.tf(num[0], den[0]))
    gm, pm, *_ = control.margin(control.tf(num[0], den[0]))
    want |= {"gain_margin": float(gm), "phase_margin": float(pm)}
    _agree(got, {k: v for k, v in want.items() if k in MARGIN_METRICS})


def test_a_negative_dc_gain_has_its_bandwidth():
    """T(0) = -1 (a gain of -0.5 on 1 / (s + 1)): 3 dB below |T(0)| at 0.5 sqrt(10^0.3 - 1)."""
    want = 0.5 * math.sqrt(10**0.3 - 1)
    got, _ = _jax_metrics(control.tf([-0.5], [1.0]), control.tf([1.0], [1.0, 1.0]))
    assert got["bandwidth"] == pytest.approx(want, rel=1e-9)
    judged = judge(plant_task("tf:[1]/[1,1]", "settling_time<=20"), [-0.5], [1.0])
    assert judged.metrics["bandwidth"] == pytest.approx(want, rel=1e-9)


def _unit_step_rate(_, x, a, b):
    return a @ x + b


def test_the_judges_step_responses_are_python_controls_and_as_accurate():
    """The judge's load and command steps (``step_outputs``: exact block transitions) against
    ``control.step_response`` (a Python step a sample) and against an ODE solver on the same
    realisation, for PI and filtered PID loops with and without a delay (a Pade realisation
    of condition number up to 1e16, where both are off by about 1e-6)."""
    from scipy.integrate import solve_ivp

    from acjax._linear import step_outputs

    rng = np.random.default_rng(36)
    checked = 0
    for delay in (0.0, 0.3):
        for pid in (False, True):
            for _ in range(4):
                plant = delayed_plant([rng.uniform(0.5, 3.0)],
                                      [1.0, rng.uniform(0.5, 4.0), rng.uniform(0.2, 3.0)], delay)
                kp, ki, kd = rng.uniform(0.1, 1.0), rng.uniform(0.05, 0.5), rng.uniform(0.05, 0.3)
                tf = 0.1 * kd / kp  # Kp + Ki/s + Kd s/(Tf s + 1)
                controller = (control.tf([kp * tf + kd, kp + ki * tf, ki], [tf, 1.0, 0.0]) if pid
                              else control.tf([kp, ki], [1.0, 0.0]))  # fmt: skip
                for system in (control.feedback(plant, controller),
                               control.feedback(controller, plant)):  # fmt: skip
                    if np.max(control.poles(system).real) >= 0:
                        continue
                    t = np.linspace(0.0, 30.0, 6001)
                    ours = step_outputs(system, t)
                    theirs = control.step_response(system, T=t).outputs
                    ss = control.ss(system)
                    a, b, c, d = (np.asarray(m, float) for m in (ss.A, ss.B, ss.C, ss.D))
                    ode = solve_ivp(_unit_step_rate, (0.0, t[-1]), np.zeros(len(a)), t_eval=t,
                                    args=(a, b[:, 0]), method="DOP853", rtol=1e-13,
                                    atol=1e-15)  # fmt: skip
                    exact = (c @ ode.y)[0] + d[0, 0]
                    scale = np.max(np.abs(exact))
                    error, theirs_error = (np.max(np.abs(y - exact)) / scale
                                           for y in (ours, theirs))  # fmt: skip
                    assert np.max(np.abs(ours - theirs)) <= 1e-4 * scale
                    assert error <= max(10 * theirs_error, 1e-9), (error, theirs_error)
                    checked += 1
    assert checked >= 16
    # a sampled system is python-control's own; at t = 0 the output is D
    sampled = control.sample_system(control.feedback(plant, controller), 0.05, "zoh")
    k = np.arange(401) * 0.05
    assert np.array_equal(step_outputs(sampled, k), control.step_response(sampled, T=k).outputs)
    assert step_outputs(control.tf([2.0, 1.0], [1.0, 1.0]), np.zeros(1)) == pytest.approx([2.0])
