"""Sweeps: concurrent (model, seed) runs, a failing model that does not stop the others,
resume after a real kill -9, bit-for-bit replay without network, and the report."""

from __future__ import annotations

import asyncio
import json
import signal
import subprocess
import sys
import textwrap

import pytest

from orchestrator import RunConfig, read_log, run_ladder
from orchestrator.llm.scripted import ScriptedEndpoint
from orchestrator.paper.sweep import SweepConfig, run_sweep


def _models_file(tmp_path, good_url: str, bad_url: str) -> str:
    path = tmp_path / "models.yaml"
    entry = textwrap.indent(
        textwrap.dedent("""\
          {name}:
            base_url: {url}
            model: scripted
            api_key_env: ACJAX_TEST_KEY
            response_format: json_schema
            timeout_s: 2
            max_retries: 1
            price_in_per_mtok: 1.0
            price_out_per_mtok: 2.0
        """),
        "  ",
    )
    path.write_text(
        "models:\n"
        + entry.format(name="good", url=good_url)
        + entry.format(name="other", url=good_url)
        + entry.format(name="bad", url=bad_url)
    )
    return str(path)


def _sweep(tmp_path, out, models, models_file, replay=None):
    run = RunConfig(
        plant="dc_motor",
        controllers=["P"],
        scenarios=["I"],
        models_file=models_file,
        max_iterations=3,
        min_iterations=1,
        max_reconsiderations=0,
        samples=6,
    )
    config = SweepConfig(run=run, models=models, seeds=2, out=str(out), replay=replay)
    return asyncio.run(run_sweep(config, show_progress=False))


def test_offload_runs_at_most_two_simulations_at_once():
    import threading

    from orchestrator.agents.offload import SIMULATION_WORKERS, simulate_off_loop

    lock = threading.Lock()
    running, peak = [0], [0]
    # every simulation waits for a partner: one worker alone would break the barrier
    together = threading.Barrier(SIMULATION_WORKERS, timeout=60)

    def work(i: int) -> int:
        with lock:
            running[0] += 1
            peak[0] = max(peak[0], running[0])
        together.wait()
        with lock:
            running[0] -= 1
        return i

    async def main() -> list[int]:
        n = 3 * SIMULATION_WORKERS
        return list(await asyncio.gather(*(simulate_off_loop(work, i) for i in range(n))))

    assert asyncio.run(main()) == list(range(3 * SIMULATION_WORKERS))
    assert peak[0] == SIMULATION_WORKERS


def test_study_store_keeps_every_change_and_reads_back_after_a_cut_line(tmp_path):
    """The manifest always equals the data once saved (also after an entry is replaced and
    for a store read back from disk), tasks.jsonl keeps every change and a line cut by a
    crash is skipped, and no temporary file is left beside them."""
    from orchestrator.studies.driver import RESULTS, Run, StudyStore, read_entries

    def run(model: str, seed: int) -> Run:
        return Run(key=f"{model}/seed{seed}", model=model, mcap=f"{model}{seed}.mcap",
                   work=lambda *a: None, labels={"seed": seed})  # fmt: skip

    store = StudyStore(tmp_path, {"kind": "sweep"})
    store.set(run("a", 0), "running")
    store.set(run("b", 1), "running")
    store.set(run("a", 0), "done", result={"cost_usd": 0.5})
    store.save()
    on_disk = json.loads((tmp_path / "manifest.json").read_text())
    assert on_disk == json.loads(json.dumps(store.manifest))
    assert on_disk["runs"]["a/seed0"]["status"] == "done"
    assert on_disk["runs"]["b/seed1"]["status"] == "running"
    store.close()
    with open(tmp_path / RESULTS, "a") as f:
        f.write('{"key": "b/seed1", "status": "do')  # a crash mid-line
    again = StudyStore(tmp_path, {"kind": "sweep"})
    assert again.entries["b/seed1"]["status"] == "running"
    again.set(run("b", 1), "failed", error="HTTP 402")
    again.close()
    on_disk = json.loads((tmp_path / "manifest.json").read_text())
    assert on_disk["runs"]["a/seed0"]["result"] == {"cost_usd": 0.5}
    assert on_disk["runs"]["b/seed1"] == {
        "model": "b", "seed": 1, "status": "failed", "mcap": "b1.mcap", "error": "HTTP 402"
    }  # fmt: skip
    assert read_entries(tmp_path)["b/seed1"]["status"] == "failed"
    assert not list(tmp_path.glob("*.tmp"))


