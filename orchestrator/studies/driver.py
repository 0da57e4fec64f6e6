"""The one study driver: every run of a study (a sweep's models x seeds, a ControlEval
study's models x tasks x trials) on an executor, with one resume rule, one progress
reporter, one per-model failure rule and one output convention.

A study directory holds ``tasks.jsonl`` (every status change of a run, one JSON line
appended and flushed: what a rerun resumes from; a line cut by a crash is skipped, the last
line of a run wins) and ``manifest.json`` (the study, and every run's status, MCAP, failure
reason and result, rewritten atomically within ``MANIFEST_INTERVAL_S`` of a change and at
the end). A run that failed on an internal error (a bug) keeps its traceback in
``tracebacks/KEY.txt``. A rerun skips every run whose last status is ``done``; the others run
again (a design run resumes from its recorded answers)."""

from __future__ import annotations

import asyncio
import json
import os
import re
import time
import traceback
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol

from pydantic import BaseModel, ConfigDict, Field

from acjax.errors import AcjaxError, ConfigError
from orchestrator.llm.errors import LLMError
from orchestrator.studies.progress import Progress

RESULTS = "tasks.jsonl"
MANIFEST = "manifest.json"
#: The folder of a study (beside its manifest) that keeps the traceback of every run that
#: failed on an internal error
TRACEBACKS = "tracebacks"
MANIFEST_INTERVAL_S = 2.0
#: Statuses of an endpoint whose key or account is refused: every later run of that model
#: fails at once with the same reason (the others carry on).
MODEL_FATAL_STATUS = (401, 402, 403)

#: A run's work: ``await work(backend, secrets, mcap_path)`` -> its JSON result. A module-level
#: function (or a functools.partial of one), so that it travels to other processes.
Work = Callable[[Any, list[str], Path], Awaitable[dict]]


class RunLost(RuntimeError):
    """A run whose process was lost (a Ray worker that died on every try): neither the
    user's input nor a bug in acjax, so the study keeps no traceback of it."""


@dataclass(frozen=True)
class Run:
    """One run of a study: its key (unique in the study), model, MCAP path, the labels its
    manifest entry carries (seed; file, id, trial, category) and its work. ``needs_backend``
    False: it answers from a recording (replay) and needs no endpoint."""

    key: str
    model: str
    mcap: str
    work: Work
    labels: dict[str, Any] = field(default_factory=dict)
    needs_backend: bool = True


class RunEntry(BaseModel):
    """One run of a study as the manifest records it: its model and labels (a sweep's seed;
    a ControlEval task's file, id, trial and category), status, MCAP, and its result (the
    run's summary or the task's outcome, as JSON) or why it failed."""

    model_config = ConfigDict(extra="allow")
    model: str
    status: Literal["running", "done", "failed"]
    mcap: str
    seed: int | None = None
    file: str | None = None
    id: int | None = None
    trial: int | None = None
    category: str | None = None
    started: float | None = None
    error: str | None = None
    #: a run that failed on an internal error (a bug, not the user's input nor the
    #: endpoint): its traceback's file, relative to the study folder
    traceback: str | None = None
    result: dict[str, Any] | None = None


class StudyResult(BaseModel):
    """A study's results; its JSON is the manifest: what the study is, what defines its
    results, every run by key, and the last invocation's wall time and per-model errors."""

    model_config = ConfigDict(extra="allow")
    study: dict[str, Any]
    definition: dict[str, Any] | None = None  #: absent in manifests of older versions
    runs: dict[str, RunEntry] = Field(default_factory=dict)
    last_run: dict[str, Any] = Field(default_factory=dict)

    @property
    def wall_s(self) -> float:
        return float(self.last_run.get("wall_s", 0.0))

    def done(self) -> dict[str, RunEntry]:
        return {k: r for k, r in self.runs.items() if r.status == "done"}

    def failed(self) -> dict[str, RunEntry]:
        return {k: r for k, r in self.runs.items() if r.status != "done"}

    def select(self, keys) -> StudyResult:
        """The same study with only the runs of ``keys`` (those one invocation asked for)."""
        keys = set(keys)
        return self.model_copy(update={"runs": {k: r for k, r in self.runs.items() if k in keys}})


class Executor(Protocol):
    async def run(self, run: Run) -> dict:
        """Execute ``run`` (its MCAP ends at ``run.mcap``); its result."""

    async def aclose(self) -> None: ...


