"""Reading the bench's MCAP logs with the ``mcap`` reader, with one clear error for a file that is not one.

A log of a bench that was killed has no summary section; the reader then says to run ``johnnie-bench recover``
instead of failing deep inside the reader. Every record is checked against the bench's schema of its channel
(:mod:`bench.telemetry_schemas`, the raw-frame schema, the DBC message's for decoded signals) before anyone
indexes it, so a bench-stamped log with a wrongly shaped record is one :class:`LogReadError` naming the file,
the channel, the log time and the key — not a KeyError deep inside ``timing`` or ``report``.
"""

from __future__ import annotations

import json
import struct
import tempfile
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message

from bench.mcap_log import FRAME_SCHEMA, message_schema
from bench.record_schema import RecordSchema
from bench.telemetry_schemas import SCHEMAS
from canbus.matrix import CommunicationMatrix

MCAP_MAGIC = b"\x89MCAP0\r\n"
BENCH_LIBRARY = "johnnie-bench"  # the MCAP header's library of every log the bench writes


class LogReadError(Exception):
    """A file that is not a readable bench log; the message names the file and what to do."""


@dataclass(frozen=True, slots=True)
class _ChannelCheck:
    schema: RecordSchema
    accepts: Callable[[object], bool]  # the schema's fast check, one attribute away
    frames: bool  # a raw-frame channel: also queued_ns <= start_ns <= log time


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
        self._matrix: CommunicationMatrix | None = None
        self._checks: dict[int, _ChannelCheck] = {}

    @property
    def topics(self) -> list[str]:
        return sorted(c.topic for c in self.summary.channels.values())

    def message_counts(self) -> dict[str, int]:
        stats = self.summary.statistics
        counts = stats.channel_message_counts if stats else {}
        return {c.topic: counts.get(cid, 0) for cid, c in self.summary.channels.items()}

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[LogMessage]:
        """Messages in log-time order, JSON-decoded, each checked against its channel's schema (a walk log has
        hundreds of thousands: the loop is kept lean)."""
        checks = self._checks
        try:
            with open(self.path, "rb") as f:
                reader = make_reader(f)
                for _, channel, message in reader.iter_messages(
                    topics=list(topics) if topics else None, log_time_order=True
                ):
                    check = checks.get(channel.id) or self._check_of(channel)
                    try:
                        record = json.loads(message.data)
                    except (ValueError, RecursionError) as exc:
                        raise self._bad_record(channel, message, f"not a JSON record ({exc})") from None
                    if not check.accepts(record) or (
                        check.frames and not record["queued_ns"] <= record["start_ns"] <= message.log_time
                    ):
                        self._reject(check, channel, message, record)
                    yield LogMessage(channel.topic, message.log_time, message.publish_time, record)
        except (McapError, ValueError, KeyError, EOFError) as exc:
            raise LogReadError(f"{self.path}: damaged MCAP while reading messages ({exc})") from None

    def attachments(self) -> dict[str, bytes]:
        with open(self.path, "rb") as f:
            return {a.name: a.data for a in make_reader(f).iter_attachments()}

    def matrix(self) -> CommunicationMatrix:
        """The communication matrix of the DBC files attached to the log (the shipped one if it has none), so a
        log is read with the matrix it was recorded with."""
        if self._matrix is None:
            dbcs = {name: data for name, data in self.attachments().items() if name.endswith(".dbc")}
            if not dbcs:
                self._matrix = CommunicationMatrix.load()
            else:
                with tempfile.TemporaryDirectory() as tmp:
                    paths = []
                    for name in sorted(dbcs):
                        path = Path(tmp) / name
                        path.write_bytes(dbcs[name])
                        paths.append(path)
                    self._matrix = CommunicationMatrix.load(paths)
        return self._matrix

    def _reject(self, check: _ChannelCheck, channel: Channel, message: Message, record: object) -> None:
        """Raise the :class:`LogReadError` of a record that failed the fast check (if jsonschema agrees)."""
        error = check.schema.error(record)
        if error is not None:
            raise self._bad_record(channel, message, error)
        if check.frames and not record["queued_ns"] <= record["start_ns"] <= message.log_time:
            raise self._bad_record(channel, message, "queued_ns, start_ns: not queued_ns <= start_ns <= log time")

    def schema(self, topic: str) -> dict:
        """The schema the records of ``topic`` are checked against: ``/can/<bus>/frames`` raw frames,
        ``/can/<bus>/<MESSAGE>`` the DBC message's signals (the log's own DBC files), else the telemetry schema
        of the topic. Any other topic is refused: the readers pick channels by topic and would take it for one
        of the bench's."""
        if topic.startswith("/can/"):
            return self._can_schema(topic)
        if topic in SCHEMAS:
            return SCHEMAS[topic]
        raise LogReadError(f"{self.path}: channel {topic!r} is not one of the bench's channels")

    def _check_of(self, channel: Channel) -> _ChannelCheck:
        schema = self.schema(channel.topic)
        record_schema = RecordSchema(schema)
        check = _ChannelCheck(record_schema, record_schema.accepts, schema is FRAME_SCHEMA)
        self._checks[channel.id] = check
        return check

    def _can_schema(self, topic: str) -> dict:
        _, _, bus, *name = topic.split("/")
        buses = self.matrix().buses
        if len(name) != 1 or bus not in buses:
            raise LogReadError(f"{self.path}: channel {topic!r} is none of /can/<bus>/frames, /can/<bus>/<message>")
        if name[0] == "frames":
            return FRAME_SCHEMA
        try:
            return message_schema(buses[bus].db.get_message_by_name(name[0]))
        except KeyError:
            error = f"{self.path}: channel {topic!r}: no message {name[0]!r} on {bus} in the log's DBC files"
            raise LogReadError(error) from None

    def _bad_record(self, channel: Channel, message: Message, error: str) -> LogReadError:
        text = f"{self.path}: channel {channel.topic}, log time {message.log_time / 1e9:.9f} s: {error}"
        return LogReadError(" ".join(text.split()))  # one line, whatever the record's keys and values hold
