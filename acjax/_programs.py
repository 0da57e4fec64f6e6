"""Compiled programs (the batch simulators, the loop metrics) kept on disk beside JAX's
compilation cache: a process that runs a configuration an earlier process compiled loads its
executable, and skips the tracing and lowering that a compilation-cache hit still pays
(about 0.4 s a program)."""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.metadata
import os
import pickle
import re
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import jax

from acjax._cache import MAX_PROGRAMS, PROGRAMS_FOLDER
from acjax._names import PROGRAM_LOAD_EVENT

#: A marker beside a program's file name: that program is not storable here
UNSTORABLE = ".unstorable"
#: A partial write older than this is a crashed writer's
STALE_TMP_S = 3600.0
#: Bumped when a stored file's layout changes
FORMAT = 1
#: The distributions whose code is in a compiled program
_DISTRIBUTIONS = ("jax", "jaxlib", "equinox", "diffrax", "lineax", "optax", "numpy")
#: The packages whose source is in a compiled program (a plant or controller defined
#: elsewhere is never stored: its source is not in the key)
_PACKAGES = ("acjax", "plants")
#: JAX's monitoring event of a compilation-cache hit
_CACHE_HIT_EVENT = "/jax/compilation_cache/cache_hits"


def folder() -> Path | None:
    """Where programs are stored: under JAX's compilation cache while one is set (None
    otherwise: nothing is stored)."""
    cache = jax.config.jax_compilation_cache_dir
    return Path(cache) / PROGRAMS_FOLDER if cache else None