def read_manifest(out: str | Path) -> dict:
    """The manifest of the study folder ``out``; a ConfigError that names what is wrong when
    ``out`` is missing, not a folder, not a study's, or its manifest is damaged."""
    folder = Path(out)
    if not folder.exists():
        raise ConfigError(f"{folder}: no such folder (give a study's --out folder)")
    if not folder.is_dir():
        raise ConfigError(f"{folder} is not a folder (give a study's --out folder)")
    path = folder / MANIFEST
    if not path.is_file():
        raise ConfigError(
            f"{folder} is not a study folder: it has no {MANIFEST} (give the --out folder of "
            "'acjax sweep' or 'acjax controleval')"
        )
    try:
        data = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError):
        data = None
    if not isinstance(data, dict) or not isinstance(data.get("runs"), dict):
        raise ConfigError(f"{path} is not a study manifest (damaged: rerun the study)")
    return data


def read_entries(out: str | Path) -> dict[str, dict]:
    """The last recorded entry of every run under ``out`` (from ``tasks.jsonl``)."""
    path = Path(out) / RESULTS
    entries: dict[str, dict] = {}
    if not path.exists():
        return entries
    for line in path.read_text().splitlines():
        try:
            entry = json.loads(line)
        except ValueError:
            continue  # cut by a crash
        if isinstance(entry, dict) and "key" in entry:
            entries[entry["key"]] = entry
    return entries


def failure_reason(exc: BaseException) -> str:
    """A failed run's reason in a sentence, as the manifest, the tables and the progress
    lines give it: the error's own message (which says what to do), else what kind of error
    it was in words."""
    message = str(exc).strip()
    if not message:
        words = re.sub(r"(?<!^)(?=[A-Z])", " ", type(exc).__name__).lower()
        message = f"an unexpected {words} with no message"
    return message[0].upper() + message[1:] + ("" if message.endswith(".") else ".")


def _as_json(value: Any) -> Any:
    return json.loads(json.dumps(value, default=str))


def definition_changes(out: str | Path, definition: dict) -> list[str]:
    """The fields of ``definition`` (what defines a study's results) that differ from those
    the study in ``out`` recorded, as ``field: old -> new``; none for a new folder. A
    manifest of a version that recorded no definition is compared by its study's fields."""
    path = Path(out) / MANIFEST
    if not path.is_file():
        return []
    manifest = read_manifest(out)
    old = manifest.get("definition") or manifest.get("study") or {}
    new = _as_json(definition)
    keys = [k for k in new if k in old] if "definition" not in manifest else {**old, **new}
    return [f"{k}: {json.dumps(old.get(k))} -> {json.dumps(new.get(k))}"
            for k in keys if old.get(k) != new.get(k)]  # fmt: skip


def prepare_study_dir(out: str | Path, definition: dict, *, fresh: bool = False) -> None:
    """Make ``out`` ready for the study ``definition``: a new or matching folder is resumed;
    with ``fresh`` an existing one is moved aside to ``OUT.old-TIME`` (nothing is deleted);
    else a folder holding another study's results is a ConfigError naming what differs."""
    folder = Path(out)
    if fresh and folder.exists() and any(folder.iterdir()):
        aside = folder.with_name(f"{folder.name}.old-{time.strftime('%Y%m%d-%H%M%S')}")
        n = 1
        while aside.exists():
            n += 1
            aside = aside.with_name(f"{folder.name}.old-{time.strftime('%Y%m%d-%H%M%S')}-{n}")
        folder.rename(aside)
        return
    changes = definition_changes(folder, definition)
    if changes:
        raise ConfigError(
            f"{folder} holds the results of another study ({'; '.join(changes)}): choose "
            "another --out, or pass --fresh to move the old results aside and start afresh"
        )


