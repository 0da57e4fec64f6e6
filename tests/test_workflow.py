"""Full runs of the workflow: builtin agents reach the paper's regions; an LLM run through a
real scripted server survives every fault, counts it, and loses nothing in the MCAP log."""

from __future__ import annotations

import asyncio
import subprocess
import sys
import textwrap

import pytest

from orchestrator import RunConfig, read_log, run_ladder
from orchestrator.llm.scripted import ScriptedEndpoint

SECRET = "sk-test-SECRET-456"


def test_builtin_dc_motor_p_does_not_meet_the_target(tmp_path):
    """No P gain meets MSE <= 0.9 with Ts <= 3 s (the paper's best, Kp = 12.75, misses both):
    the run says so, with the closest design and what it misses."""
    out = tmp_path / "dc.mcap"
    config = RunConfig(
        plant="dc_motor", controllers=["P"], scenarios=["I"], out=str(out), max_reconsiderations=2
    )
    summary = asyncio.run(run_ladder(config))
    best = summary.scenarios[0]
    assert best.verdict == "not met" and not summary.success
    assert "mse" in {m["metric"] for m in best.misses}
    assert 0.90 < best.best_metrics["mse"] < 0.94
    assert summary.model.startswith("builtin") and summary.llm_calls == 0
    messages, complete = read_log(out)
    assert complete
    proposals = [m.data for m in messages if m.topic == "/eval/proposal"]
    assert len(proposals) == best.iterations  # every iteration is in the log
    calls = [m.data for m in messages if m.topic == "/agent/call"]
    assert {c["role"] for c in calls} == {"selector", "actor", "critic", "terminator", "juror"}
    assert any(m.topic == "/eval/trajectory" for m in messages)


def _models_file(tmp_path, url: str, **extra) -> str:
    lines = "".join(f"    {k}: {v}\n" for k, v in extra.items())
    path = tmp_path / "models.yaml"
    path.write_text(
        textwrap.dedent(f"""\
        models:
          scripted:
            base_url: {url}
            model: scripted-model
            api_key_env: ACJAX_TEST_KEY
            response_format: json_schema
            timeout_s: 1.5
            max_retries: 3
            price_in_per_mtok: 1.0
            price_out_per_mtok: 1.0
        """)
        + lines
    )
    return str(path)


def _llm_run(tmp_path, faults: dict[int, str], monkeypatch, **config_kw):
    monkeypatch.setenv("ACJAX_TEST_KEY", SECRET)
    out = tmp_path / "llm.mcap"
    with ScriptedEndpoint(faults=faults, stall_s=3.0) as server:
        config = RunConfig(
            plant="dc_motor",
            model="scripted",
            models_file=_models_file(tmp_path, server.base_url),
            controllers=["P"],
            scenarios=["I"],
            max_iterations=3,
            min_iterations=1,
            max_reconsiderations=0,
            samples=8,
            out=str(out),
            **config_kw,
        )
        summary = asyncio.run(run_ladder(config))
    messages, complete = read_log(out)
    assert complete
    assert SECRET.encode() not in out.read_bytes()
    proposals = [m.data for m in messages if m.topic == "/eval/proposal"]
    assert len(proposals) == 3  # every iteration was evaluated and logged
    return summary, messages, server


# request 1 is the Selector, 2 the first Actor, 3 the Critic, 4 the Terminator, 5 the next Actor
@pytest.mark.parametrize(
    ("faults", "retries", "repairs"),
    [
        ({2: "429"}, 1, 0),
        ({2: "500"}, 1, 0),
        ({2: "stall"}, 1, 0),
        ({2: "drop"}, 1, 0),
        ({2: "text"}, 0, 1),
        ({2: "missing"}, 0, 1),
        ({2: "nan"}, 0, 1),
        ({3: "missing"}, 0, 1),
    ],
)
def test_faults_are_survived_and_counted(tmp_path, monkeypatch, faults, retries, repairs):
    summary, messages, _ = _llm_run(tmp_path, faults, monkeypatch)
    assert summary.retries == retries
    assert summary.repairs == repairs
    assert summary.prompt_tokens > 0 and summary.cost_usd > 0
    calls = [m.data for m in messages if m.topic == "/agent/call"]
    if repairs:
        repaired = [c for c in calls if c["repairs"]]
        assert len(repaired) == 1 and repaired[0]["fallback"] is None
        assert len(repaired[0]["attempts"]) == 2  # the bad answer and the re-asked one


def test_the_run_seed_travels_with_every_request(tmp_path, monkeypatch):
    summary, _, server = _llm_run(tmp_path, {}, monkeypatch, seed=7)
    assert len(server.requests) == summary.agent_calls
    assert {r.get("seed") for r in server.requests} == {7}


def test_out_of_range_every_time_is_clipped(tmp_path, monkeypatch):
    # the first Actor call and both of its re-asks answer out of range -> clipped
    summary, messages, _ = _llm_run(
        tmp_path, {2: "out_of_range", 3: "out_of_range", 4: "out_of_range"}, monkeypatch
    )
    actor = next(m.data for m in messages if m.topic == "/agent/call" and m.data["role"] == "actor")
    assert actor["fallback"] and actor["parsed"] == {"Kp": 60.0}  # clipped to the range top
    assert summary.repairs == 3


def test_bad_key_stops_the_run_with_a_clear_error(tmp_path, monkeypatch):
    from orchestrator import AuthenticationError

    with pytest.raises(AuthenticationError, match=r"\$ACJAX_TEST_KEY"):
        _llm_run(tmp_path, {1: "401"}, monkeypatch)


