"""``acjax sweep``: every (model, seed) design run of a study, one MCAP per run, through the
study driver (concurrent runs, resume after a crash, replay without network, progress)."""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path

from orchestrator.llm.models import check_model_names
from orchestrator.options import RunConfig
from orchestrator.paper.workflow import run_ladder
from orchestrator.studies.driver import Run, StudyResult, read_manifest, run_study
from orchestrator.studies.executors import ExecutorOptions, make_executor
from orchestrator.studies.progress import Progress

DEFAULT_CONCURRENCY_PER_MODEL = 8


@dataclass
class SweepConfig:
    """A study: ``run`` (every option of a design run) for each model and seed; each run's
    model, seed and log path are set by the sweep."""

    run: RunConfig
    models: list[str]
    seeds: int = 10
    out: str = "sweeps/run"
    concurrency_per_model: int = DEFAULT_CONCURRENCY_PER_MODEL
    replay: str | None = None
    executor: ExecutorOptions | None = None  #: None: local
    #: move the results already in ``out`` aside and start afresh (else they are resumed)
    fresh: bool = False

    def run_config(self, model: str, seed: int) -> RunConfig:
        out = str(run_path(self.out, model, seed))
        return self.run.replace(model=model, seed=seed, out=out, shared_dir=self.shared_dir())

    def shared_dir(self) -> str | None:
        """Where the runs share each scenario's LQR reference and best input: the study's
        ``shared`` folder, unless they run on Ray nodes that send their results back (no
        shared storage: each worker process then shares among the runs it executes)."""
        executor = self.executor
        if executor is not None and executor.kind == "ray" and executor.results == "driver":
            return None
        return str((Path(self.out) / "shared").resolve())

    def study(self) -> dict:
        """What the manifest says of the study."""
        return {"kind": "sweep", "models": self.models, "seeds": self.seeds,
                **self.definition()}  # fmt: skip

    def definition(self) -> dict:
        """What defines each run's result: every run option but the model, seed and log
        path (which pick the run) and the models file (which says where a model is)."""
        run = {k: v for k, v in self.run.public().items()
               if k not in ("model", "seed", "out", "models_file", "shared_dir")}  # fmt: skip
        return {"kind": "sweep", **run}


def run_path(out: str | Path, model: str, seed: int) -> Path:
    return Path(out) / model / f"seed{seed}.mcap"


async def design_run(config: RunConfig, replay: str | None, backend, secrets, path) -> dict:
    """One sweep run (a study's work): the design run of ``config`` logged to ``path``,
    replayed from ``replay``, or resumed from what ``path`` already records."""
    config = config.replace(out=str(path))
    if replay:
        summary = await run_ladder(config, replay=replay)
    else:
        summary = await run_ladder(config, backend=backend, secrets=secrets, resume=True)
    return json.loads(summary.model_dump_json())  # strict JSON: a time never reached is null


async def run_sweep(
    config: SweepConfig, *, transport=None, show_progress: bool = True
) -> StudyResult:
    """Run (or resume, or replay) every (model, seed); returns the study's results."""
    check_model_names(config.models, config.run.models_file)
    if config.replay:
        read_manifest(config.replay)  # a study folder, or a ConfigError saying what it is not
    runs = []
    for model in config.models:
        for seed in range(config.seeds):
            replay = str(run_path(config.replay, model, seed)) if config.replay else None
            runs.append(Run(
                key=f"{model}/seed{seed}", model=model, mcap=str(run_path(config.out, model, seed)),
                work=functools.partial(design_run, config.run_config(model, seed), replay),
                labels={"seed": seed}, needs_backend=replay is None,
            ))  # fmt: skip
    executor = make_executor(config.executor, models_file=config.run.models_file,
                             transport=transport)  # fmt: skip
    progress = Progress({m: config.seeds for m in config.models}) if show_progress else None
    result = await run_study(
        config.out, config.study(), runs, executor,
        concurrency=config.concurrency_per_model, definition=config.definition(),
        fresh=config.fresh, resume=not config.replay, progress=progress,
    )  # fmt: skip
    result.last_run["replay"] = config.replay
    return result

