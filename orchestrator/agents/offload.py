"""Simulations off the event loop: two worker threads shared by every run in the process.

Two, not asyncio's default pool of cores + 4: a large Monte Carlo call already uses every
core (the sample axis is split across the host devices) and a small one runs on one device
thread, so two calls at a time keep two cores busy without six competing for them.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")

SIMULATION_WORKERS = 2
_EXECUTOR = ThreadPoolExecutor(SIMULATION_WORKERS, thread_name_prefix="acjax-sim")


async def simulate_off_loop(fn: Callable[..., T], /, *args, **kwargs) -> T:
    """Run ``fn(*args, **kwargs)`` on a simulation worker and await its result."""
    loop = asyncio.get_running_loop()
    return await loop.run_in_executor(_EXECUTOR, lambda: fn(*args, **kwargs))
