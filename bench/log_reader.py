"""Reading the bench's MCAP logs with the ``mcap`` reader, with one clear error for a file that is not one.

A log of a bench that was killed has no summary section; :func:`open_log` then says to run
``johnnie-bench recover`` instead of failing deep inside the reader.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader

MCAP_MAGIC = b"\x89MCAP0\r\n"
BENCH_LIBRARY = "johnnie-bench"  # the MCAP header's library of every log the bench writes


class LogReadError(Exception):
    """A file that is not a readable bench log; the message names the file and what to do."""


@dataclass(frozen=True)
class LogMessage:
    topic: str
    log_time_ns: int
    publish_time_ns: int
    data: dict


class BenchLogReader:
    """A finished bench log (with summary). Iterate messages by topic, read metadata and attachments."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        try:
            head = self.path.read_bytes()[: len(MCAP_MAGIC)]
        except OSError as exc:
            raise LogReadError(f"{self.path}: cannot read: {exc.strerror}") from None
        if head != MCAP_MAGIC:
            raise LogReadError(f"{self.path}: not an MCAP file")
        try:
            with open(self.path, "rb") as f:
                reader = make_reader(f)
                self.summary = reader.get_summary()
                library = reader.get_header().library
                self.metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        except (McapError, ValueError, KeyError, EOFError, OSError, struct.error) as exc:
            raise LogReadError(f"{self.path}: damaged MCAP ({exc}); try: johnnie-bench recover {self.path}") from None
        if self.summary is None:
            raise LogReadError(f"{self.path}: the log was not finished (no summary); run: johnnie-bench recover")
        if not library.startswith(BENCH_LIBRARY):  # another program's records would fail deep in the readers
            raise LogReadError(f"{self.path}: not a bench log (an MCAP written by {library!r})")

    @property
    def topics(self) -> list[str]:
        return sorted(c.topic for c in self.summary.channels.values())

    def message_counts(self) -> dict[str, int]:
        stats = self.summary.statistics
        counts = stats.channel_message_counts if stats else {}
        return {c.topic: counts.get(cid, 0) for cid, c in self.summary.channels.items()}

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[LogMessage]:
        """Messages in log-time order, JSON-decoded."""
        try:
            with open(self.path, "rb") as f:
                reader = make_reader(f)
                for _, channel, message in reader.iter_messages(
                    topics=list(topics) if topics else None, log_time_order=True
                ):
                    yield LogMessage(channel.topic, message.log_time, message.publish_time, json.loads(message.data))
        except (McapError, ValueError, KeyError, EOFError) as exc:
            raise LogReadError(f"{self.path}: damaged MCAP while reading messages ({exc})") from None

    def attachments(self) -> dict[str, bytes]:
        with open(self.path, "rb") as f:
            return {a.name: a.data for a in make_reader(f).iter_attachments()}
