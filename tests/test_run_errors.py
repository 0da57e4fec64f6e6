"""Every error says whose fault it is, and no run is lost: a model's proposals never end a run
(the ball-and-beam case of random gains, whose diverging samples once crashed the limit
search), an internal error shows its traceback and exits 1 where bad input exits 2, a failed
study run keeps its traceback, and ``acjax run --out`` never overwrites a log."""

from __future__ import annotations

import asyncio
import contextlib
import io
import json
import random
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import acjax
import plants
from acjax import ConfigError, MonteCarloOptions, evaluate, load_ladder
from acjax.cli import main
from acjax.errors import InternalError
from acjax.limits import best_input
from acjax.metrics import PaperProfile
from orchestrator import read_log
from orchestrator.llm.scripted import ScriptedEndpoint, _ranges, models_file
from orchestrator.studies.driver import TRACEBACKS, Run, run_study
from orchestrator.studies.executors import make_executor


def cli(*argv: str) -> tuple[int, str, str]:
    """``acjax ARGV`` in this process: exit code, stdout, stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


#: Ball-and-beam FSF gains inside the shipped ranges under which 8 % of rung III's samples
#: are stable: their applied inputs, replayed open loop without the disturbance, run away
#: to inf, which the limit search once passed on to the simulator as NaN inputs
DIVERGING = {"K1": 5.904701802427126, "K2": 1.9721630392121074, "K3": 30.39551590423305,
             "K4": 8.247810836889665}  # fmt: skip


def test_a_limit_search_takes_no_start_from_a_diverged_sample():
    acjax.configure()
    plant, scenario = plants.get_plant("ball_beam"), load_ladder("ball_beam")[2]
    profile = PaperProfile().noise_robust()
    design = evaluate(plant, "FSF", DIVERGING, scenario, samples=50, profile=profile,
                      record=True)  # fmt: skip
    broken = design.u[0].copy()
    broken[0, 5], broken[3] = np.nan, np.inf  # and starts that are not finite at all
    limit = best_input(plant, scenario, MonteCarloOptions(samples=50, profile=profile),
                       starts=[design.u[0], broken], steps=20)  # fmt: skip
    assert np.all(np.isfinite(limit.inputs)) and np.all(np.abs(limit.inputs) <= plant.u_max)
    assert np.isfinite(limit.means()["mse"])
    assert np.all(limit.per_sample["mse"] <= design.per_sample["mse"][0] + 1e-12)


def test_evaluate_tells_the_users_bad_gains_from_its_own():
    acjax.configure()
    scenario = load_ladder("dc_motor")[0]
    bad = np.array([[np.nan]])
    with pytest.raises(ConfigError, match="finite"):
        evaluate("dc_motor", "P", bad, scenario, samples=2)
    with pytest.raises(ConfigError, match=r"\[P, 1\]"):
        evaluate("dc_motor", "P", np.zeros((1, 3)), scenario, samples=2)
    with pytest.raises(InternalError, match="acjax passed evaluate a bad argument") as info:
        evaluate("dc_motor", "P", bad, scenario, samples=2, internal=True)
    assert not isinstance(info.value, acjax.AcjaxError)


def weak_model(seed: int):
    """A weak model: its first Actor answer :data:`DIVERGING`, every later one drawn at random
    inside the ranges the prompt gives."""
    rng, first = random.Random(seed), [True]

    def respond(role: str, body: dict, answer: dict) -> dict:
        if role != "actor":
            return answer
        if first.pop() if first else False:
            return DIVERGING | {"reasoning": "first guess"}
        ranges = _ranges(body, body["messages"][1]["content"])
        return {k: rng.uniform(lo, hi) for k, (lo, hi) in ranges.items()} | {"reasoning": "r"}

    return respond


def test_ball_beam_fsf_with_random_gains_ends_with_every_verdict_and_its_limit(tmp_path):
    """The case that once ended with 'gains must be finite with 2000 columns' (exit 2), its
    work lost. The targets are tightened so that no design meets them: every rung computes
    its limit, from designs some of whose samples diverge."""
    out = tmp_path / "r.mcap"
    with ScriptedEndpoint(respond=weak_model(0)) as server:
        code, stdout, stderr = cli(
            "run", "--plant", "ball_beam", "--controllers", "FSF", "--scenarios", "III",
            "--models-file", models_file(tmp_path, server.base_url, "alpha"), "--model", "alpha",
            "--max-iterations", "1", "--max-reconsiderations", "0", "--samples", "50",
            "--target-mse", "0.001", "--out", str(out), "--json",
        )  # fmt: skip
    assert code == 0, stderr
    summary = json.loads(stdout)
    assert summary["verdicts"]["FSF"].keys() == {"III"}
    for design in summary["designs"]:
        assert design["verdict"] != "met"
        limit = design["limit"]
        assert "not_computed" not in limit, limit
        assert 0 < limit["metrics"]["mse"] <= design["best_metrics"]["mse"]
    messages, complete = read_log(out)
    assert complete and any(m.topic == "/run/summary" for m in messages)


def test_an_internal_error_shows_its_traceback_and_exits_1(tmp_path):
    script = textwrap.dedent("""\
        import sys
        import orchestrator.paper.workflow as workflow
        from acjax.cli import main

        async def broken(self, *args):
            raise TypeError()  # a bug, with no message

        workflow.LadderRun.run = broken
        sys.exit(main(sys.argv[1:]))
        """)  # fmt: skip
    done = subprocess.run(
        [sys.executable, "-c", script, "run", "--plant", "dc_motor", "--controllers", "P",
         "--scenarios", "I", "--out", str(tmp_path / "x.mcap")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 1, done.stderr
    assert "Traceback (most recent call last)" in done.stderr
    assert "in broken" in done.stderr and "internal error (TypeError)" in done.stderr
    bad = subprocess.run(
        [sys.executable, "-m", "acjax.cli", "run", "--plant", "dc_motor", "--scenarios", "IX"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert "unknown scenario 'IX'" in bad.stderr


async def _broken_work(backend, secrets, path):
    return {}["a bug"]  # KeyError: an internal error, not the user's nor the endpoint's


async def _config_work(backend, secrets, path):
    raise ConfigError("the user's input, said in one line")


def test_a_study_keeps_the_traceback_of_a_run_that_failed_on_a_bug(tmp_path):
    runs = [Run(key="m/seed0", model="builtin", mcap=str(tmp_path / "a.mcap"), work=_broken_work,
                needs_backend=False),
            Run(key="m/seed1", model="builtin", mcap=str(tmp_path / "b.mcap"), work=_config_work,
                needs_backend=False)]  # fmt: skip
    result = asyncio.run(run_study(tmp_path / "study", {"kind": "test"}, runs,
                                   make_executor(None), concurrency=1))  # fmt: skip
    bug, user = result.runs["m/seed0"], result.runs["m/seed1"]
    assert bug.status == user.status == "failed"
    assert bug.traceback == f"{TRACEBACKS}/m_seed0.txt"
    assert "Internal error" in bug.error and bug.traceback in bug.error
    text = (tmp_path / "study" / bug.traceback).read_text()
    assert "Traceback" in text and "_broken_work" in text and "KeyError" in text
    assert user.traceback is None and user.error == "The user's input, said in one line."


RUN = ("run", "--plant", "dc_motor", "--controllers", "P", "--scenarios", "I",
       "--max-iterations", "3", "--max-reconsiderations", "0", "--samples", "4",
       "--no-limit", "--json")  # fmt: skip


def test_run_out_never_overwrites_a_log(tmp_path):
    out = tmp_path / "r.mcap"
    code, stdout, _ = cli(*RUN, "--out", str(out))
    assert code == 0
    finished = out.read_bytes()
    # a finished run is refused, pointing at --fresh, and left as it was
    code, _, stderr = cli(*RUN, "--out", str(out))
    assert code == 2 and "holds a finished run" in stderr and "--fresh" in stderr
    assert out.read_bytes() == finished
    # a file that is no run log is refused too
    other = tmp_path / "notes.mcap"
    other.write_text("my notes")
    code, _, stderr = cli(*RUN, "--out", str(other))
    assert code == 2 and "is not a run log" in stderr and other.read_text() == "my notes"
    # --fresh moves it aside: nothing is lost
    code, _, _ = cli(*RUN, "--out", str(out), "--fresh")
    assert code == 0
    aside = list(tmp_path.glob("r.old-*.mcap"))
    assert len(aside) == 1 and aside[0].read_bytes() == finished


def test_run_out_resumes_an_unfinished_run_of_the_same_options(tmp_path):
    out = tmp_path / "r.mcap"
    code, stdout, _ = cli(*RUN, "--out", str(out))
    assert code == 0
    whole = json.loads(stdout)
    out.write_bytes(out.read_bytes()[: len(out.read_bytes()) * 2 // 3])  # a killed run's log
    messages, complete = read_log(out)
    assert not complete and not any(m.topic == "/run/summary" for m in messages)
    code, _, stderr = cli(*RUN, "--out", str(out), "--samples", "5")
    assert code == 2 and "other options (samples: 4 -> 5)" in stderr
    code, stdout, stderr = cli(*RUN, "--out", str(out))
    assert code == 0 and "resuming the unfinished run" in stderr
    resumed = json.loads(stdout)
    assert resumed["replayed_answers"] > 0
    assert resumed["verdicts"] == whole["verdicts"]
    assert resumed["scenarios"][0]["best_params"] == whole["scenarios"][0]["best_params"]


def test_a_solver_that_cannot_finish_fails_the_sample_for_acjax_and_says_so_to_the_user():
    """An adaptive solver that hits max_steps on a proposal ends that sample there (not
    stable, its metrics over the steps before): a design run goes on; the user's own
    evaluate is told, with what to do."""
    from acjax import SolverError, Tsit5

    acjax.configure()
    scenario = load_ladder("dc_motor")[0]
    kw = {"samples": 3, "solver": Tsit5(max_steps=1)}
    with pytest.raises(SolverError, match="try a smaller dt or --solver rk4"):
        evaluate("dc_motor", "P", {"Kp": 8.0}, scenario, **kw)
    result = evaluate("dc_motor", "P", {"Kp": 8.0}, scenario, **kw, internal=True)
    assert result.solver_failed.all() and result.stable_fraction() == 0.0
    assert np.all(np.isfinite(result.per_sample["mse"]))
    fine = evaluate("dc_motor", "P", {"Kp": 8.0}, scenario, samples=3, solver="tsit5",
                    internal=True)  # fmt: skip
    assert not fine.solver_failed.any() and fine.stable_fraction() == 1.0


def test_a_limit_not_computed_says_why_and_the_verdict_stands():
    from acjax import Spec
    from orchestrator.log.schema import ScenarioSummary
    from orchestrator.paper.results import not_computed, verdict_line

    try:
        raise TypeError("boom")
    except TypeError as exc:
        limit = not_computed(exc)
    assert limit["not_computed"] == "internal error TypeError: boom" and not limit["metrics"]
    assert "Traceback" in limit["traceback"] and 'raise TypeError("boom")' in limit["traceback"]
    misses = Spec.parse("mse <= 0.1").misses({"mse": 0.5})
    summary = ScenarioSummary(id="I", controller="P", verdict="unreachable", limit=limit,
                              misses=[m.model_dump() for m in misses])  # fmt: skip
    line = verdict_line(summary, 24.0)  # an older log's word, read as today's
    assert line.startswith("scenario I [P]: not met: mse <= 0.1 missed: best 0.5 (P)")
    assert "best input not computed (internal error TypeError: boom)" in line
    user = not_computed(ConfigError("the actuator is unbounded"))
    assert user["not_computed"] == "the actuator is unbounded"


def test_every_range_stays_within_the_gains_the_simulator_takes():
    import dataclasses

    from acjax.problem import MAX_ABS_GAIN, search_ranges
    from orchestrator.paper.juror import JurorAnswer

    tiny = plants.get_plant("tf:[1e-9]/[1,1]")  # derived ranges would reach 1e10
    for family in ("P", "PI", "PID"):
        for lo, hi in search_ranges(tiny, family).values():
            assert 0 <= lo < hi <= MAX_ABS_GAIN
    wide = dataclasses.replace(plants.get_plant("dc_motor"),
                               controller_ranges={"P": {"Kp": (0.0, 1e9)}})  # fmt: skip
    with pytest.raises(ConfigError, match=r"declares P range Kp \[0, 1e\+09\]"):
        search_ranges(wide, "P")
    with pytest.raises(ValueError, match="must lie within"):
        JurorAnswer(decision="RECONSIDER_RANGE", new_range={"Kp": (0.0, 1e7)}, reasoning="")


def test_an_older_logs_unreachable_reads_in_todays_words():
    from orchestrator.linear.outcome import TaskOutcome
    from orchestrator.log.schema import VERDICTS, RunSummary, ScenarioSummary, WorkflowEvent

    proof = {"kind": "not_stabilizable", "reason": "no gains make it Hurwitz"}
    certified = ScenarioSummary(id="I", controller="P", verdict="unreachable", certificate=proof)
    searched = ScenarioSummary(id="I", controller="PI", verdict="unreachable")
    bounded = ScenarioSummary(id="II", controller="PI", verdict="unreachable",
                              limit={"proof": "certified lower bound 0.95 ..."})  # fmt: skip
    assert (certified.verdict, searched.verdict, bounded.verdict) == (
        "infeasible", "not met", "infeasible")  # fmt: skip
    summary = RunSummary(plant="dc_motor", model="builtin", success=False,
                         designs=[certified, searched],
                         verdicts={"P": {"I": "unreachable"}, "PI": {"I": "unreachable"}})
    assert summary.verdicts == {"P": {"I": "infeasible"}, "PI": {"I": "not met"}}
    event = WorkflowEvent(event="scenario_verdict", verdict="unreachable", certificate=proof)
    assert event.verdict == "infeasible"
    assert WorkflowEvent(event="scenario_verdict", verdict="unreachable").verdict == "not met"
    task = TaskOutcome(model="builtin", file="f", id=0, trial=0, category="c", controller=None,
                       success=False, verdict="unreachable", metrics={}, iterations=3)
    assert task.verdict == "not met"
    assert {"met", "infeasible", "not met", "not converged", "rejected"} == set(VERDICTS)
