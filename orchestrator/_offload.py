"""Simulations off the event loop: two worker threads shared by every run in the process.

Why two, not asyncio's default pool (cores + 4 threads): a big Monte Carlo call already uses
every core (XLA's threads, the sample axis split across host devices), and a small one (a
sweep's single proposals: one candidate, few samples) runs on one device thread, so two
calls at a time keep 2 cores busy without the contention of six. Measured on 2 cores, 50 runs
against a 200 ms server (bench/bench_sweep.py), ratio to the longest single run: default
pool 1.36-1.43; one worker 1.19-1.25; two workers, small calls unsharded, 1.17-1.20.

A caller that wants to know where its time goes (a sweep does) sets :data:`OFFLOAD_STATS`
to an :class:`OffloadStats`; every call made in that context records how long it waited
for a worker and how long it ran.
"""

from __future__ import annotations

import asyncio
import contextvars
import statistics
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import TypeVar

T = TypeVar("T")

SIMULATION_WORKERS = 2
_EXECUTOR = ThreadPoolExecutor(SIMULATION_WORKERS, thread_name_prefix="acjax-sim")


@dataclass
class OffloadStats:
    """Per call: seconds waiting for a worker, and seconds running on it."""

    waits_s: list[float] = field(default_factory=list)
    runs_s: list[float] = field(default_factory=list)

    def summary(self) -> dict[str, float | int]:
        if not self.runs_s:
            return {"simulation_calls": 0}
        return {
            "simulation_calls": len(self.runs_s),
            "simulation_busy_s": round(sum(self.runs_s), 3),
            "simulation_run_p50_s": round(statistics.median(self.runs_s), 4),
            "simulation_wait_p50_s": round(statistics.median(self.waits_s), 4),
            "simulation_wait_max_s": round(max(self.waits_s), 4),
        }


OFFLOAD_STATS: contextvars.ContextVar[OffloadStats | None] = contextvars.ContextVar(
    "acjax_offload_stats", default=None
)


async def simulate_off_loop(fn: Callable[..., T], /, *args, **kwargs) -> T:
    """Run ``fn(*args, **kwargs)`` on the simulation worker and await its result."""
    stats = OFFLOAD_STATS.get()
    submitted = time.perf_counter()
    started: list[float] = []

    def timed() -> T:
        started.append(time.perf_counter())
        return fn(*args, **kwargs)

    try:
        return await asyncio.get_running_loop().run_in_executor(_EXECUTOR, timed)
    finally:
        if stats is not None and started:
            stats.waits_s.append(started[0] - submitted)
            stats.runs_s.append(time.perf_counter() - started[0])
