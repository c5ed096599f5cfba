"""An MCAP file of bus messages: one channel per key, schemas registered once, bounded in size.

The file is chunked (zstd): a chunk reaches the disk whole when it is full (`CHUNK_BYTES`) or at
`flush()`, so a recorder killed with SIGKILL leaves a file whose complete chunks a reader still
reads (read.py); `finish()` writes the summary (statistics, indexes) after the last chunk, which is
what a clean stop (Ctrl-C, SIGTERM, a bound reached) leaves.

Alongside, unless `foxglove=False`, what Foxglove shows of the robots (scene.py: poses, frames,
tracks in the foxglove-sdk's protobuf schemas) on topics of their own beginning with `/`; `counts`
counts the bus messages only (`derived` the Foxglove ones).

Times are given by the caller (the bus adapter reads the clock): `log_time` the bus receive time,
`publish_time` the sample's own time where it has one (channels.own_time_ns), else the log time.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from mcap.writer import CompressionType, Writer

from lejon_bus.errors import InvalidInput
from services.recording import scene
from services.recording.channels import (
    MESSAGE_ENCODING,
    PROFILE,
    SCHEMA_ENCODING,
    own_time_ns,
    schema_of,
    stem_of,
)

CHUNK_BYTES = 256 * 1024
"""Uncompressed bytes per chunk: what a SIGKILL can lose at most (plus `flush` intervals)."""
MIN_BYTES = 4096
DERIVED_BYTES = 1024
"""Room kept for the Foxglove messages one bus message may bring (a pose, a transform, a segment)."""


@dataclass
class Counts:
    messages: int = 0
    bytes_in: int = 0
    """Payload bytes written (uncompressed)."""
    per_key: dict[str, int] = field(default_factory=dict)
    derived: int = 0
    """Foxglove messages written beside them."""
    last: dict[str, bytes] = field(default_factory=dict)
    """The last payload written per key (what a tool waiting for a known message looks at)."""


class RecordingWriter:
    """Writes bus messages to an MCAP file; `add` returns False once `max_bytes` is reached."""

    def __init__(
        self,
        out: Path | BinaryIO,
        max_bytes: int | None = None,
        chunk_bytes: int = CHUNK_BYTES,
        foxglove: bool = True,
    ) -> None:
        if max_bytes is not None and max_bytes < MIN_BYTES:
            raise InvalidInput("max-bytes", f"must be at least {MIN_BYTES}, got {max_bytes}")
        self._stream: BinaryIO = out.open("wb") if isinstance(out, Path) else out
        self._owns = isinstance(out, Path)
        self._writer = Writer(self._stream, chunk_size=chunk_bytes, compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library="lejon")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.max_bytes = max_bytes
        self.counts = Counts()
        self._chunk_bytes = chunk_bytes
        self.full = False
        self.finished = False
        self.scene = scene.Scene() if foxglove else None
        self._derived: dict[str, int] = {}
        self._schema_bytes = 0
        """The schemas' bytes, repeated in the summary."""

    def _channel(self, key: str) -> int:
        channel = self._channels.get(key)
        if channel is None:
            stem = stem_of(key)
            schema = 0
            if stem:
                schema = self._schemas.get(stem, 0)
                if not schema:
                    schema = self._writer.register_schema(stem, SCHEMA_ENCODING, schema_of(stem))
                    self._schema_bytes += len(schema_of(stem))
                    self._schemas[stem] = schema
            channel = self._writer.register_channel(key, MESSAGE_ENCODING, schema)
            self._channels[key] = channel
        return channel

    def size_bound(self) -> int:
        """An upper bound on the file's size if it were finished now: what is on disk, the chunk in
        progress uncompressed, and room for the summary."""
        channels = len(self._channels) + len(self._derived) + 8
        return self._stream.tell() + self._chunk_bytes + 64 * channels + self._schema_bytes

    def add(self, key: str, payload: bytes, log_time_ns: int) -> bool:
        """One message; False (nothing written) once the size bound would pass `max_bytes`."""
        if self.full or self.finished:
            return False
        room = len(payload) + (DERIVED_BYTES if self.scene is not None else 0)
        if self.max_bytes is not None and self.size_bound() + room > self.max_bytes:
            self.full = True
            return False
        own = own_time_ns(payload)
        self._writer.add_message(
            self._channel(key),
            log_time=log_time_ns,
            data=payload,
            publish_time=log_time_ns if own is None else own,
            sequence=self.counts.per_key.get(key, 0),
        )
        self.counts.messages += 1
        self.counts.bytes_in += len(payload)
        self.counts.per_key[key] = self.counts.per_key.get(key, 0) + 1
        self.counts.last[key] = payload
        if self.scene is not None:
            for derived in self.scene.feed(key, payload, log_time_ns):
                self._writer.add_message(
                    self._foxglove_channel(derived),
                    log_time=log_time_ns,
                    data=derived.data,
                    publish_time=log_time_ns,
                )
                self.counts.derived += 1
        return True

    def _foxglove_channel(self, derived: scene.Derived) -> int:
        channel = self._derived.get(derived.topic)
        if channel is None:
            schema = self._schemas.get(derived.schema, 0)
            if not schema:
                fox = scene.SCHEMAS[derived.schema]
                schema = self._writer.register_schema(fox.name, fox.encoding, bytes(fox.data))
                self._schema_bytes += len(fox.data)
                self._schemas[derived.schema] = schema
            channel = self._writer.register_channel(derived.topic, scene.MESSAGE_ENCODING, schema)
            self._derived[derived.topic] = channel
        return channel

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, data)

    def attach(self, name: str, data: bytes, log_time_ns: int, media_type: str = "application/json") -> None:
        self._writer.add_attachment(log_time_ns, log_time_ns, name, media_type, data)

    def flush(self) -> None:
        """The chunk in progress to the disk (readable after a SIGKILL from here on)."""
        if not self.finished:
            self._writer.flush()  # type: ignore[no-untyped-call]

    def finish(self) -> None:
        """The summary and the closing magic: a complete file."""
        if self.finished:
            return
        self.finished = True
        self._writer.finish()  # type: ignore[no-untyped-call]
        if self._owns:
            self._stream.close()
        elif not isinstance(self._stream, io.BytesIO):
            self._stream.flush()
