"""One MCAP file per run: the typed records of :mod:`orchestrator.log.schema` as JSON messages,
each channel with its record's JSON Schema, written unchunked and flushed after every message
so that a killed run loses at most the message in flight; a reader that also recovers files
that were never finished."""

from __future__ import annotations

import functools
import json
import struct
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TypeVar

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

import orchestrator.timing as timing
from acjax.errors import AcjaxError
from orchestrator.log.schema import BY_TOPIC, RECORD_TYPES, Record

R = TypeVar("R", bound=Record)

PROFILE = "acjax"
TOPICS = {r.topic: r.description for r in RECORD_TYPES}
#: The bytes every MCAP file starts with
MAGIC = b"\x89MCAP0\r\n"


class LogError(AcjaxError):
    """A run log that cannot be read: missing, a folder, empty, not MCAP, or holding no
    record of what the reader needs (the message names the file and says which)."""


def check_no_secrets(text: str, secrets: list[str]) -> None:
    for secret in secrets:
        if secret and secret in text:
            raise ValueError("refusing to log a message that contains an API key")


@functools.cache
def _schema_bytes(record_type: type[Record]) -> bytes:
    """The JSON Schema written for a topic (made once per process: pydantic builds it anew
    on every call, which cost a sweep's event loop a few ms per run)."""
    schema = record_type.model_json_schema() | {"description": record_type.description}
    return json.dumps(schema).encode()


class RunLog:
    """Writes the run's messages; thread-safe; call :meth:`close` at the end."""

    def __init__(self, path: str | Path, *, secrets: list[str] | None = None) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[bytes] = open(self.path, "wb")  # noqa: SIM115
        self._writer = Writer(self._file, use_chunking=False, compression=CompressionType.NONE)
        self._writer.start(profile=PROFILE, library="acjax")
        self._channels: dict[str, int] = {}
        self._seq = 0
        self._lock = threading.Lock()
        self._secrets = [s for s in (secrets or []) if s]
        self._closed = False
        for record_type in RECORD_TYPES:
            sid = self._writer.register_schema(
                name=record_type.topic.strip("/").replace("/", "."),
                encoding="jsonschema",
                data=_schema_bytes(record_type),
            )
            self._channels[record_type.topic] = self._writer.register_channel(
                topic=record_type.topic, message_encoding="json", schema_id=sid
            )
        self._file.flush()

    def write(self, record: Record) -> None:
        """Append ``record`` to its topic (non-finite numbers are written as null)."""
        with timing.phase("log_io"):
            self._write(record)

    def _write(self, record: Record) -> None:
        data = record.model_dump_json()
        check_no_secrets(data, self._secrets)
        with self._lock:
            if self._closed:
                return
            now = time.time_ns()
            self._seq += 1
            self._writer.add_message(
                channel_id=self._channels[record.topic],
                log_time=now,
                publish_time=now,
                sequence=self._seq,
                data=data.encode(),
            )
            self._file.flush()

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._writer.finish()
            self._file.close()


@dataclass
class LoggedMessage:
    topic: str
    log_time: int
    sequence: int
    data: dict

    @property
    def record(self) -> Record:
        """The message as its topic's record (:mod:`orchestrator.log.schema`)."""
        return BY_TOPIC[self.topic].model_validate(self.data)


def read_log(path: str | Path) -> tuple[list[LoggedMessage], bool]:
    """All messages of an MCAP run log and whether the file was finished.

    A file cut off mid-write (a killed run) is read up to its last complete record. A path
    that is missing, a folder, empty or not an MCAP file is a :class:`LogError`.
    """
    messages: list[LoggedMessage] = []
    channels: dict[int, Channel] = {}
    complete = False
    path = Path(path)
    try:
        f = open(path, "rb")  # noqa: SIM115 - closed by the with below
    except FileNotFoundError:
        raise LogError(f"{path}: no such file (give a run's .mcap log)") from None
    except IsADirectoryError:
        raise LogError(f"{path} is a folder, not a run's .mcap log") from None
    except OSError as exc:
        raise LogError(f"cannot read {path}: {exc.strerror}") from None
    with f:
        head = f.read(len(MAGIC))
        if not head:
            raise LogError(f"{path} is empty, not a run's .mcap log")
        if head != MAGIC[: len(head)] or len(head) < len(MAGIC):
            raise LogError(f"{path} is not an MCAP file (give a run's .mcap log)")
        f.seek(0)
        reader = StreamReader(f, skip_magic=False)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    continue
                if isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is None:
                        continue
                    messages.append(
                        LoggedMessage(
                            channel.topic,
                            record.log_time,
                            record.sequence,
                            json.loads(record.data),
                        )
                    )
                elif type(record).__name__ == "Footer":
                    complete = True
        except (McapError, EOFError, ValueError, OSError, struct.error):
            pass  # a truncated tail: keep every complete record before it
    return messages, complete


def read_run_log(path: str | Path) -> tuple[list[LoggedMessage], bool]:
    """:func:`read_log` of a file that must hold a run: a :class:`LogError` when it holds no
    acjax record (an MCAP file of another tool, or one cut before its first record)."""
    messages, complete = read_log(path)
    if not any(m.topic in BY_TOPIC for m in messages):
        why = "was cut before its first record" if not complete else "holds no acjax run"
        raise LogError(f"{path} {why}: nothing to read")
    return messages, complete


def records(messages: list[LoggedMessage], record_type: type[R]) -> list[R]:
    """The messages of ``record_type``'s topic, parsed."""
    return [record_type.model_validate(m.data) for m in messages if m.topic == record_type.topic]
