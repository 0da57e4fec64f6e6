"""``acjax controleval`` end to end: loop controllers against python-control, the builtin
agents designing tasks of every plant kind (each final design re-judged here), resume, an
task not met, an LLM through a scripted OpenAI-compatible server, a multi-model report."""

from __future__ import annotations

import asyncio
import csv
import json
import math
import textwrap

import control
import numpy as np
import pytest

from acjax import Bound, Spec
from acjax._controleval import load_tasks
from acjax._linear import LoopEvaluator, compiled_loop_programs, judge
from acjax._loopcontrollers import LOOP_CONTROLLERS
from acjax.cli import main
from orchestrator.agents.analysis import loop_scores, settling_for_search
from orchestrator.controleval.study import (
    ControlEvalConfig,
    json_result,
    run_controleval,
    task_outcomes,
)
from orchestrator.linear.task import trial_seed
from orchestrator.llm.scripted import ScriptedEndpoint
from orchestrator.log.mcap import read_log, records
from orchestrator.log.schema import RunConfigRecord
from orchestrator.studies.driver import StudyResult

BASE = {"gain_margin_min": 2.0, "overshoot_max": 20.0, "scenario": "x", "metadata": ""}
#: one task of each plant kind, in ControlEval's format (stable, unstable second order, delay,
#: third order with a zero)
TASKS = {
    "first_order_stable_fast": [
        {"id": 0, "num": [19.95], "den": [1.0, 0.39], "phase_margin_min": 70.0,
         "settling_time_min": 0.005, "settling_time_max": 3.7, "steadystate_error_max": 1e-4},
    ],
    "second_order_unstable": [
        {"id": 5, "num": [16.9], "den": [1.0, -0.47, -23.4], "phase_margin_min": 55.0,
         "settling_time_min": 0.02, "settling_time_max": 0.9, "steadystate_error_max": 1e-4},
    ],
    "first_order_w_delay": [
        {"id": 10, "num": [1.287], "den": [1.0, 1.657], "tau": 0.251, "phase_margin_min": 35.8,
         "settling_time_min": 1.03, "settling_time_max": 11.1, "steadystate_error_max": 0.01},
    ],
    "higher_order": [
        {"id": 15, "num": [2.0, 3.0], "den": [1.0, 6.0, 11.0, 6.0], "phase_margin_min": 60.0,
         "settling_time_min": 0.1, "settling_time_max": 4.0, "steadystate_error_max": 1e-4},
    ],
}  # fmt: skip


def _task_dir(tmp_path, tasks=TASKS):
    folder = tmp_path / "ControlEval"
    folder.mkdir()
    for category, rows in tasks.items():
        (folder / f"{category}_data.json").write_text(json.dumps([r | BASE for r in rows]))
    return folder


def _run(config: ControlEvalConfig, **kwargs) -> StudyResult:
    return asyncio.run(run_controleval(config, show_progress=False, **kwargs))


def test_loop_controllers_are_their_transfer_functions(tmp_path):
    (task,) = load_tasks([_task_dir(tmp_path)], categories=["higher_order"])
    plant = control.tf(task.num, task.den)
    values = {"PI": [2.0, 3.0], "PID": [2.0, 3.0, 0.5], "LEADLAG": [1.7, 8.0, 4.0]}
    for name, v in values.items():
        c = LOOP_CONTROLLERS[name]
        num, den = c.transfer_function(dict(zip(c.params, v, strict=True)), task.num, task.den)
        ctrl = control.tf(num, den)
        if name == "PI":
            want = control.tf([2.0, 3.0], [1.0, 0.0])
        elif name == "PID":
            tf = 0.1 * 0.5 / 2.0
            want = control.tf([2.0, 3.0], [1.0, 0.0]) + control.tf([0.5, 0.0], [tf, 1.0])
        else:
            w, bb, bl = v
            lead = control.tf([bl, w], [1.0, bl * w])
            boost = control.tf([bb, w], [math.sqrt(1 + bb**2), 0.0])
            want = boost * lead / abs(plant(1j * w))
            loop = ctrl * plant
            assert abs(loop(1j * w)) == pytest.approx(1.0, rel=1e-12)  # crosses over at w_L
            lead_phase = np.degrees(np.angle(lead(1j * w)))
            assert lead_phase == pytest.approx(np.degrees(np.arcsin((bl**2 - 1) / (bl**2 + 1))))
        for s in (0.3j, 2.0j, 40.0j):
            assert ctrl(s) == pytest.approx(want(s), rel=1e-12)


