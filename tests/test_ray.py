"""Sweeps and ControlEval studies on a real local Ray cluster (``ray start --head`` on
127.0.0.1, 2 CPUs) against the scripted OpenAI-compatible server: the same summaries as the
local executor, one model's concurrency limit held across workers, a failing model failing
only its runs, a worker killed mid-run retried and resumed, a driver killed and restarted.

Needs the [ray] extra (CI installs it); skipped with the reason when it is missing."""

from __future__ import annotations

import asyncio
import importlib.util
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from pathlib import Path

import pytest

from orchestrator import RunConfig, read_log
from orchestrator.controleval.study import ControlEvalConfig, run_controleval, task_outcomes
from orchestrator.llm.scripted import ScriptedEndpoint
from orchestrator.paper.sweep import SweepConfig, run_sweep
from orchestrator.studies.executors import ExecutorOptions

if importlib.util.find_spec("ray") is None:
    pytest.skip("the [ray] extra is not installed", allow_module_level=True)

#: Ray on 127.0.0.1 only: Ray maps --node-ip-address 127.0.0.1 to the machine's address
#: unless clusters beyond this machine are switched off like this; and a token of our own
#: (Ray requires one). Both are read when Ray is imported: the fixture sets them first.
RAY_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ray_processes() -> list[str]:
    out = subprocess.run(["ps", "-eo", "pid,args"], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if "gcs_server" in line or "raylet" in line]


@pytest.fixture(scope="module")
def cluster():
    assert not _ray_processes(), "a Ray cluster is already running on this machine"
    env = RAY_ENV | {"RAY_AUTH_TOKEN": secrets.token_hex(16)}
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    port = _free_port()
    temp = tempfile.mkdtemp(prefix="acjax-ray-")
    ray_bin = str(Path(sys.executable).with_name("ray"))
    subprocess.run(
        [ray_bin, "start", "--head", "--node-ip-address", "127.0.0.1", "--port", str(port),
         "--num-cpus", "2", "--include-dashboard", "false", "--disable-usage-stats",
         "--temp-dir", temp],
        check=True, capture_output=True, timeout=120,
    )  # fmt: skip
    address = f"127.0.0.1:{port}"
    try:
        yield address
    finally:
        if "ray" in sys.modules:
            sys.modules["ray"].shutdown()
        subprocess.run([ray_bin, "stop", "--force"], capture_output=True, timeout=120)
        deadline = time.monotonic() + 30
        while _ray_processes() and time.monotonic() < deadline:
            time.sleep(0.5)
        left = _ray_processes()
        shutil.rmtree(temp, ignore_errors=True)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        assert not left, f"Ray processes left behind: {left}"


def _models_file(tmp_path, good_url: str, bad_url: str) -> str:
    path = tmp_path / "models.yaml"
    entry = textwrap.dedent("""\
      {name}:
        base_url: {url}
        model: scripted
        response_format: json_schema
        max_concurrency: 2
        timeout_s: 5
        max_retries: 1
    """)
    path.write_text(
        "models:\n"
        + textwrap.indent(entry.format(name="scripted", url=good_url), "  ")
        + textwrap.indent(entry.format(name="bad", url=bad_url), "  ")
    )
    return str(path)


def _run(models_file: str, **overrides) -> RunConfig:
    options = {"max_iterations": 3, "min_iterations": 1, "max_reconsiderations": 0,
               "samples": 6} | overrides  # fmt: skip
    return RunConfig(plant="dc_motor", controllers=["P"], scenarios=["I"],
                     models_file=models_file, **options)  # fmt: skip


def _same(summary: dict) -> dict:
    """What must agree run for run between executors (not timings or paths)."""
    keep = ("success", "scenarios", "verdicts", "llm_calls", "agent_calls", "prompt_tokens",
            "completion_tokens", "repairs", "evaluations")  # fmt: skip
    return {k: summary[k] for k in keep}


def test_ray_sweep_matches_local_and_holds_each_model_limit(cluster, tmp_path):
    bad_faults = dict.fromkeys(range(1, 99), "401")
    on_ray = ExecutorOptions(kind="ray", address=cluster, results="driver", cpus_per_run=0.5)
    results = {}
    for name, executor in (("local", None), ("ray", on_ray)):
        with ScriptedEndpoint(latency_s=0.2) as good, ScriptedEndpoint(faults=bad_faults) as bad:
            models_file = _models_file(tmp_path, good.base_url, bad.base_url)
            config = SweepConfig(run=_run(models_file), models=["scripted", "builtin", "bad"],
                                 seeds=3, out=str(tmp_path / name), executor=executor)  # fmt: skip
            data = asyncio.run(run_sweep(config, show_progress=False))
            results[name] = (data.runs, good.peak_in_flight, _seeds_sent(good.requests))
    local, ray_runs = results["local"][0], results["ray"][0]
    # each run sends its own seed, on either executor: seeds 0, 1, 2, every request seeded
    assert results["local"][2] == results["ray"][2] == {0, 1, 2}
    statuses = {k: r.status for k, r in ray_runs.items()}
    assert statuses == {k: r.status for k, r in local.items()}
    for key, run in ray_runs.items():
        if key.startswith("bad/"):  # the failing endpoint fails only its own runs
            assert run.status == "failed" and "HTTP 401" in run.error
            continue
        assert run.status == "done"
        assert _same(run.result) == _same(local[key].result), key
        messages, complete = read_log(run.mcap)  # written by the driver from the worker
        assert complete and any(m.topic == "/eval/proposal" for m in messages)
    # three scripted runs at once on the cluster (0.5 CPU each); the permits actor lets two
    # requests be in flight, as max_concurrency says, across every worker
    assert results["ray"][1] == 2
    assert not list((tmp_path / "ray").rglob("*.part"))