@functools.cache
def _source_digest() -> str:
    """Every source file of :data:`_PACKAGES`, as one digest."""
    digest = hashlib.sha256()
    for name in _PACKAGES:
        root = Path(__import__(name).__file__).parent
        for path in sorted(root.rglob("*.py")):
            digest.update(str(path.relative_to(root)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def _cpu_flags() -> str:
    """What the CPU can run (its feature flags): an executable compiled for one CPU may not
    run on another."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                return line
    except OSError:
        pass
    import platform

    return platform.processor() + platform.machine()


def environment() -> str:
    """Everything besides a program's own configuration that its executable depends on:
    the libraries' versions, acjax's source, the devices and the CPU (:func:`_installed`),
    and the settings that may change between calls: JAX's float width and tracing
    settings, and XLA's flags."""
    try:  # every JAX setting that changes a traced program (not public API: guarded)
        from jax._src.config import trace_context

        settings = re.sub(r" at 0x[0-9a-f]+", "", repr(trace_context()))  # no addresses
    except Exception:  # noqa: BLE001
        settings = repr((jax.config.jax_default_matmul_precision,
                         jax.config.jax_numpy_rank_promotion))  # fmt: skip
    return repr((_installed(), jax.config.jax_enable_x64, settings,
                 os.environ.get("XLA_FLAGS", "")))  # fmt: skip


@functools.cache
def _installed() -> str:
    """The libraries' versions, acjax's source, the devices and the CPU."""
    versions = []
    for name in _DISTRIBUTIONS:
        try:
            versions.append(f"{name}={importlib.metadata.version(name)}")
        except importlib.metadata.PackageNotFoundError:
            versions.append(f"{name}=none")
    devices = [(d.platform, d.device_kind, d.id) for d in jax.devices()]
    platform_version = jax.devices()[0].client.platform_version
    return repr((FORMAT, versions, _source_digest(), devices, platform_version, _cpu_flags()))


def config_key(*parts: object) -> str | None:
    """The key of a program's configuration: ``parts``, each a number, a string or an
    equinox module with no array field whose class is acjax's or a shipped plant's; None
    (never stored) where one is not, as its text would not say all that it holds."""
    words = []
    for part in parts:
        if isinstance(part, (bool, int, float, str, type(None))):
            words.append(repr(part))
            continue
        leaves, tree = jax.tree_util.tree_flatten(part)
        if leaves or type(part).__module__.split(".")[0] not in _PACKAGES:
            return None
        words.append(f"{type(part).__module__}.{type(part).__qualname__}:{tree}")
    return "\n".join(words)


class StoredProgram:
    """``jax.jit(fn, compiler_options=options)``, whose executable for each argument
    signature is stored on disk under its configuration's ``key`` (None: never stored) and
    loaded by later processes. Every failure to load, run or store a stored executable falls
    back to JAX's own path: a stored program saves time, it never changes a result or ends
    a call."""

    def __init__(self, fn: Callable, options: dict | None, key: str | None) -> None:
        self._fn = fn
        self._options = options
        self._jitted = jax.jit(fn, compiler_options=options)
        self._key = key
        self._executables: dict[tuple, Callable] = {}
        self._making = threading.Lock()  # one thread makes a signature's executable

    def __call__(self, *args):
        leaves, tree = jax.tree_util.tree_flatten(args)
        signature = (tree, tuple((x.shape, x.dtype, getattr(x, "weak_type", False),
                                  getattr(x, "sharding", None)) for x in leaves))  # fmt: skip
        run = self._executables.get(signature)
        if run is None:
            with self._making:  # the others wait for it, rather than compile it again
                run = self._executables.get(signature)
                if run is None:
                    run, out = self._first_call(args, signature)
                    self._executables[signature] = run
                    if out is not None:
                        return out
        return run(*args)

    def _first_call(self, args: Sequence, signature: tuple) -> tuple[Callable, object]:
        """The signature's executable, and its first call's result where that call has run
        (a loaded or compiled executable's first call tells whether it works)."""
        run = self._executable(args, signature)
        if run is self._jitted:
            return run, None
        try:
            return run, jax.block_until_ready(run(*args))
        except Exception:  # noqa: BLE001  (JAX's own path runs the call instead)
            _give_up(self._path(signature))
            return self._jitted, None

    def signatures(self) -> int:
        """How many argument signatures this program has an executable for."""
        return len(self._executables)

    def lower(self, *args):
        """JAX's own lowering of the program for ``args`` (to read its HLO)."""
        return self._jitted.lower(*args)

    def _path(self, signature: tuple) -> Path | None:
        where = folder()
        if self._key is None or where is None:
            return None
        text = f"{environment()}\n{self._key}\n{signature}"
        return where / f"{hashlib.sha256(text.encode()).hexdigest()}.bin"

    def _storable(self, name: str) -> Callable:
        """The function jitted under a name of its own, ``name``: JAX's compilation cache keys
        programs by name too, so this compiles afresh (an executable read from that cache
        cannot be stored again: its copy's kernels are missing, 'Function ... not found')."""

        def program(*args):
            return self._fn(*args)

        program.__name__ = program.__qualname__ = name
        return jax.jit(program, compiler_options=self._options)

    def _executable(self, args: Sequence, signature: tuple) -> Callable:
        path = self._path(signature)
        if path is None or path.with_suffix(UNSTORABLE).exists():
            return self._jitted
        loaded = _load(path, args)
        if loaded is not None:
            return loaded
        if path.exists():  # there, but it does not load here
            _give_up(path)
            return self._jitted
        # named after the file; where JAX's cache still holds that name's program (the file
        # was lost), under a name never used before
        for name in (path.stem[:16], f"{path.stem[:16]}_{os.urandom(8).hex()}"):
            lowered = self._storable(f"acjax_stored_{name}").lower(*args)
            hits = _cache_hits()
            compiled = lowered.compile()
            if _cache_hits() == hits:  # compiled here, not read from JAX's cache
                if not _store(path, compiled):
                    _give_up(path)
                break
        return compiled


def _give_up(path: Path) -> None:
    """Mark the program of ``path`` as not storable here, so that later processes take JAX's
    own path at once (and do not compile it twice again each)."""
    path.unlink(missing_ok=True)
    with contextlib.suppress(OSError):
        path.with_suffix(UNSTORABLE).touch()


_HITS = threading.local()


def _count_hit(event: str, **_) -> None:
    if event == _CACHE_HIT_EVENT:
        _HITS.count = getattr(_HITS, "count", 0) + 1


@functools.cache
def _listen() -> None:
    jax.monitoring.register_event_listener(_count_hit)


def _cache_hits() -> int:
    """JAX's compilation-cache hits on this thread so far (the event is recorded on the
    thread that compiles)."""
    _listen()
    return getattr(_HITS, "count", 0)


def _load(path: Path, args: Sequence) -> Callable | None:
    from jax.experimental.serialize_executable import deserialize_and_load

    if not path.is_file():
        return None
    start = time.perf_counter()
    try:
        _prepare_kernels()
        with open(path, "rb") as f:
            stored = pickle.load(f)
        by_id = {d.id: d for d in jax.devices()}
        loaded = deserialize_and_load(
            stored["executable"], jax.tree_util.tree_structure((tuple(args), {})),
            jax.tree_util.tree_structure(stored["outputs"]),
            execution_devices=[by_id[i] for i in stored["devices"]],
        )  # fmt: skip
    except Exception:  # noqa: BLE001  (a broken file, or one this process cannot load)
        return None
    with contextlib.suppress(OSError):
        os.utime(path)  # eviction keeps the most recently used
    jax.monitoring.record_event_duration_secs(PROGRAM_LOAD_EVENT, time.perf_counter() - start)
    return loaded


@functools.cache
def _prepare_kernels() -> None:
    """Set up the kernels a stored executable may call that JAX sets up only while it lowers
    a program using them: its LAPACK kernels (eigenvalues, solves) find their LAPACK
    routines then, all at once whatever the routine and precision, and a loaded executable
    that calls one before would crash the process."""
    import jax.numpy as jnp

    jax.jit(jnp.linalg.eigvals).lower(jax.ShapeDtypeStruct((2, 2), jnp.float32))


def _store(path: Path, compiled: jax.stages.Compiled) -> bool:
    """Write ``compiled`` to ``path``; whether it could be."""
    from jax.experimental.serialize_executable import serialize

    try:
        executable, _, out_tree = serialize(compiled)
        devices = sorted({d.id for s in jax.tree_util.tree_leaves(compiled.input_shardings)
                          for d in s.device_set})  # fmt: skip
        outputs = jax.tree_util.tree_unflatten(out_tree, [0] * out_tree.num_leaves)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
        with open(tmp, "wb") as f:
            pickle.dump({"executable": executable, "outputs": outputs, "devices": devices}, f)
        os.replace(tmp, path)  # readers see a whole file or none
    except Exception:  # noqa: BLE001  (not storable here)
        return False
    with contextlib.suppress(OSError):
        _evict(path.parent)
    return True


def _evict(where: Path) -> None:
    """Keep the :data:`MAX_PROGRAMS` most recently used programs, and drop a crashed
    writer's leftovers."""
    files = sorted(where.glob("*.bin"), key=lambda p: p.stat().st_mtime)
    for old in files[:-MAX_PROGRAMS]:
        old.unlink(missing_ok=True)
    for tmp in where.glob("*.tmp"):
        if time.time() - tmp.stat().st_mtime > STALE_TMP_S:
            tmp.unlink(missing_ok=True)