def test_slacks_agree_with_misses_and_scores_rank_met_designs_first():
    spec = Spec.of(Bound.at_least("a", 1.0), Bound.within("b", 0.5, 2.0), Bound.at_most("c", 0))
    rng = np.random.default_rng(0)
    metrics = {k: rng.uniform(-1, 3, 400) for k in "abc"}
    metrics["a"][:5] = [np.nan, np.inf, -np.inf, 1.0, 0.999]
    slacks = spec.slacks(metrics)
    met = np.all(slacks >= 0, axis=0)
    for i in range(400):
        assert met[i] == spec.met({k: v[i] for k, v in metrics.items()}), i
    scores = loop_scores(metrics, spec, window=10.0)
    assert met.any() and (~met).any()
    assert scores[met].max() <= 0 < scores[~met].min()


def test_an_unsettled_stable_step_scores_by_its_slowest_pole_and_stays_inf_when_reported():
    spec = Spec.of(Bound.at_most("settling_time", 6.0), Bound.at_most("sensitivity_peak", 1.4))
    # unsettled (inf) with poles at -0.02, -0.2 and -2, an unstable one, and a settled one
    metrics = {"settling_time": np.array([np.inf, np.inf, np.inf, np.inf, 9.0]),
               "max_pole_real": np.array([-0.02, -0.2, -2.0, 0.1, -0.5]),
               "sensitivity_peak": np.array([1.0, 1.2, 1.3, 1.0, 1.3])}  # fmt: skip
    estimate = settling_for_search(metrics, 12.0)  # measured over twice the allowed 6 s
    assert estimate[0] == pytest.approx(math.log(50) / 0.02)
    assert estimate[1] == pytest.approx(math.log(50) / 0.2)
    assert estimate[2] == 12.0  # never below the window it did not settle in
    assert np.isinf(estimate[3]) and estimate[4] == 9.0
    scores = loop_scores(metrics, spec, window=12.0)
    assert scores[2] < scores[1] < scores[0]  # faster poles score better
    assert scores[4] < scores[2]  # a settled step beats every unsettled one
    assert np.isinf(metrics["settling_time"][:4]).all()  # the reported metrics are untouched


def test_one_compilation_per_plant_order(tmp_path):
    folder = _task_dir(
        tmp_path,
        {"second_order_stable_fast": [
            TASKS["second_order_unstable"][0] | {"id": i, "den": [1.0, 0.5 + i, 2.0 + i]}
            for i in range(3)
        ]},
    )  # fmt: skip
    tasks = load_tasks([folder])
    pi = LOOP_CONTROLLERS["PI"]
    LoopEvaluator(tasks[0], pi)(np.ones((3, 2)))
    before = compiled_loop_programs()
    for task in tasks[1:]:
        out = LoopEvaluator(task, pi)(np.full((5, 2), 2.0))
        assert out["phase_margin"].shape == (5,)
    assert compiled_loop_programs() == before


