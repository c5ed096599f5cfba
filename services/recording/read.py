"""A recording read back: every message in file order, its metadata and attachments; tolerant of a
file cut short (a recorder killed with SIGKILL): what the complete chunks hold is returned and
`complete` says whether the summary was there.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader
from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from lejon_bus.errors import InvalidInput


@dataclass(frozen=True)
class Recorded:
    key: str
    payload: bytes
    log_time_ns: int
    publish_time_ns: int
    schema: str
    """The channel's schema name (the stem in schemas/json/), "" for none."""


@dataclass
class Recording:
    messages: list[Recorded] = field(default_factory=list)
    schemas: dict[str, bytes] = field(default_factory=dict)
    """Schema name → its JSON Schema text, as registered in the file."""
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    complete: bool = False
    """The file ends with its footer (finished cleanly); False: cut short, read as far as it goes."""
    error: str = ""

    def bus(self) -> list[Recorded]:
        """The bus messages (lejON's keys), without the Foxglove topics written beside them."""
        return [m for m in self.messages if m.key.startswith("lejon/")]

    def keys(self) -> list[str]:
        return list(dict.fromkeys(m.key for m in self.bus()))

    def robots(self) -> list[str]:
        return list(dict.fromkeys(m.key.split("/")[1] for m in self.bus() if m.key.count("/") >= 2))


def _records(path: Path) -> Iterator[object]:
    with path.open("rb") as f:
        yield from StreamReader(f, skip_magic=False).records


def read_recording(path: Path) -> Recording:
    """Every message of the file in file order (the order they were received); a truncated file
    gives what its complete chunks hold."""
    if not path.is_file():
        raise InvalidInput("recording", f"no such file: {path}")
    out = Recording()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    try:
        for record in _records(path):
            if isinstance(record, Schema):
                schemas[record.id] = record
                out.schemas[record.name] = record.data
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels[record.channel_id]
                schema = schemas.get(channel.schema_id)
                out.messages.append(
                    Recorded(
                        channel.topic,
                        bytes(record.data),
                        record.log_time,
                        record.publish_time,
                        schema.name if schema else "",
                    )
                )
            elif isinstance(record, Metadata):
                out.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Attachment):
                out.attachments[record.name] = bytes(record.data)
            elif isinstance(record, Footer):
                out.complete = True
    except (McapError, EOFError, KeyError, ValueError, OSError) as error:
        out.error = f"{type(error).__name__}: {error}"
    except Exception as error:  # the mcap reader raises struct.error on a record cut mid-way
        out.error = f"{type(error).__name__}: {error}"
    if not out.messages and not out.complete and not out.schemas:
        raise InvalidInput("recording", f"{path} is not an MCAP recording ({out.error or 'empty'})")
    return out


__all__ = ["NonSeekingReader", "Recorded", "Recording", "read_recording"]
