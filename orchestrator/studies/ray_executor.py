"""Runs of any study as Ray tasks (``--executor ray``): each model's endpoint limits held for
the whole cluster by one Ray actor that hands out permits, each run's MCAP written
atomically where the driver expects it, a worker that dies retried.

Needs the ``[ray]`` extra; importing this module does not import Ray."""

from __future__ import annotations

import asyncio
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from acjax import ConfigError
from orchestrator.llm.client import EndpointGate
from orchestrator.llm.models import get_model

#: Where the runs' MCAP files are written: by each worker into the output directory (shared
#: storage every node mounts), or on the worker's own disk and sent back to the driver.
RAY_RESULTS = ("shared", "driver")
#: A run whose worker process dies is run again (resumed from its recorded answers when the
#: output directory is shared) at most this many times, then marked failed.
DEFAULT_RAY_RETRIES = 2
#: Suffix of a run's MCAP while it is being written: renamed into place when the run ends,
#: so a crashed worker never leaves half a file where a finished one belongs.
PARTIAL_SUFFIX = ".part"


def import_ray():
    try:
        import ray
    except ImportError:
        raise ConfigError(
            "--executor ray needs Ray: pip install -e '.[ray]' (or use --executor local)"
        ) from None
    return ray


class RayGate(EndpointGate):
    """An endpoint's permits from its :class:`EndpointPermits` actor, shared by every worker."""

    def __init__(self, actor: Any) -> None:
        self.actor = actor

    async def acquire(self) -> int:
        return await self.actor.acquire.remote()

    async def release(self, token: int) -> None:
        await self.actor.release.remote(token)

    async def back_off(self, seconds: float) -> None:
        await self.actor.back_off.remote(seconds)


def _permits_actor(ray):
    from orchestrator.llm.client import PermitGate

    @ray.remote(num_cpus=0, max_concurrency=1000)
    class EndpointPermits:
        """One model's ``max_concurrency`` permits, ``rpm`` spacing and 429 back-off."""

        def __init__(self, max_concurrency: int, rpm: float | None, lease_s: float) -> None:
            self.gate = PermitGate(max_concurrency, rpm, lease_s=lease_s)

        async def acquire(self) -> int:
            return await self.gate.acquire()

        async def release(self, token: int) -> None:
            await self.gate.release(token)

        async def back_off(self, seconds: float) -> None:
            await self.gate.back_off(seconds)

    return EndpointPermits


def _finish(work: Path, final: Path, results: str) -> bytes | None:
    """A finished run's MCAP renamed into place (shared storage), or its bytes for the
    driver to write."""
    if results == "driver":
        return work.read_bytes()
    final.parent.mkdir(parents=True, exist_ok=True)
    os.replace(work, final)
    return None


def _write_atomically(data: bytes, final: Path) -> None:
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.with_name(final.name + PARTIAL_SUFFIX)
    tmp.write_bytes(data)
    os.replace(tmp, final)


def _work_path(final: Path, results: str) -> tuple[Path, Path | None]:
    """Where a worker writes a run's MCAP, and the scratch folder to remove afterwards."""
    if results == "shared":
        return final.with_name(final.name + PARTIAL_SUFFIX), None
    scratch = Path(tempfile.mkdtemp(prefix="acjax-ray-"))
    return scratch / final.name, scratch


def _backend(model: str, endpoint: tuple | None):
    """The run's backend on a worker: the model's spec (read by the driver: no models file is
    needed on the nodes; API keys come from each node's environment) and its permits."""
    from orchestrator.agents.runner import backend_for

    if endpoint is None:
        return backend_for(model)
    spec, gate_actor = endpoint
    return backend_for(model, gate=RayGate(gate_actor), spec=spec)


def _execute(run, endpoint, results: str) -> tuple[dict, bytes | None]:
    """A study's run on a worker (a Ray task): its MCAP is written under a partial name (an
    earlier attempt's partial file, on shared storage, is resumed from), then placed where
    the driver expects it, or its bytes returned to the driver."""
    import acjax

    acjax.configure()
    final = Path(run.mcap)
    work, scratch = _work_path(final, results)

    async def go() -> dict:
        if not run.needs_backend:
            return await run.work(None, [], work)
        backend, secrets = _backend(run.model, endpoint)
        try:
            return await run.work(backend, secrets, work)
        finally:
            await backend.aclose()

    try:
        result = asyncio.run(go())
        result["mcap"] = str(final)
        return result, _finish(work, final, results)
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)


class RayExecutor:
    """Submits runs to a Ray cluster (``address``: ``auto``, ``HOST:PORT``, or None for a
    new local one) and awaits them from the driver's event loop."""

    def __init__(
        self,
        *,
        address: str | None = None,
        results: str = "shared",
        retries: int = DEFAULT_RAY_RETRIES,
        models_file: str | None = None,
        num_cpus: float = 1.0,
    ) -> None:
        if results not in RAY_RESULTS:
            raise ConfigError(f"--ray-results must be one of {', '.join(RAY_RESULTS)}")
        if retries < 0:
            raise ConfigError(f"--ray-retries must be >= 0, got {retries}")
        self.ray = import_ray()
        if not self.ray.is_initialized():
            self.ray.init(address=address, include_dashboard=False, log_to_driver=False)
        self.results, self.retries, self.models_file = results, retries, models_file
        self.num_cpus = num_cpus
        self._gates: dict[str, Any] = {}
        self._execute = self.ray.remote(_execute)

    def endpoint(self, model: str) -> tuple | None:
        """The model's spec and permits actor (None for the builtin agents), made once."""
        if model == "builtin":
            return None
        if model not in self._gates:
            spec = get_model(model, self.models_file)
            cls = _permits_actor(self.ray)
            actor = cls.remote(spec.max_concurrency, spec.rpm, lease_s=lease_seconds(spec))
            self._gates[model] = (spec, actor)
        return self._gates[model]

    def _options(self) -> dict:
        return {"max_retries": self.retries, "retry_exceptions": False, "num_cpus": self.num_cpus}

    async def _await(self, ref):
        from ray.exceptions import RayTaskError, WorkerCrashedError

        try:
            return await ref
        except RayTaskError as exc:
            cause = exc.cause if isinstance(exc.cause, Exception) else None
            if cause is None:
                raise RuntimeError(str(exc)) from None
            # the worker's traceback travels as text: the driver keeps it for a bug
            cause.add_note(f"on the Ray worker:\n{getattr(exc, 'traceback_str', exc)}")
            raise cause from None
        except WorkerCrashedError:
            from orchestrator.studies.driver import RunLost

            raise RunLost(
                f"its worker process died on each of {self.retries + 1} tries (raise "
                f"--ray-retries, now {self.retries}, to try more)"
            ) from None

    async def run(self, run) -> dict:
        ref = self._execute.options(**self._options()).remote(
            run, self.endpoint(run.model) if run.needs_backend else None, self.results
        )
        result, data = await self._await(ref)
        if data is not None:
            _write_atomically(data, Path(run.mcap))
        return result

    async def aclose(self) -> None:
        for _, actor in self._gates.values():
            self.ray.kill(actor)
        self._gates.clear()


#: A permit is held for one HTTP request, which httpx ends after ``timeout_s``; one held
#: this much longer belongs to a worker that died mid-request, and is taken back.
LEASE_MARGIN_S = 5.0


def lease_seconds(spec) -> float:
    return spec.timeout_s + LEASE_MARGIN_S