def test_builtin_agents_solve_every_kind_judged_by_python_control(tmp_path):
    folder = _task_dir(tmp_path)
    out = tmp_path / "run"
    config = ControlEvalConfig(paths=[str(folder)], out=str(out))
    result = _run(config)
    tasks = {t.category: t for t in load_tasks([folder])}
    outcomes = {o.category: o for o in task_outcomes(result)}
    assert set(outcomes) == set(TASKS)
    for category, o in outcomes.items():
        assert o.success and o.verdict == "met", (category, o.misses)
        again = judge(tasks[category], o.controller.num, o.controller.den)  # re-judged here
        assert again.success, (category, again.misses)
        messages, complete = read_log(o.mcap)
        topics = {m.topic for m in messages}
        assert complete and {"/run/config", "/agent/call", "/eval/proposal"} <= topics
    # no PI stabilises s^2 - 0.47 s - 23.4 (its -0.47 s^2 stays in the closed loop's
    # characteristic polynomial): certified, not searched; LEADLAG meets it
    unstable = outcomes["second_order_unstable"]
    assert unstable.controller.kind != "PI" and unstable.families.get("PI") == "infeasible"
    assert "never Hurwitz" in unstable.certificates["PI"]
    data = json_result(result)
    assert set(data) >= {"tasks", "categories", "overall"}
    assert data["overall"]["asr"] == data["overall"]["agsr"] == 1.0
    row = data["tasks"][0]
    assert set(row["controller"]) == {"kind", "params", "num", "den"} and row["success"]
    json.dumps(data, allow_nan=False)  # strict JSON
    with open(out / "tasks.csv") as f:
        assert len(list(csv.DictReader(f))) == len(TASKS)
    summary_md = (out / "summary.md").read_text()
    assert "| **overall** | 4 | 1 | 100.0% | 100.0% |" in summary_md
    # the study's time profile: the tasks' loop metrics and judge among its phases
    from orchestrator.timing import PHASES

    profile = data["time_profile"]
    assert sum(profile[name] for name in PHASES) == pytest.approx(profile["wall"], abs=0.02)
    assert profile["loop_metrics"] > 0 and profile["judge"] > 0
    assert "## Where the wall time went" in summary_md

    # rerun: everything is resumed from tasks.jsonl, nothing is designed again
    mtimes = {o.mcap: (tmp_path / o.mcap).stat().st_mtime_ns for o in task_outcomes(result)}
    lines = (out / "tasks.jsonl").read_text().splitlines()
    second_done = [i for i, line in enumerate(lines) if '"status": "done"' in line][1]
    cut = lines[second_done + 1][:40]  # a crash in the middle of the next line
    (out / "tasks.jsonl").write_text("\n".join(lines[: second_done + 1]) + "\n" + cut)
    again = _run(config)
    assert [o.success for o in task_outcomes(again)] == [True] * len(TASKS)
    redone = [m for m, t in mtimes.items() if (tmp_path / m).stat().st_mtime_ns != t]
    assert len(redone) == len(TASKS) - 2


def test_an_impossible_task_is_shown_not_met(tmp_path):
    # a 2 s input delay cannot settle within 1 s
    impossible = TASKS["first_order_w_delay"][0] | {
        "tau": 2.0, "settling_time_min": 0.1, "settling_time_max": 1.0
    }  # fmt: skip
    folder = _task_dir(tmp_path, {"first_order_w_delay": [impossible]})
    out = tmp_path / "run"
    result = _run(ControlEvalConfig(paths=[str(folder)], out=str(out), controllers=["PI"]))
    (o,) = task_outcomes(result)
    assert not o.success and o.verdict == "not met" and o.families == {"PI": "stalled"}
    assert "settling_time" in [m["metric"] for m in o.misses]
    assert (
        "| first_order_w_delay#10 | 0 | not met | settling_time"
        in (out / "summary.md").read_text()
    )


def _models_file(tmp_path, url: str) -> str:
    path = tmp_path / "models.yaml"
    path.write_text(
        textwrap.dedent(f"""\
        models:
          scripted:
            base_url: {url}
            model: scripted
            response_format: json_schema
            timeout_s: 5
            max_retries: 1
            price_in_per_mtok: 1.0
            price_out_per_mtok: 2.0
        """)
    )
    return str(path)


