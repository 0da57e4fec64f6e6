"""Simulations off the event loop: one worker thread shared by every run in the process.

Why one: each Monte Carlo call already uses every core (XLA's own threads, and the sample
axis split across host devices), so concurrent calls only contend. Measured on 2 cores, 50
runs against a 200 ms server, alternating in one session (bench/bench_sweep.py): asyncio's
default executor (cores + 4 threads) 1.36-1.43x the longest single run, one worker
1.22-1.31x; two workers were no better than one.
"""

from __future__ import annotations

import asyncio
import functools
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")

SIMULATION_WORKERS = 1
_EXECUTOR = ThreadPoolExecutor(SIMULATION_WORKERS, thread_name_prefix="acjax-sim")


async def simulate_off_loop(fn: Callable[..., T], /, *args, **kwargs) -> T:
    """Run ``fn(*args, **kwargs)`` on the simulation worker and await its result."""
    loop = asyncio.get_running_loop()
    return await loop.run_in_executor(_EXECUTOR, functools.partial(fn, *args, **kwargs))
