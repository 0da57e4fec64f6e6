"""The one progress display of a study (a sweep, a ControlEval study): a tqdm bar per model on
stderr, its runs done and failed, iterations, tokens, cost and errors beside it, refreshed
at most every ``PROGRESS_INTERVAL_S``; a failed run's reason printed above the bars."""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from typing import TextIO

from tqdm import tqdm

from orchestrator.log.schema import Usage

PROGRESS_INTERVAL_S = 2.0


@dataclass
class ModelProgress:
    bar: tqdm
    failed: int = 0
    iterations: int = 0
    usage: Usage = field(default_factory=Usage)

    def refresh(self, ended: int = 0) -> None:
        """The counts beside the bar, and ``ended`` more runs on it."""
        u = self.usage
        self.bar.set_postfix_str(
            f"{self.failed} failed | {self.iterations} it | {u.tokens} tok | "
            f"${u.cost_usd:.4f} | {u.errors} errors", refresh=False,
        )  # fmt: skip
        if ended:
            self.bar.update(ended)
        else:
            self.bar.refresh()


class Progress:
    """Counts runs as they end (``finished``, ``failed``) on each model's bar."""

    def __init__(self, runs_per_model: dict[str, int], *, stream: TextIO | None = None) -> None:
        self.stream = stream or sys.stderr
        self.runs_per_model = runs_per_model
        self.models: dict[str, ModelProgress] = {}

    def start(self) -> None:
        width = max(map(len, self.runs_per_model), default=8)
        self.models = {
            m: ModelProgress(tqdm(total=n, desc=m.rjust(width), unit="run", file=self.stream,
                                  position=i, mininterval=PROGRESS_INTERVAL_S, leave=True,
                                  dynamic_ncols=True))  # fmt: skip
            for i, (m, n) in enumerate(self.runs_per_model.items())
        }
        for p in self.models.values():
            p.refresh()

    def finished(self, model: str, result: dict | None) -> None:
        p = self.models[model]
        if result:
            p.iterations += int(result.get("iterations", 0))
            p.usage = p.usage + Usage.of(result)
        p.refresh(ended=1)

    def failed(self, model: str, reason: str) -> None:
        p = self.models[model]
        p.failed += 1
        p.usage.errors += 1
        tqdm.write(f"failed: {reason}", file=self.stream)
        p.refresh(ended=1)

    def stop(self) -> None:
        for p in self.models.values():
            p.refresh()
            p.bar.close()
