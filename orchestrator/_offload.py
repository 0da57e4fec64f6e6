"""Simulations off the event loop: two worker threads shared by every run in the process.

Why two, not asyncio's default pool (cores + 4 threads): a big Monte Carlo call already uses
every core (XLA's threads, the sample axis split across host devices), and a small one (a
sweep's single proposals: one candidate, few samples) runs on one device thread, so two
calls at a time keep 2 cores busy without the contention of six. Measured on 2 cores, 50 runs
against a 200 ms server (bench/bench_sweep.py), ratio to the longest single run: default
pool 1.36-1.43; one worker 1.19-1.25; two workers, small calls unsharded, 1.17-1.20.
"""

from __future__ import annotations

import asyncio
import functools
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")

SIMULATION_WORKERS = 2
_EXECUTOR = ThreadPoolExecutor(SIMULATION_WORKERS, thread_name_prefix="acjax-sim")


async def simulate_off_loop(fn: Callable[..., T], /, *args, **kwargs) -> T:
    """Run ``fn(*args, **kwargs)`` on the simulation worker and await its result."""
    loop = asyncio.get_running_loop()
    return await loop.run_in_executor(_EXECUTOR, functools.partial(fn, *args, **kwargs))