def test_cli_run_json_and_log_show(tmp_path):
    out = tmp_path / "cli.mcap"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "acjax.cli",
            "run",
            "--plant",
            "dc_motor",
            "--controllers",
            "P",
            "--scenarios",
            "I",
            "--max-iterations",
            "6",
            "--max-reconsiderations",
            "0",
            "--samples",
            "10",
            "--out",
            str(out),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    import json

    summary = json.loads(proc.stdout)
    assert set(summary) >= {
        "plant",
        "model",
        "scenarios",
        "llm_calls",
        "prompt_tokens",
        "completion_tokens",
        "cost_usd",
        "repairs",
        "retries",
        "mcap",
    }
    assert summary["scenarios"][0]["iterations"] == 6
    show = subprocess.run(
        [sys.executable, "-m", "acjax.cli", "log", "show", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert show.returncode == 0
    assert show.stdout.count("| Type:P | Kp:") == 6 and "=== FINAL REPORT ===" in show.stdout
    actor = subprocess.run(
        [sys.executable, "-m", "acjax.cli", "log", "show", str(out), "--role", "actor"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert actor.stdout.count("--- ACTOR") == 6 and "--- CRITIC" not in actor.stdout


def test_killed_run_leaves_a_readable_log(tmp_path):
    """A real SIGKILL mid-run: the unfinished file is recovered up to the last message."""
    out = tmp_path / "killed.mcap"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "acjax.cli",
            "run",
            "--plant",
            "dc_motor",
            "--controllers",
            "P",
            "--scenarios",
            "I",
            "--samples",
            "10",
            "--out",
            str(out),
            "--quiet",
        ],
    )
    import time

    from orchestrator.log.mcap import LogError

    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        try:  # the file may be missing, or just created and still empty
            messages, _ = read_log(out)
        except LogError:
            messages = []
        if sum(m.topic == "/eval/proposal" for m in messages) >= 3:
            break
        time.sleep(0.2)
    proc.kill()
    proc.wait()
    messages, complete = read_log(out)
    assert not complete
    assert sum(m.topic == "/eval/proposal" for m in messages) >= 3
    assert messages[0].topic == "/run/config"


def test_models_file_errors_name_file_and_key(tmp_path):
    from orchestrator import ModelsFileError, load_models
    from orchestrator.llm import get_model

    assert {
        "deepseek-v3",
        "gpt-4o-mini",
        "gemma2-27b",
        "llama-4-17b",
        "deepseek-r1-70b",
        "ollama-llama3",
        "llama-cpp-local",
    } <= set(load_models())
    bad = tmp_path / "m.yaml"
    bad.write_text("models:\n  x:\n    base_url: http://h\n    model: m\n    api_key: sk-1\n")
    with pytest.raises(ModelsFileError, match=r"m.yaml: key models.x.api_key"):
        load_models(bad)
    bad.write_text(
        "models:\n  x:\n    base_url: http://h\n    model: m\n    response_format: xml\n"
    )
    with pytest.raises(ModelsFileError, match="response_format"):
        load_models(bad)
    with pytest.raises(ModelsFileError, match="unknown model 'nope'; valid: builtin, deepseek"):
        get_model("nope")


def test_models_file_is_read_again_after_it_changes(tmp_path):
    """Parsed models files are cached per version (path, mtime, size): an edit is seen."""
    import os

    from orchestrator.llm import get_model

    path = tmp_path / "m.yaml"
    path.write_text("models:\n  x:\n    base_url: http://h\n    model: first\n")
    assert get_model("x", path).model == "first"
    assert get_model("x", path) is get_model("x", path)  # parsed once
    path.write_text("models:\n  x:\n    base_url: http://h\n    model: second-one\n")
    assert get_model("x", path).model == "second-one"
    stat = path.stat()
    path.write_text("models:\n  x:\n    base_url: http://h\n    model: third-one\n")
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000_000))
    assert get_model("x", path).model == "third-one"  # same size, new mtime


def test_missing_api_key_is_a_clear_error(tmp_path, monkeypatch):
    import acjax

    monkeypatch.delenv("DEEPSEEK_API_KEY", raising=False)
    with pytest.raises(acjax.ConfigError, match=r"set \$DEEPSEEK_API_KEY"):
        asyncio.run(
            run_ladder(
                RunConfig(plant="dc_motor", model="deepseek-v3", out=str(tmp_path / "x.mcap"))
            )
        )


def test_a_terminator_claiming_success_is_recorded_as_a_claim(tmp_path, monkeypatch):
    """The scripted Terminator declares success at every iteration; the spec (unreachable
    for P) is judged by code: success is false, the claim is kept beside it."""
    monkeypatch.setenv("ACJAX_TEST_KEY", SECRET)
    claim = {"decision": "TERMINATE_SUCCESS", "reasoning": "all targets met", "recommendations": ""}
    with ScriptedEndpoint(answers={"terminator": claim}) as server:
        config = RunConfig(
            plant="dc_motor", model="scripted", models_file=_models_file(tmp_path, server.base_url),
            controllers=["P"], scenarios=["I"], max_iterations=3, min_iterations=1,
            max_reconsiderations=0, samples=8, out=str(tmp_path / "claim.mcap"),
        )  # fmt: skip
        summary = asyncio.run(run_ladder(config))
    (s,) = summary.scenarios
    assert s.declared_success and not s.success and not summary.success
    assert s.verdict in ("not met", "not converged") and s.misses