def test_llm_agents_through_a_scripted_server_and_a_two_model_report(tmp_path, capsys):
    folder = _task_dir(tmp_path)
    out = tmp_path / "compare"
    faults = {2: "text", 5: "out_of_range", 9: "500"}
    with ScriptedEndpoint(faults=faults) as server:
        config = ControlEvalConfig(
            paths=[str(folder)], categories=["first_order_stable_fast", "higher_order"],
            models=["builtin", "scripted"], models_file=_models_file(tmp_path, server.base_url),
            trials=2, max_iterations=2, out=str(out),
        )  # fmt: skip
        result = _run(config)
        requests = list(server.requests)
    llm = [o for o in task_outcomes(result) if o.model == "scripted"]
    assert len(llm) == 4 and len(task_outcomes(result)) == 8
    tasks = {t.category: t for t in load_tasks([folder])}
    # every trial of every task asks with a seed of its own (trial_seed's rule)
    expected = {trial_seed(tasks[o.category], o.trial) for o in llm}
    assert len(expected) == 4 and {r["seed"] for r in requests} == expected
    for o in llm:
        config_record = records(read_log(o.mcap)[0], RunConfigRecord)[0]
        assert config_record.seed == trial_seed(tasks[o.category], o.trial)
    for o in llm:
        assert o.llm_calls > 0 and o.prompt_tokens > 0 and o.cost_usd > 0
        assert o.success == judge(tasks[o.category], o.controller.num, o.controller.den).success
    assert sum(o.repairs for o in llm) >= 2  # the text and out-of-range answers
    actor_prompt = next(  # the first-order task's (the two tasks run concurrently)
        r["messages"] for r in requests
        if "You are the ACTOR" in r["messages"][0]["content"]
        and "19.95" in r["messages"][0]["content"]
    )  # fmt: skip
    assert "PLANT: G(s) = (19.95) / (s + 0.39)" in actor_prompt[0]["content"]
    assert "- Phase margin of at least 70 degrees" in actor_prompt[0]["content"]
    assert "- 2% settling time between 0.005 s and 3.7 s" in actor_prompt[0]["content"]
    data = json_result(result)
    assert set(data["overall"]) == {"builtin", "scripted"}
    assert data["overall"]["builtin"]["trials"] == 2
    assert main(["report", str(out)]) == 0
    table = capsys.readouterr().out
    assert "### builtin" in table and "### scripted" in table


def test_cli_errors_are_clear(tmp_path, capsys):
    folder = _task_dir(tmp_path)
    assert main(["controleval", str(tmp_path / "nope")]) == 2
    assert "no ControlEval file or folder" in capsys.readouterr().err
    assert main(["controleval", str(folder), "--categories", "nothing_data"]) == 2
    assert "no task matches" in capsys.readouterr().err
    assert main(["controleval", str(folder), "--controllers", "PI,LQG"]) == 2
    assert "unknown loop controller 'LQG'" in capsys.readouterr().err
    assert main(["controleval", str(folder), "--model", "nope"]) == 2
    assert "unknown model 'nope'" in capsys.readouterr().err


def test_a_design_the_judge_rejects_is_searched_again_with_the_bound_tightened(
    tmp_path, monkeypatch
):
    """A judge that reads every settling time longer than the loop metrics do (by a factor
    that puts the first design 5 % past the window's upper edge) rejects it; the search goes
    on with that bound moved inward until the judge accepts."""
    import orchestrator.linear.task as task_module
    from acjax import Miss

    (task,) = load_tasks([_task_dir(tmp_path)], categories=["first_order_stable_fast"])
    factor = {"value": 1.0}
    calls = []

    def strict_judge(task, num, den, *, strict=False):
        verdict = judge(task, num, den, strict=strict)
        ts = verdict.metrics["settling_time"] * factor["value"]
        misses = [m for m in verdict.misses if m.metric != "settling_time"]
        if ts > task.settling_time_max:
            misses.append(Miss(metric="settling_time", value=ts, relation="<=",
                               limit=task.settling_time_max, by=ts - task.settling_time_max))
        calls.append(ts)
        return verdict.model_copy(update={
            "success": not misses, "metrics": verdict.metrics | {"settling_time": ts},
            "misses": misses,
        })  # fmt: skip

    monkeypatch.setattr(task_module, "judge", strict_judge)

    def run(out: str):
        config = ControlEvalConfig(
            paths=[str(tmp_path / "ControlEval")], controllers=["PI"],
            categories=["first_order_stable_fast"], out=str(tmp_path / out),
        )  # fmt: skip
        return task_outcomes(_run(config))[0]

    plain = run("plain")
    assert plain.success and calls
    factor["value"] = 1.05 * task.settling_time_max / calls[0]
    monkeypatch.setattr(task_module, "MAX_TIGHTENINGS", 0)  # the rule off: rejected
    calls.clear()
    rejected = run("off")
    assert not rejected.success and rejected.verdict == "rejected" and rejected.tightenings == 0
    monkeypatch.setattr(task_module, "MAX_TIGHTENINGS", 4)  # the rule on
    calls.clear()
    again = run("on")
    assert again.success and again.verdict == "met" and again.tightenings >= 1
    assert calls[-1] <= task.settling_time_max < calls[0]
    messages, _ = read_log(again.mcap)
    events = [m.record for m in messages if m.topic == "/workflow/event"]
    assert any(e.event == "spec_tightened" for e in events)


