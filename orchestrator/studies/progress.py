"""The one progress reporter of a study: per model, runs done and failed, iterations, tokens,
cost and errors, a line each on stderr every ``PROGRESS_INTERVAL_S`` and at the end."""

from __future__ import annotations

import asyncio
import sys
from dataclasses import dataclass, field
from typing import TextIO

from orchestrator.log.records import Usage

PROGRESS_INTERVAL_S = 2.0
BAR_WIDTH = 20


@dataclass
class ModelProgress:
    runs: int
    done: int = 0
    failed: int = 0
    iterations: int = 0
    usage: Usage = field(default_factory=Usage)

    def line(self, name: str) -> str:
        ended = self.done + self.failed
        filled = int(BAR_WIDTH * ended / max(self.runs, 1))
        bar = "#" * filled + "." * (BAR_WIDTH - filled)
        u = self.usage
        return (
            f"{name:>16} [{bar}] {ended}/{self.runs} runs ({self.failed} failed) | "
            f"{self.iterations} it | {u.tokens} tok | ${u.cost_usd:.4f} | {u.errors} errors"
        )


class Progress:
    """Counts runs as they end (``finished``, ``failed``) and prints each model's line."""

    def __init__(self, runs_per_model: dict[str, int], *, stream: TextIO | None = None) -> None:
        self.models = {m: ModelProgress(runs=n) for m, n in runs_per_model.items()}
        self.stream = stream or sys.stderr
        self._task: asyncio.Task | None = None

    def finished(self, model: str, result: dict | None) -> None:
        p = self.models[model]
        p.done += 1
        if result:
            p.iterations += int(result.get("iterations", 0))
            p.usage = p.usage + Usage.of(result)

    def failed(self, model: str, reason: str) -> None:
        self.models[model].failed += 1
        self.models[model].usage.errors += 1
        self.stream.write(f"failed: {reason}\n")

    def show(self) -> None:
        self.stream.write("\n".join(p.line(m) for m, p in self.models.items()) + "\n")
        self.stream.flush()

    async def _every(self) -> None:
        while True:
            await asyncio.sleep(PROGRESS_INTERVAL_S)
            self.show()

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._every())

    def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
        self.show()
