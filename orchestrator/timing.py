"""Where a run's wall time goes: one timeline split into named phases (the Monte Carlo calls,
JAX's compilation, the agents' own CPU, waiting on the LLM, ...), each instant counted once,
in the phase entered last of those still open, on whichever thread."""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator

from acjax.internal import PROGRAM_LOAD_EVENT

#: Every phase, in the order reported, each with what it holds
PHASES = {
    "startup": "the command's start before its work: Python, the imports, the command line",
    "compilation": "JAX tracing, lowering and compiling (or reading the compilation cache)",
    "monte_carlo": "the Monte Carlo calls that judge proposals and designs, compilation apart",
    "agents": "the agents' own CPU: the builtin policies (CMA-ES), prompts and parsing",
    "llm": "waiting on the LLM endpoint (on a replay, reading its recording)",
    "loop_metrics": "the batched loop metrics (JAX) that judge a linear loop's proposals",
    "judge": "the python-control judge's re-check of a linear loop's final design",
    "certificates": "the certificates checked before a family is searched",
    "limit": "the best input found within the actuator limit, and the certified MSE bound",
    "references": "the LQR reference of each scenario",
    "log_io": "writing the MCAP log",
    "workflow": "everything else: the workflow's own bookkeeping between the phases above",
}
#: JAX's monitoring events that are compilation time (a read from the compilation cache is
#: inside the backend compile's own duration)
COMPILE_EVENTS = frozenset({
    "/jax/core/compile/jaxpr_trace_duration",
    "/jax/core/compile/jaxpr_to_mlir_module_duration",
    "/jax/core/compile/backend_compile_duration",
    PROGRAM_LOAD_EVENT,  # a compiled simulator read from disk instead
})  # fmt: skip


class TimeProfile:
    """The seconds of each of :data:`PHASES` since this profile started."""

    def __init__(self, *, since: float | None = None) -> None:
        self._lock = threading.Lock()
        self._open: list[list] = []  # [phase, token] of each phase entered and not left
        self._seconds = dict.fromkeys(PHASES, 0.0)
        self._mark = time.perf_counter()
        self._start = self._mark if since is None else min(since, self._mark)
        self._seconds["startup"] = self._mark - self._start  # before it: in its wall time
        self.shared = False  #: another run was in progress at the same time
        self.final: dict[str, float] | None = None  #: the report, once stopped

    def _advance(self) -> None:
        now = time.perf_counter()
        current = self._open[-1][0] if self._open else "workflow"
        self._seconds[current] += now - self._mark
        self._mark = now

    @contextlib.contextmanager
    def phase(self, name: str) -> Iterator[None]:
        """Time spent inside the block counts as ``name`` (unless a phase entered inside it,
        on any thread, is open)."""
        frame = [name, object()]
        with self._lock:
            self._advance()
            self._open.append(frame)
        try:
            yield
        finally:
            with self._lock:
                self._advance()
                self._open.remove(frame)

    def compiled(self, seconds: float) -> None:
        """``seconds`` of compilation, moved to compilation from the phase entered last (the
        compiling thread's own, except where another thread entered one since: an
        approximation that only a run overlapping its own work makes)."""
        with self._lock:
            self._advance()
            current = self._open[-1][0] if self._open else "workflow"
            moved = min(seconds, self._seconds[current])
            self._seconds[current] -= moved
            self._seconds["compilation"] += moved

    def report(self) -> dict[str, float]:
        """Each phase's seconds and ``wall``, their sum, so far."""
        with self._lock:
            self._advance()
            out = {name: round(s, 3) for name, s in self._seconds.items()}
            out["wall"] = round(time.perf_counter() - self._start, 3)
        return out


_active: list[TimeProfile] = []  # the profiles of the runs in progress
_active_lock = threading.Lock()
_listening = False


def _only() -> TimeProfile | None:
    """The profile of the one run in progress (None: none, or several)."""
    active = tuple(_active)  # one read: another thread may start or stop a run meanwhile
    return active[0] if len(active) == 1 else None


def _on_event(event: str, seconds: float, **_) -> None:
    profile = _only() if event in COMPILE_EVENTS else None
    if profile is not None:
        profile.compiled(seconds)


def start(*, since: float | None = None) -> TimeProfile:
    """A profile for a run starting now, or with its wall time counted from ``since`` (a
    ``time.perf_counter`` instant: the command's start, the command line's ``args.started``),
    the time before now as ``startup``; JAX's compilation events reach it while it is the
    only run in progress (concurrent runs share the process's time: none of them is
    profiled, :func:`stop` says so)."""
    global _listening
    profile = TimeProfile(since=since)
    with _active_lock:
        if not _listening:  # once a process; the listener never raises
            import jax

            jax.monitoring.register_event_duration_secs_listener(_on_event)
            _listening = True
        _active.append(profile)
        if len(_active) > 1:
            for each in _active:
                each.shared = True
    return profile


def stop(profile: TimeProfile) -> dict[str, float] | None:
    """The profile's report, or None where another run shared the process with it; a
    profile stopped already gives its report again."""
    with _active_lock:
        if profile in _active:
            _active.remove(profile)
            profile.final = None if profile.shared else profile.report()
    return profile.final


def phase(name: str):
    """The block's time as ``name`` in the profile of the one run in progress (nothing when
    none is, or several are: their phases would interleave on one timeline)."""
    profile = _only()
    return contextlib.nullcontext() if profile is None else profile.phase(name)


def profile_lines(profile: dict[str, float] | None) -> list[str]:
    """A time profile as a table: each phase that took time, its seconds and its share of
    the wall time."""
    if not profile:
        return ["time profile: not measured (runs shared the process)"]
    wall = profile["wall"] or 1.0
    lines = [f"time profile ({profile['wall']:.1f} s of wall time; phases not listed took none):"]
    for name, what in PHASES.items():
        seconds = profile.get(name, 0.0)
        if seconds > 0:
            lines.append(f"  {name:<13}{seconds:8.2f} s {100 * seconds / wall:5.1f} %  {what}")
    return lines
