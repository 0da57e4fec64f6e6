"""One MCAP file per run: JSON messages with JSON schemas, written unchunked and flushed
after every message so that a killed run loses at most the message in flight; a reader
that also recovers files that were never finished."""

from __future__ import annotations

import json
import math
import struct
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

PROFILE = "acjax"
TOPICS = {
    "/run/config": "Run configuration (models, plant, scenarios); never holds secrets",
    "/agent/call": "One agent call: messages, raw text, parsed JSON, repairs, usage",
    "/eval/proposal": "One evaluated proposal with its Monte Carlo metric summary",
    "/eval/trajectory": "Downsampled mean trajectories of a scenario's best proposal",
    "/workflow/event": "Scenario start, termination, juror decision, controller switch",
    "/run/summary": "Final summary of the run",
}
_OPEN_SCHEMA = {"type": "object"}
_SECRET_MARKERS = ("api_key", "authorization", "bearer ")


def _clean(value: Any) -> Any:
    """JSON-safe: non-finite floats become None; tuples become lists."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return _clean(value.item())
    return value


def _item(value: Any) -> Any:
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return value.item()
    raise TypeError(f"cannot log a {type(value).__name__}")


def check_no_secrets(text: str, secrets: list[str]) -> None:
    for secret in secrets:
        if secret and secret in text:
            raise ValueError("refusing to log a message that contains an API key")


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
        for topic, description in TOPICS.items():
            schema = dict(_OPEN_SCHEMA, description=description)
            sid = self._writer.register_schema(
                name=topic.strip("/").replace("/", "."),
                encoding="jsonschema",
                data=json.dumps(schema).encode(),
            )
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding="json", schema_id=sid
            )
        self._file.flush()

    def write(self, topic: str, payload: dict) -> None:
        try:  # fast path: json's C encoder; numpy scalars through `default`
            data = json.dumps(payload, ensure_ascii=False, allow_nan=False, default=_item)
        except ValueError:  # a non-finite float somewhere: clean the whole payload
            data = json.dumps(_clean(payload), ensure_ascii=False, allow_nan=False)
        check_no_secrets(data, self._secrets)
        with self._lock:
            if self._closed:
                return
            now = time.time_ns()
            self._seq += 1
            self._writer.add_message(
                channel_id=self._channels[topic],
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


def read_log(path: str | Path) -> tuple[list[LoggedMessage], bool]:
    """All messages of an MCAP run log and whether the file was finished.

    A file cut off mid-write (a killed run) is read up to its last complete record.
    """
    messages: list[LoggedMessage] = []
    channels: dict[int, Channel] = {}
    complete = False
    with open(path, "rb") as f:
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


def iter_topic(messages: list[LoggedMessage], topic: str) -> Iterator[dict]:
    return (m.data for m in messages if m.topic == topic)
