"""``acjax sweep``: every (model, seed) run of a study concurrently in one asyncio loop, one
MCAP per run, a manifest, resume after a crash, replay without network, live progress."""

from __future__ import annotations

import asyncio
import dataclasses
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from orchestrator._errors import LLMError
from orchestrator._executors import ExecutorOptions, make_executor
from orchestrator._workflow import RunConfig

MANIFEST = "manifest.json"
DEFAULT_CONCURRENCY_PER_MODEL = 8
PROGRESS_INTERVAL_S = 2.0


@dataclass
class ModelProgress:
    runs: int
    done: int = 0
    failed: int = 0
    iterations: int = 0
    tokens: int = 0
    cost_usd: float = 0.0
    errors: int = 0

    def line(self, name: str) -> str:
        width = 20
        filled = int(width * (self.done + self.failed) / max(self.runs, 1))
        bar = "#" * filled + "." * (width - filled)
        return (
            f"{name:>16} [{bar}] {self.done + self.failed}/{self.runs} runs "
            f"({self.failed} failed) | {self.iterations} it | {self.tokens} tok | "
            f"${self.cost_usd:.4f} | {self.errors} errors"
        )


@dataclass
class SweepConfig:
    """A study: ``run`` (every option of a design run) for each model and seed; each run's
    model, seed and log path are set by the sweep."""

    run: RunConfig
    models: list[str]
    seeds: int = 10
    out: str = "sweeps/run"
    concurrency_per_model: int = DEFAULT_CONCURRENCY_PER_MODEL
    replay: str | None = None
    executor: ExecutorOptions | None = None  #: None: local

    def run_config(self, model: str, seed: int) -> RunConfig:
        out = str(run_path(self.out, model, seed))
        return dataclasses.replace(self.run, model=model, seed=seed, out=out)


def run_path(out: str | Path, model: str, seed: int) -> Path:
    return Path(out) / model / f"seed{seed}.mcap"


class Manifest:
    """``manifest.json``: the study and each run's status, rewritten atomically."""

    def __init__(self, path: Path, data: dict) -> None:
        self.path = path
        self.data = data

    @classmethod
    def load_or_create(cls, out: Path, config: SweepConfig) -> Manifest:
        path = out / MANIFEST
        run = config.run.public()
        study = {"models": config.models, "seeds": config.seeds} | {
            k: v for k, v in run.items() if k not in ("model", "seed", "out")
        }
        if path.exists():
            data = json.loads(path.read_text())
            data["study"] = study
        else:
            data = {"study": study, "runs": {}}
        return cls(path, data)

    def key(self, model: str, seed: int) -> str:
        return f"{model}/seed{seed}"

    def get(self, model: str, seed: int) -> dict:
        return self.data["runs"].get(self.key(model, seed), {})

    def set(self, model: str, seed: int, **entry) -> None:
        key = self.key(model, seed)
        self.data["runs"][key] = {"model": model, "seed": seed, **entry}
        self.save()

    def save(self) -> None:
        """Write atomically (a temporary file, then a rename): a crash leaves the old
        manifest or the new one, never half of one."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.data, indent=2, default=str) + "\n")
        os.replace(tmp, self.path)


async def run_sweep(config: SweepConfig, *, transport=None, show_progress: bool = True) -> dict:
    """Run (or resume, or replay) every (model, seed); returns the manifest data."""
    from orchestrator._models import load_models

    known = {"builtin", *load_models(config.run.models_file)}  # a bad models file fails here
    unknown = [m for m in config.models if m not in known]
    if unknown:
        raise ValueError(f"unknown model {unknown[0]!r}; valid: {', '.join(sorted(known))}")
    out = Path(config.out)
    manifest = Manifest.load_or_create(out, config)
    manifest.save()
    progress = {m: ModelProgress(runs=config.seeds) for m in config.models}
    executor = make_executor(config.executor, models_file=config.run.models_file,
                             transport=transport)  # fmt: skip
    semaphores = {m: asyncio.Semaphore(config.concurrency_per_model) for m in config.models}
    model_errors: dict[str, str] = {}

    async def one(model: str, seed: int) -> None:
        p = progress[model]
        previous = manifest.get(model, seed)
        if previous.get("status") == "done" and not config.replay:
            p.done += 1
            s = previous.get("summary", {})
            p.iterations += sum(x.get("iterations", 0) for x in s.get("scenarios", []))
            p.tokens += s.get("prompt_tokens", 0) + s.get("completion_tokens", 0)
            p.cost_usd += s.get("cost_usd", 0.0)
            return
        async with semaphores[model]:
            run_config = config.run_config(model, seed)
            replay = str(run_path(config.replay, model, seed)) if config.replay else None
            if replay:
                run_config.out = str(run_path(out, model, seed))
            manifest.set(model, seed, status="running", mcap=run_config.out, started=time.time())
            try:
                if model in model_errors:
                    raise RuntimeError(model_errors[model])
                summary = await executor.run_design(run_config, replay=replay)
            except (LLMError, Exception) as exc:  # a failed run never stops the others
                reason = f"{type(exc).__name__}: {exc}"
                if isinstance(exc, LLMError) and getattr(exc, "status_code", 0) in (401, 402, 403):
                    model_errors.setdefault(model, reason)
                p.failed += 1
                p.errors += 1
                manifest.set(model, seed, status="failed", mcap=run_config.out, error=reason)
                return
            p.done += 1
            p.iterations += sum(s["iterations"] for s in summary["scenarios"])
            p.tokens += summary["prompt_tokens"] + summary["completion_tokens"]
            p.cost_usd += summary["cost_usd"]
            p.errors += summary["errors"]
            manifest.set(model, seed, status="done", mcap=run_config.out, summary=summary)

    async def show(stop: asyncio.Event) -> None:
        tty = sys.stderr.isatty()
        while not stop.is_set():
            await asyncio.sleep(PROGRESS_INTERVAL_S)
            lines = [progress[m].line(m) for m in config.models]
            if tty:
                sys.stderr.write(f"\x1b[{len(lines)}A" if show.drawn else "")
            sys.stderr.write("\n".join(lines) + "\n")
            sys.stderr.flush()
            show.drawn = tty

    show.drawn = False
    stop = asyncio.Event()
    started = time.monotonic()
    watchers = []
    if show_progress:
        watchers.append(asyncio.create_task(show(stop)))
    try:
        await asyncio.gather(*(one(m, s) for m in config.models for s in range(config.seeds)))
    finally:
        stop.set()
        for task in watchers:
            task.cancel()
        await executor.aclose()
    wall = time.monotonic() - started
    manifest.data["last_sweep"] = {
        "wall_s": round(wall, 3),
        "model_errors": model_errors,
        "replay": config.replay,
    }
    manifest.save()
    if show_progress:
        sys.stderr.write("\n".join(progress[m].line(m) for m in config.models) + "\n")
    return manifest.data
