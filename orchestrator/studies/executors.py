"""Where the runs of a study execute: in this process's event loop (``local``, the default),
or as Ray tasks on a cluster (``ray``, :mod:`orchestrator.studies.ray_executor`). Either
runs any run of any study: a :class:`~orchestrator.studies.driver.Run` carries its work."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from acjax import ConfigError
from orchestrator.agents.runner import AgentBackend, backend_for
from orchestrator.studies.driver import Executor, Run

EXECUTORS = ("local", "ray")


@dataclass(frozen=True)
class ExecutorOptions:
    """``kind``: local or ray; for Ray the cluster ``address`` (None: a new local cluster;
    ``auto``: the one this machine belongs to; ``HOST:PORT``), where results are written
    (``shared`` output directory, or sent back to the ``driver``), how many times a run whose
    worker died is retried, and the CPUs a run reserves."""

    kind: str = "local"
    address: str | None = None
    results: str = "shared"
    retries: int = 2
    cpus_per_run: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in EXECUTORS:
            valid = ", ".join(EXECUTORS)
            raise ConfigError(f"--executor must be one of {valid}, got {self.kind!r}")
        if self.cpus_per_run <= 0:
            raise ConfigError(f"cpus per run must be > 0, got {self.cpus_per_run}")


class LocalExecutor:
    """Runs in the driver's event loop; one backend per model, shared by all its runs (so
    one client and its limits)."""

    def __init__(self, *, models_file: str | None = None, transport=None) -> None:
        self.models_file, self.transport = models_file, transport
        self._backends: dict[str, tuple[AgentBackend, list[str]]] = {}

    def backend(self, model: str) -> tuple[AgentBackend, list[str]]:
        if model not in self._backends:
            self._backends[model] = backend_for(
                model, models_file=self.models_file, transport=self.transport
            )
        return self._backends[model]

    async def run(self, run: Run) -> dict:
        backend, secrets = self.backend(run.model) if run.needs_backend else (None, [])
        return await run.work(backend, secrets, Path(run.mcap))

    async def aclose(self) -> None:
        for backend, _ in self._backends.values():
            await backend.aclose()
        self._backends.clear()


def make_executor(
    options: ExecutorOptions | None, *, models_file: str | None = None, transport=None
) -> Executor:
    options = options or ExecutorOptions()
    if options.kind == "local":
        return LocalExecutor(models_file=models_file, transport=transport)
    if transport is not None:
        raise ConfigError("a test transport cannot travel to Ray workers")
    from orchestrator.studies.ray_executor import RayExecutor

    return RayExecutor(
        address=options.address,
        results=options.results,
        retries=options.retries,
        models_file=models_file,
        num_cpus=options.cpus_per_run,
    )