class StudyStore:
    """``tasks.jsonl`` and ``manifest.json`` of one study directory; ``definition``: what
    defines its runs' results (a rerun resumes only a study of the same definition)."""

    def __init__(self, out: Path, study: dict, definition: dict | None = None) -> None:
        self.out = out
        out.mkdir(parents=True, exist_ok=True)
        self.entries = read_entries(out)
        self.manifest: dict[str, Any] = {"study": study, "runs": {}}
        if definition is not None:
            self.manifest["definition"] = _as_json(definition)
        self.manifest["runs"] = {k: self._public(e) for k, e in self.entries.items()}
        self._file = open(out / RESULTS, "a")  # noqa: SIM115
        if self._file.tell() and not (out / RESULTS).read_bytes().endswith(b"\n"):
            self._file.write("\n")  # end a line a crash cut, or the next would join it
        self.dirty = False
        self.save()

    @staticmethod
    def _public(entry: dict) -> dict:
        return {k: v for k, v in entry.items() if k != "key"}

    def set(self, run: Run, status: str, **data) -> None:
        entry = {"key": run.key, "model": run.model, **run.labels, "status": status,
                 "mcap": run.mcap, **data}  # fmt: skip
        self.entries[run.key] = entry
        self.manifest["runs"][run.key] = self._public(entry)
        self._file.write(json.dumps(entry, default=str) + "\n")
        self._file.flush()
        self.dirty = True

    def keep_traceback(self, run: Run, exc: BaseException) -> str:
        """Write ``exc``'s traceback to ``tracebacks/KEY.txt`` in the study folder; that
        path, relative to the folder."""
        name = Path(TRACEBACKS) / (re.sub(r"[^\w.-]+", "_", run.key) + ".txt")
        (self.out / name).parent.mkdir(exist_ok=True)
        (self.out / name).write_text("".join(traceback.format_exception(exc)))
        return str(name)

    def save(self) -> None:
        """Write the manifest atomically (a temporary file, then a rename): a crash leaves
        the old manifest or the new one, never half of one."""
        self.dirty = False
        tmp = self.out / (MANIFEST + ".tmp")
        tmp.write_text(json.dumps(self.manifest, indent=2, default=str) + "\n")
        os.replace(tmp, self.out / MANIFEST)

    async def keep_saved(self) -> None:
        """Rewrite the manifest every ``MANIFEST_INTERVAL_S`` while it has changed."""
        while True:
            await asyncio.sleep(MANIFEST_INTERVAL_S)
            if self.dirty:
                self.save()

    def close(self) -> None:
        self.save()
        self._file.close()


async def run_study(
    out: str | Path,
    study: dict,
    runs: list[Run],
    executor: Executor,
    *,
    concurrency: int,
    definition: dict | None = None,
    fresh: bool = False,
    resume: bool = True,
    progress: Progress | None = None,
) -> StudyResult:
    """Run (or resume) every run of ``runs``, ``concurrency`` of each model at a time, one
    failing never stopping the others; returns the study's results (the manifest).
    ``definition``: what defines the runs' results; a folder holding
    a study of another definition is refused, or with ``fresh`` moved aside
    (:func:`prepare_study_dir`)."""
    try:
        if definition is not None:
            prepare_study_dir(out, definition, fresh=fresh)
        store = StudyStore(Path(out), study, definition)
    except BaseException:
        await executor.aclose()
        raise
    models = dict.fromkeys(r.model for r in runs)
    semaphores = {m: asyncio.Semaphore(concurrency) for m in models}
    model_errors: dict[str, str] = {}
    started = time.monotonic()

    async def one(run: Run) -> None:
        previous = store.entries.get(run.key, {})
        if resume and previous.get("status") == "done":
            if progress:
                progress.finished(run.model, previous.get("result"))
            return
        async with semaphores[run.model]:
            store.set(run, "running", started=time.time())
            try:
                if run.model in model_errors:  # the endpoint refused this model's key
                    raise LLMError(model_errors[run.model], model=run.model)
                result = await executor.run(run)
            except Exception as exc:  # one failed run never stops the others
                reason = failure_reason(exc)
                status = getattr(exc, "status_code", 0) if isinstance(exc, LLMError) else 0
                if status in MODEL_FATAL_STATUS:
                    model_errors.setdefault(run.model, reason)
                where = {}
                if not isinstance(exc, AcjaxError | RunLost):  # a bug: keep its traceback
                    where["traceback"] = store.keep_traceback(run, exc)
                    reason = f"Internal error (a bug; traceback in {where['traceback']}): {reason}"
                store.set(run, "failed", error=reason, **where)
                if progress:
                    progress.failed(run.model, f"{run.key}: {reason}")
                return
            result["mcap"] = run.mcap
            store.set(run, "done", result=result)
            if progress:
                progress.finished(run.model, result)

    if progress:
        progress.start()
    saver = asyncio.get_running_loop().create_task(store.keep_saved())
    try:
        await asyncio.gather(*(one(r) for r in runs))
    finally:
        saver.cancel()
        await executor.aclose()
        if progress:
            progress.stop()
        store.manifest["last_run"] = {
            "wall_s": round(time.monotonic() - started, 3),
            "model_errors": model_errors,
        }
        store.close()
    return StudyResult.model_validate(store.manifest)
