"""The persistent compilation cache: JAX's own, on by default for the command line and for
:func:`acjax.configure`, so that a second command starts warm.

Where: ``$ACJAX_CACHE_DIR``, else the platform's user cache directory (``$XDG_CACHE_HOME``
or ``~/.cache`` on Linux, ``~/Library/Caches`` on macOS, ``%LOCALAPPDATA%`` on Windows)
with ``acjax`` below it. ``ACJAX_CACHE_DIR=off`` (or ``--no-cache``) turns it off. Its size is
bounded by ``$ACJAX_CACHE_MAX_MB`` (default 1024): JAX evicts the least recently used
entries beyond it, under a file lock, so concurrent processes share one cache safely. A
program that compiles faster than ``$ACJAX_CACHE_MIN_COMPILE_S`` seconds (default 0.05) is
not written to it. Below it, ``acjax-programs`` holds acjax's compiled simulators and loop-metric
programs, which a later process loads without tracing them again (:mod:`acjax._programs`)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from acjax._errors import ConfigError

CACHE_DIR_ENV = "ACJAX_CACHE_DIR"
CACHE_MAX_MB_ENV = "ACJAX_CACHE_MAX_MB"
CACHE_MIN_COMPILE_ENV = "ACJAX_CACHE_MIN_COMPILE_S"
DEFAULT_MAX_MB = 1024
OFF = ("off", "none", "0", "false", "no")
#: Programs that compile faster than this are not worth a file (JAX's default is 1 s, which
#: would leave out most of a short command's programs)
MIN_COMPILE_TIME_S = 0.05
#: The folder below the cache where acjax keeps compiled programs (:mod:`acjax._programs`)
PROGRAMS_FOLDER = "acjax-programs"
#: ... at most this many of them, the most recently used (300-400 kB each)
MAX_PROGRAMS = 512
#: The files the cache holds: JAX's entries, their access times, its eviction lock, and
#: acjax's compiled programs
_CACHE_FILES = ("*-cache", "*-atime", ".lockfile", f"{PROGRAMS_FOLDER}/*.bin",
                f"{PROGRAMS_FOLDER}/*.unstorable", f"{PROGRAMS_FOLDER}/*.tmp")


def user_cache_root() -> Path:
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches"
    if os.name == "nt":
        return Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")


def cache_dir() -> Path | None:
    """Where the cache lives, or None when ``$ACJAX_CACHE_DIR`` turns it off."""
    text = os.environ.get(CACHE_DIR_ENV)
    if text is not None and text.strip().lower() in OFF:
        return None
    return Path(text).expanduser() if text else user_cache_root() / "acjax"


def max_bytes() -> int:
    text = os.environ.get(CACHE_MAX_MB_ENV) or str(DEFAULT_MAX_MB)
    if not text.isdigit() or int(text) < 1:
        raise ConfigError(f"${CACHE_MAX_MB_ENV} must be a positive number of MB, got {text!r}")
    return int(text) * 2**20


def min_compile_time_s() -> float:
    """The compile time below which a program is not cached (``$ACJAX_CACHE_MIN_COMPILE_S``;
    0 caches every program)."""
    text = os.environ.get(CACHE_MIN_COMPILE_ENV)
    if text is None:
        return MIN_COMPILE_TIME_S
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not 0 <= value < float("inf"):
        raise ConfigError(f"${CACHE_MIN_COMPILE_ENV} must be a number of seconds >= 0, got "
                          f"{text!r}")  # fmt: skip
    return value


def enable(path: Path) -> None:
    """Point JAX's persistent compilation cache at ``path`` (made if missing)."""
    import jax

    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", min_compile_time_s())
    jax.config.update("jax_compilation_cache_max_size", max_bytes())


def disable() -> None:
    import jax

    jax.config.update("jax_compilation_cache_dir", None)


def entries(path: Path) -> list[Path]:
    return [p for pattern in _CACHE_FILES for p in path.glob(pattern) if p.is_file()]


def info() -> dict:
    """Where the cache is, whether it is on, its size and its bound."""
    path = cache_dir()
    files = entries(path) if path is not None and path.is_dir() else []
    return {
        "enabled": path is not None,
        "path": str(path) if path is not None else None,
        "entries": sum(p.name.endswith("-cache") for p in files),
        "bytes": sum(p.stat().st_size for p in files if p.parent == path),
        "programs": sum(p.suffix == ".bin" for p in files),
        "program_bytes": sum(p.stat().st_size for p in files if p.parent != path),
        "max_bytes": max_bytes(),
    }


def clear() -> int:
    """Remove every cache file (only the files JAX's cache writes); how many."""
    path = cache_dir()
    if path is None or not path.is_dir():
        return 0
    files = entries(path)
    for p in files:
        p.unlink(missing_ok=True)
    return len(files)