def test_llm_sweep_failing_model_replay_and_report(tmp_path, monkeypatch):
    monkeypatch.setenv("ACJAX_TEST_KEY", "sk-test-sweep")
    out = tmp_path / "sweep"
    refusing = ScriptedEndpoint(faults={i: "401" for i in range(1, 50)})
    with ScriptedEndpoint() as good, refusing as bad:
        models_file = _models_file(tmp_path, good.base_url, bad.base_url)
        data = _sweep(tmp_path, out, ["good", "other", "bad"], models_file)
        sent = [r["seed"] for r in good.requests]
    runs = data.runs
    # each run sends its own seed through the one client its model shares: as many requests
    # carry seed s as the runs of seed s made calls
    for seed in (0, 1):
        calls = sum(runs[f"{m}/seed{seed}"].result["agent_calls"] for m in ("good", "other"))
        assert sent.count(seed) == calls > 0
    assert len(sent) == len(good.requests)
    assert {k: v.status for k, v in runs.items()} == {
        "good/seed0": "done",
        "good/seed1": "done",
        "other/seed0": "done",
        "other/seed1": "done",
        "bad/seed0": "failed",
        "bad/seed1": "failed",
    }
    assert (
        "HTTP 401" in runs["bad/seed0"].error and "ACJAX_TEST_KEY" in runs["bad/seed0"].error
    )
    # replay with no server at all: same trajectories, same tables
    replayed = tmp_path / "replayed"
    data2 = _sweep(tmp_path, replayed, ["good", "other"], models_file, replay=str(out))
    for key in ("good/seed0", "good/seed1", "other/seed0", "other/seed1"):
        a = data.runs[key].result
        b = data2.runs[key].result
        assert b["replayed_answers"] == a["agent_calls"]
        strip = {"wall_s", "mcap", "replayed_answers"}
        assert {k: v for k, v in a.items() if k not in strip} == {
            k: v for k, v in b.items() if k not in strip
        }
        recorded = [m.data for m in read_log(out / f"{key}.mcap")[0] if m.topic == "/eval/proposal"]
        again = [
            m.data for m in read_log(replayed / f"{key}.mcap")[0] if m.topic == "/eval/proposal"
        ]
        assert [p["metrics"] for p in recorded] == [p["metrics"] for p in again]
    from orchestrator.studies.report import write_report

    ra = write_report(out, tmp_path / "ra")
    write_report(replayed, tmp_path / "rb")
    assert (tmp_path / "ra" / "table4.csv").read_text().splitlines()[1:3] == (
        tmp_path / "rb" / "table4.csv"
    ).read_text().splitlines()[1:3]
    assert ra["figure_params"].read_bytes()[:4] == b"\x89PNG"
    md = ra["markdown"].read_text()
    assert "| good |" in md and "| bad |" in md


def test_replay_of_a_request_not_recorded_is_an_error(tmp_path):
    from orchestrator import RunConfig, run_ladder
    from orchestrator.agents.runner import ReplayError

    run = tmp_path / "a.mcap"
    asyncio.run(
        run_ladder(
            RunConfig(
                plant="dc_motor",
                controllers=["P"],
                scenarios=["I"],
                max_iterations=2,
                max_reconsiderations=0,
                samples=4,
                out=str(run),
            )
        )
    )
    try:  # another seed changes the simulated metrics, so the prompts differ
        asyncio.run(
            run_ladder(
                RunConfig(
                    plant="dc_motor",
                    controllers=["P"],
                    scenarios=["I"],
                    max_iterations=2,
                    max_reconsiderations=0,
                    samples=5,
                    out=str(tmp_path / "b.mcap"),
                ),
                replay=run,
            )
        )
    except ReplayError as exc:
        assert "a.mcap" in str(exc) and "critic at iteration 1" in str(exc)
    else:
        raise AssertionError("expected a ReplayError")


#: Iterations of each run (no early stop); the scripted model holds every Critic request
#: from iteration :data:`HELD_FROM` on until the test lets it go, so the kill lands mid-run
#: on any machine (a poll of the log raced a fast machine's runs to their end).
KILL_TEST_ITERATIONS = 5
HELD_FROM = 3