def _seeds_sent(requests: list[dict]) -> set:
    assert all("seed" in r for r in requests)
    return {r["seed"] for r in requests}


def _kill_when(path: Path, proposals: int, title: str, killed: list) -> None:
    from orchestrator.log.mcap import LogError

    def logged() -> int:
        try:  # the file may be missing, or just created and still empty
            return sum(m.topic == "/eval/proposal" for m in read_log(path)[0])
        except LogError:
            return 0

    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if logged() >= proposals:
            out = subprocess.run(["ps", "-eo", "pid,args"], capture_output=True, text=True)
            pids = [int(line.split()[0]) for line in out.stdout.splitlines()
                    if line.split()[1:2] == [title]]  # fmt: skip
            if pids:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])
                return
        time.sleep(0.05)


def _sweep_killing_its_worker(cluster, out: Path, retries: int) -> tuple[dict, RunConfig]:
    """A one-run builtin sweep on Ray whose worker is killed once it has logged 2 proposals."""
    run = _run(None, max_iterations=8, min_iterations=8)
    executor = ExecutorOptions(kind="ray", address=cluster, results="shared", retries=retries)
    config = SweepConfig(run=run, models=["builtin"], seeds=1, out=str(out), executor=executor)
    killed: list[int] = []
    partial = out / "builtin" / "seed0.mcap.part"
    killer = threading.Thread(target=_kill_when, args=(partial, 2, "ray::_execute", killed))
    killer.start()
    data = asyncio.run(run_sweep(config, show_progress=False))
    killer.join()
    assert killed, "the worker was not found running"
    return data, run


def test_a_worker_killed_mid_run_is_retried_and_resumes(cluster, tmp_path):
    out = tmp_path / "killed"
    data, run = _sweep_killing_its_worker(cluster, out, retries=2)
    partial = out / "builtin" / "seed0.mcap.part"
    summary = data.runs["builtin/seed0"].result
    assert data.runs["builtin/seed0"].status == "done"
    assert summary["replayed_answers"] > 0  # resumed from the answers its first try recorded
    assert not partial.exists() and read_log(out / "builtin" / "seed0.mcap")[1]
    fresh = SweepConfig(run=run, models=["builtin"], seeds=1, out=str(tmp_path / "fresh"))
    other = asyncio.run(run_sweep(fresh, show_progress=False)).runs["builtin/seed0"]
    # the same designs as an uninterrupted run (the work counters include the lost attempt)
    for key in ("success", "scenarios", "verdicts"):
        assert other.result[key] == summary[key]


def test_the_driver_killed_and_restarted_redoes_no_finished_run(cluster, tmp_path):
    out = tmp_path / "driver"
    cmd = [sys.executable, "-m", "acjax.cli", "sweep", "--plant", "dc_motor", "--controllers",
           "P", "--scenarios", "I", "--models", "builtin", "--seeds", "3", "--samples", "6",
           "--max-iterations", "4", "--min-iterations", "4", "--max-reconsiderations", "0",
           "--executor", "ray", "--ray-address", cluster, "--out", str(out), "--quiet"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    manifest = out / "manifest.json"
    deadline = time.monotonic() + 180
    done: list[str] = []
    while time.monotonic() < deadline and not done:
        if manifest.exists():
            try:
                runs = json.loads(manifest.read_text())["runs"]
            except ValueError:
                runs = {}
            done = [k for k, r in runs.items() if r["status"] == "done"]
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert done
    first = done[0]
    mtime = (out / f"{first}.mcap").stat().st_mtime_ns
    finished = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert finished.returncode == 0, finished.stderr
    runs = json.loads(manifest.read_text())["runs"]
    assert all(r["status"] == "done" for r in runs.values())
    assert (out / f"{first}.mcap").stat().st_mtime_ns == mtime  # not redone


def test_controleval_on_ray_matches_local(cluster, tmp_path):
    folder = tmp_path / "ControlEval"
    folder.mkdir()
    extra = {"gain_margin_min": 2.0, "overshoot_max": 20.0, "scenario": "x", "metadata": ""}
    rows = [
        {"id": 0, "num": [19.95], "den": [1.0, 0.39], "phase_margin_min": 70.0,
         "settling_time_min": 0.005, "settling_time_max": 3.7, "steadystate_error_max": 1e-4},
        {"id": 5, "num": [16.9], "den": [1.0, -0.47, -23.4], "phase_margin_min": 55.0,
         "settling_time_min": 0.02, "settling_time_max": 0.9, "steadystate_error_max": 1e-4},
    ]  # fmt: skip
    (folder / "mixed_data.json").write_text(json.dumps([r | extra for r in rows]))
    outcomes = {}
    for name, executor in (("local", None), ("ray", ExecutorOptions(kind="ray", address=cluster))):
        config = ControlEvalConfig(paths=[str(folder)], out=str(tmp_path / name), executor=executor)
        result = asyncio.run(run_controleval(config, show_progress=False))
        outcomes[name] = {o.id: o for o in task_outcomes(result)}
    for i, o in outcomes["ray"].items():
        local = outcomes["local"][i]
        assert o.success and o.controller == local.controller and o.metrics == local.metrics
        assert read_log(o.mcap)[1] and Path(o.mcap).parent.parent.parent == tmp_path / "ray"


def test_a_run_whose_worker_dies_past_the_retries_is_marked_failed(cluster, tmp_path):
    out = tmp_path / "no-retries"
    data, _ = _sweep_killing_its_worker(cluster, out, retries=0)
    entry = data.runs["builtin/seed0"]
    assert entry.status == "failed"
    assert "worker process died on each of 1 tries" in entry.error
    assert not (out / "builtin" / "seed0.mcap").exists()  # no finished file pretended
