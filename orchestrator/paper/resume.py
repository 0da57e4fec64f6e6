"""Where a ladder run is logged: the default path, and an unfinished run already at ``--out``
resumed (its recorded answers replayed) or refused, never overwritten."""

from __future__ import annotations

import json
import time
from pathlib import Path

import acjax
from orchestrator.log.mcap import MAGIC as MCAP_MAGIC
from orchestrator.log.mcap import LogError, read_log, records
from orchestrator.log.schema import AgentCall, RunConfigRecord, RunSummary
from orchestrator.options import RunConfig


def default_out(config: RunConfig) -> str:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return str(Path("runs") / f"{config.plant}-{config.model}-seed{config.seed}-{stamp}.mcap")


def recorded_calls(path: str | Path) -> list[AgentCall]:
    """The agent calls of a (possibly unfinished) run log."""
    messages, _ = read_log(path)
    return records(messages, AgentCall)


def resumable_calls(path: str | Path) -> list[AgentCall]:
    """:func:`recorded_calls` of a run's own log to resume, none where a crash left it
    empty or cut inside its first bytes (the run then starts over and rewrites it)."""
    try:
        return recorded_calls(path)
    except LogError:
        return []


#: The options that say where a run is logged and how its model is reached, not what it
#: designs: a log of other values of these is still the same run
NOT_DEFINING = ("out", "models_file", "shared_dir")


def run_definition(config: RunConfig) -> dict:
    """What defines a run's result: every option but :data:`NOT_DEFINING`, as JSON."""
    public = {k: v for k, v in config.public().items() if k not in NOT_DEFINING}
    return json.loads(json.dumps(public, default=str))


def prepare_out(config: RunConfig, *, fresh: bool = False) -> bool:
    """Make ``config.out`` ready for the run; True where it holds an unfinished run of the
    same options, to resume (its recorded answers replayed, then live). Nothing is ever
    overwritten: with ``fresh`` a file already there is moved aside to
    ``NAME.old-TIME.mcap``; without it, a finished run, a run of other options or a file
    that is no run log is a ConfigError that names what is there. An empty log, or one cut
    inside its first bytes (a crash at the start), holds nothing and is started over."""
    out = Path(config.out or default_out(config))
    if not out.exists():
        return False
    if out.is_dir():
        raise acjax.ConfigError(f"--out {out} is a folder: give the path of a .mcap log")
    if fresh:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        aside, n = out.with_name(f"{out.stem}.old-{stamp}{out.suffix}"), 1
        while aside.exists():
            n += 1
            aside = out.with_name(f"{out.stem}.old-{stamp}-{n}{out.suffix}")
        out.rename(aside)
        return False
    again = "choose another --out, or pass --fresh to move it aside and start afresh"
    with open(out, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
    if len(head) < len(MCAP_MAGIC) and MCAP_MAGIC.startswith(head):
        return False  # empty, or cut inside its magic bytes
    try:
        messages, _ = read_log(out)
    except LogError:
        raise acjax.ConfigError(f"--out {out} is not a run log: {again}") from None
    if not messages:
        return False  # cut before its first record
    logged = [m.data for m in messages if m.topic == RunConfigRecord.topic]
    if not logged:
        raise acjax.ConfigError(f"--out {out} holds no acjax run: {again}")
    if any(m.topic == RunSummary.topic for m in messages):
        raise acjax.ConfigError(f"--out {out} holds a finished run: {again}")
    old, new = logged[0], run_definition(config)
    # a ladder file's path: the log keeps the scenarios it held, and an answer recorded for
    # a scenario since changed matches no request of the resumed run, which asks it live
    new.pop("ladder")
    changes = [f"{k}: {json.dumps(old.get(k))} -> {json.dumps(v)}"
               for k, v in new.items() if old.get(k, v) != v]  # fmt: skip
    if changes:
        raise acjax.ConfigError(
            f"--out {out} holds an unfinished run of other options ({'; '.join(changes)}): "
            f"{again}"
        )
    return True