def test_sweep_resumes_after_kill_9(tmp_path):
    import threading

    from orchestrator.llm.scripted import _iteration
    from orchestrator.studies.driver import read_entries

    held, release = threading.Event(), threading.Event()

    def hold(role: str, body: dict, answer: dict) -> dict:
        if role == "critic" and _iteration(body["messages"][1]["content"]) >= HELD_FROM:
            held.set()
            release.wait(timeout=300)
        return answer

    out = tmp_path / "resume"
    with ScriptedEndpoint(respond=hold) as server:
        models = tmp_path / "models.yaml"
        models.write_text(
            textwrap.dedent(f"""\
            models:
              scripted:
                base_url: {server.base_url}
                model: scripted
                response_format: json_schema
                timeout_s: 300
                max_retries: 0
            """)
        )
        cmd = [
            sys.executable, "-m", "acjax.cli", "sweep",
            "--plant", "dc_motor", "--controllers", "P", "--scenarios", "I",
            "--models", "scripted", "--models-file", str(models), "--seeds", "2",
            "--min-iterations", str(KILL_TEST_ITERATIONS),
            "--max-iterations", str(KILL_TEST_ITERATIONS),
            "--max-reconsiderations", "0", "--samples", "6",
            "--no-limit",  # what is resumed is the search, not the limit
            "--out", str(out), "--quiet",
        ]  # fmt: skip
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        assert held.wait(timeout=180), "the sweep never reached the held request"
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        release.set()  # from here on every request is answered at once
        target = out / "scripted" / "seed0.mcap"
        # the manifest is rewritten every few seconds; tasks.jsonl has every change at once
        entries = read_entries(out)
        assert any(r["status"] == "running" for r in entries.values()), entries
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        manifest = json.loads((out / "manifest.json").read_text())
        assert all(r["status"] == "done" for r in manifest["runs"].values())
        resumed = manifest["runs"]["scripted/seed0"]["result"]
        assert resumed["replayed_answers"] > 0
        messages, complete = read_log(target)
        proposals = sum(m.topic == "/eval/proposal" for m in messages)
        assert complete and proposals == KILL_TEST_ITERATIONS
        # an uninterrupted run of the same seed gives the same result
        fresh = tmp_path / "fresh"
        alone = [*cmd[:-3], "--out", str(fresh), "--quiet"]
        alone[alone.index("--seeds") + 1] = "1"  # seed 0 alone draws what it drew beside seed 1
        subprocess.run(alone, check=True, timeout=300, capture_output=True)
    other = json.loads((fresh / "manifest.json").read_text())["runs"]["scripted/seed0"]["result"]
    assert other["scenarios"] == resumed["scenarios"]


def test_every_run_of_a_sweep_takes_every_run_option(tmp_path):
    run = RunConfig(
        plant="ball_beam",
        controllers=["FSF"],
        profile="standard",
        scenario_source="agent",
        targets={"overshoot": 3.0},
        samples=7,
    )
    config = SweepConfig(run=run, models=["a", "b"], seeds=2, out=str(tmp_path))
    one = config.run_config("b", 1)
    assert (one.model, one.seed, one.out) == ("b", 1, str(tmp_path / "b" / "seed1.mcap"))
    assert (one.profile, one.scenario_source, one.targets, one.samples) == (
        "standard", "agent", {"overshoot": 3.0}, 7
    )  # fmt: skip
    assert run.model == "builtin" and run.out is None  # the study's own config is untouched