@pytest.mark.parametrize(
    ("change", "field", "says"),
    [
        ({"num": [float("nan")]}, "num", "finite"),
        ({"den": [0.0, 0.0]}, "den", "leading coefficient is zero"),
        ({"num": [1.0, 2.0, 3.0]}, "num", "improper"),
        ({"tau": -0.5}, "tau", "greater than or equal to 0"),
        ({"tau": float("inf")}, "tau", "finite"),
        ({"settling_time_min": 5.0, "settling_time_max": 1.0}, "settling_time_min", "empty"),
    ],
)  # fmt: skip
def test_a_bad_task_file_is_refused_at_load_naming_file_task_and_field(
    tmp_path, capsys, monkeypatch, change, field, says
):
    import orchestrator.controleval.study as study

    def no_design(*args, **kwargs):
        raise AssertionError("a design started")

    monkeypatch.setattr(study, "task_work", no_design)  # refused before any design starts
    row = TASKS["first_order_stable_fast"][0] | change
    folder = _task_dir(tmp_path, {"first_order_stable_fast": [row]})
    assert main(["controleval", str(folder), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and says in err and field in err
    assert "first_order_stable_fast_data.json, task 0" in err
    assert not (tmp_path / "o").exists()


def test_failed_runs_are_named_and_a_study_that_only_failed_exits_1(tmp_path, capsys):
    folder = _task_dir(tmp_path, {"first_order_stable_fast": TASKS["first_order_stable_fast"]})
    models = tmp_path / "down.yaml"  # an endpoint nothing listens on
    models.write_text(textwrap.dedent("""\
        models:
          down:
            base_url: http://127.0.0.1:9/v1
            model: nothing
            api_key_env: null
            response_format: none
            max_retries: 0
            timeout_s: 2
        """))  # fmt: skip
    base = ["controleval", str(folder), "--models-file", str(models), "--quiet"]
    assert main([*base, "--model", "down", "--out", str(tmp_path / "a")]) == 1
    out = capsys.readouterr().out
    assert "failed: down/first_order_stable_fast_data.json/0/trial0:" in out
    assert "Error:" not in out.splitlines()[-1]  # a sentence, not an exception class name
    assert main([*base, "--models", "builtin,down", "--out", str(tmp_path / "b")]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert "1 failed (down/first_order_stable_fast_data.json/0/trial0)" in last
    summary = (tmp_path / "b" / "summary.md").read_text()
    assert "## Failed" in summary and "down/first_order_stable_fast_data.json/0/trial0" in summary


def test_a_rerun_with_other_loop_options_is_refused_naming_them(tmp_path, capsys):
    folder = _task_dir(tmp_path, {"first_order_stable_fast": TASKS["first_order_stable_fast"][:1]})
    out = str(tmp_path / "o")
    assert main(["controleval", str(folder), "--out", out, "--max-iterations", "3"]) == 0
    capsys.readouterr()
    assert main(["controleval", str(folder), "--out", out, "--max-iterations", "4",
                 "--strict"]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "max_iterations: 3 -> 4" in err and "strict: false -> true" in err
    assert main(["controleval", str(folder), "--out", out, "--max-iterations", "3"]) == 0