def test_a_rerun_of_another_study_into_the_same_folder_is_refused_or_started_afresh(
    tmp_path, capsys
):
    from acjax.cli import main

    out = tmp_path / "mix"
    common = ["--models", "builtin", "--seeds", "1", "--scenarios", "I", "--samples", "4",
              "--max-iterations", "2", "--min-iterations", "1", "--max-reconsiderations", "0",
              "--no-limit", "--quiet", "--out", str(out)]  # fmt: skip
    dc = ["sweep", "--plant", "dc_motor", "--controllers", "P", *common]
    ip = ["sweep", "--plant", "inverted_pendulum", "--controllers", "FSF", *common]
    assert main(dc) == 0
    first = json.loads((out / "manifest.json").read_text())
    assert first["definition"]["plant"] == "dc_motor"
    capsys.readouterr()
    assert main(dc) == 0  # the same study resumes: nothing is redone
    assert "1 runs done" in capsys.readouterr().out
    first = json.loads((out / "manifest.json").read_text())
    assert main(ip) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--fresh" in err
    assert '"dc_motor" -> "inverted_pendulum"' in err and '["P"] -> ["FSF"]' in err
    assert json.loads((out / "manifest.json").read_text()) == first  # untouched
    assert main([*ip, "--fresh"]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    (entry,) = manifest["runs"].values()
    assert entry["result"]["plant"] == "inverted_pendulum"
    (aside,) = tmp_path.glob("mix.old-*")  # the old results moved aside, not deleted
    assert json.loads((aside / "manifest.json").read_text()) == first
    assert (aside / "builtin" / "seed0.mcap").exists()


def test_a_sweep_computes_each_distinct_limit_once_and_every_run_gets_its_own(tmp_path):
    run = RunConfig(plant="dc_motor", controllers=["P"], scenarios=["I", "II"], samples=8,
                    max_iterations=2, min_iterations=1, max_reconsiderations=0)  # fmt: skip
    config = SweepConfig(run=run, models=["builtin"], seeds=2, out=str(tmp_path / "s"))
    data = asyncio.run(run_sweep(config, show_progress=False))
    shared = tmp_path / "s" / "shared"
    # scenario I draws the same numbers for every seed (one limit), II does not (two); the
    # motor is affine: each limit is its program's optimum, beside its bound
    assert len(list(shared.glob("optimum-*.npz"))) == 3
    assert len(list(shared.glob("bound-*.bound.npz"))) == 3
    assert len(list(shared.glob("lqr-*.json"))) == 3
    for seed in (0, 1):
        alone = RunConfig(**{**run.__dict__, "seed": seed, "out": str(tmp_path / f"{seed}.mcap"),
                             "shared_dir": str(tmp_path / f"alone{seed}")})  # fmt: skip
        summary = asyncio.run(run_ladder(alone))
        result = data.runs[f"builtin/seed{seed}"].result
        theirs_all = json.loads(summary.model_dump_json())["scenarios"]
        for mine, theirs in zip(result["scenarios"], theirs_all, strict=True):
            assert mine["limit"] == theirs["limit"] and mine["limit"] is not None
            assert mine["reference"] == theirs["reference"]


def test_an_older_manifest_reads_as_a_study_result_and_its_study_still_resumes(tmp_path):
    from orchestrator.studies.driver import StudyResult, definition_changes

    old = {  # as an earlier version wrote it: no definition, a summary with targets_met
        "study": {"kind": "sweep", "models": ["builtin"], "seeds": 1, "plant": "dc_motor",
                  "controllers": ["P"], "samples": 4, "models_file": None},
        "runs": {"builtin/seed0": {"model": "builtin", "seed": 0, "status": "done",
                                   "mcap": "x.mcap", "result": {"scenarios": [
                                       {"id": "I", "targets_met": False}]}}},
        "last_run": {"wall_s": 1.5, "model_errors": {}},
    }  # fmt: skip
    (tmp_path / "manifest.json").write_text(json.dumps(old))
    result = StudyResult.model_validate(old)
    assert result.definition is None and result.wall_s == 1.5
    assert result.runs["builtin/seed0"].seed == 0 and result.done()
    same = {"kind": "sweep", "plant": "dc_motor", "controllers": ["P"], "samples": 4,
            "limit": True}  # a field the old study did not record is not compared
    assert definition_changes(tmp_path, same) == []
    assert definition_changes(tmp_path, {**same, "samples": 8}) == ["samples: 4 -> 8"]


def test_workflow_events_are_their_kinds_and_older_logs_stay_readable():
    import pydantic

    from orchestrator.log.schema import WorkflowEvent

    assert WorkflowEvent.model_validate({"event": "spec_tightened"}).event == "spec_tightened"
    assert WorkflowEvent.model_validate({"event": "scenario_success"})  # written by older logs
    with pytest.raises(pydantic.ValidationError):
        WorkflowEvent(event="no_such_event")
