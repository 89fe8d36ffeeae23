"""The raw frames of a bench log as columns (numpy arrays), for the tools that read all of them.

``timing``, ``report``, ``export`` and ``replay`` read every ``/can/<bus>/frames`` record of a log; a walk log
has hundreds of thousands. Read in bulk (:meth:`bench.log.log_reader.BenchLogReader.read`) and turned into arrays
once, their figures are numpy expressions instead of a Python object per frame.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from functools import cached_property
from itertools import chain
from operator import itemgetter

import numpy as np

from bench.log.log_reader import BenchLogReader, LogRecords
from canbus.codec import BusCodec
from canbus.frame import Frame
from canbus.frame_length_bulk import CLASSIC_BYTES

FRAME_TOPIC_SUFFIX = "/frames"


@dataclass(frozen=True, eq=False)
class LoggedFrames:
    """Frames in log-time order: frame i is on bus ``buses[bus[i]]``; times in integer ns (``end_ns`` is the log
    time, the receive time); ``payload[i, :dlc[i]]`` its data bytes."""

    buses: tuple[str, ...]
    bus: np.ndarray
    frame_id: np.ndarray
    extended: np.ndarray
    fd: np.ndarray
    brs: np.ndarray
    dlc: np.ndarray
    payload: np.ndarray
    sender: list[str]
    queued_ns: np.ndarray
    start_ns: np.ndarray
    end_ns: np.ndarray

    def __len__(self) -> int:
        return len(self.sender)

    @cached_property
    def data(self) -> list[bytes]:
        """Every frame's data bytes."""
        flat = self.payload.tobytes()
        starts = range(0, len(flat), CLASSIC_BYTES)
        return [flat[a : a + n] for a, n in zip(starts, self.dlc.tolist(), strict=True)]

    def take(self, rows: np.ndarray) -> LoggedFrames:
        """The frames at ``rows`` (indices into these frames), in that order."""
        sender = self.sender
        picked = [sender[i] for i in rows.tolist()]
        columns = (self.bus, self.frame_id, self.extended, self.fd, self.brs, self.dlc, self.payload)
        times = (self.queued_ns[rows], self.start_ns[rows], self.end_ns[rows])
        return LoggedFrames(self.buses, *(c[rows] for c in columns), picked, *times)

    def bus_names(self) -> list[str]:
        """The bus of every frame."""
        return np.array(self.buses, dtype=object)[self.bus].tolist() if len(self) else []

    def signals(self, codec: BusCodec, message: str, names: Iterable[str]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The frames of DBC ``message`` on ``codec``'s bus decoded by the bench's codec (as the logger decodes
        them for the decoded channels): their log times [ns] and a float column per numeric signal of ``names``;
        frames the codec rejects are left out. Equal payloads are decoded once (a standing robot repeats most)."""
        info = codec.message(message)
        names = list(names)
        if codec.bus.name not in self.buses:
            return np.zeros(0, np.int64), {name: np.zeros(0) for name in names}
        rows = np.flatnonzero(
            (self.bus == self.buses.index(codec.bus.name))
            & (self.frame_id == info.frame_id)
            & (self.extended == info.is_extended_frame)
        )
        keys = np.concatenate([self.payload[rows], self.dlc[rows, None].astype(np.uint8)], axis=1)
        unique, inverse = np.unique(keys.view(np.dtype((np.void, keys.shape[1]))).ravel(), return_inverse=True)
        decoded = []
        for key in unique.tolist():  # the codec's checks and counts, once per distinct payload
            result = codec.decode(Frame(codec.bus.name, info.frame_id, key[: key[-1]], 0, info.is_extended_frame))
            decoded.append(None if result is None else result.signals)
        ok = np.array([d is not None for d in decoded], dtype=bool)
        valid = [d for d in decoded if d is not None]
        position = np.cumsum(ok) - 1  # of a distinct payload among the valid ones
        keep = ok[inverse.ravel()]
        at = position[inverse.ravel()[keep]]
        columns = {name: np.array([d[name] for d in valid], dtype=float)[at] for name in names}
        return self.end_ns[rows[keep]], columns


def frame_topics(log: BenchLogReader, buses: Iterable[str] | None = None) -> list[str]:
    """The log's raw-frame topics (of ``buses``, default all)."""
    wanted = set(buses) if buses is not None else None
    return [
        t
        for t in log.topics
        if t.startswith("/can/") and t.endswith(FRAME_TOPIC_SUFFIX) and (wanted is None or t.split("/")[2] in wanted)
    ]


def logged_frames(log: BenchLogReader, buses: Iterable[str] | None = None) -> LoggedFrames:
    """The raw frames of the log (of ``buses``, default all), checked, in log-time order."""
    topics = frame_topics(log, buses)
    return frames_of(log.read(topics, columns=topics))


def frames_of(found: LogRecords) -> LoggedFrames:
    """The frame records of a :class:`~bench.log.log_reader.LogRecords` (records of other topics are left out):
    those read as templates (``read(..., columns=...)``) column by column, the others record by record."""
    frame_channels = {c: t.split("/")[2] for c, t in found.channel_topics.items() if t.endswith(FRAME_TOPIC_SUFFIX)}
    is_frame = np.isin(found.channel, list(frame_channels))
    rows = np.flatnonzero(is_frame) if not is_frame.all() else np.arange(len(found))
    n = len(rows)
    position = np.full(len(found), -1, np.int64)  # of a record among the frames
    position[rows] = np.arange(n)
    buses = tuple(sorted(set(frame_channels.values())))
    code = np.zeros(max(frame_channels, default=0) + 1, dtype=np.int64)
    for channel, bus in frame_channels.items():
        code[channel] = buses.index(bus)
    columns = {key: np.zeros(n, dtype) for key, dtype in _COLUMNS.items()}
    dlc = np.zeros(n, np.int64)
    payload = np.zeros((n, CLASSIC_BYTES), np.uint8)
    sender = np.empty(n, dtype=object)
    templated = found.templated.taken(rows, len(found)) if found.templated is not None else None
    done = templated.mask(n) if templated is not None else np.zeros(n, bool)
    groups = (
        zip(templated.rows, templated.templates, templated.paths, templated.values, strict=True) if templated else ()
    )
    for at, template, paths, values in groups:
        for key in _COLUMNS:
            column = columns[key]
            column[at] = values[:, paths.index((key,))] if (key,) in paths else template[key]
        size = len(template["data"])
        dlc[at] = size
        payload[at, :size] = values[:, [paths.index(("data", j)) for j in range(size)]]
        sender[at] = template["sender"]
    rest = np.flatnonzero(~done)
    if len(rest):  # the records read one by one
        records = itemgetter(*rows[rest].tolist())(found.records)
        records = records if len(rest) > 1 else (records,)
        m = len(records)
        for key, dtype in _COLUMNS.items():
            columns[key][rest] = np.fromiter(map(itemgetter(key), records), dtype, m)
        lists = list(map(itemgetter("data"), records))
        sizes = np.fromiter(map(len, lists), np.int64, m)
        dlc[rest] = sizes
        block = np.zeros((m, CLASSIC_BYTES), np.uint8)
        block[np.arange(CLASSIC_BYTES) < sizes[:, None]] = np.fromiter(
            chain.from_iterable(lists), np.uint8, int(sizes.sum())
        )
        payload[rest] = block
        sender[rest] = list(map(itemgetter("sender"), records))
    return LoggedFrames(
        buses=buses,
        bus=code[found.channel[rows]] if n else np.zeros(0, np.int64),
        frame_id=columns["id"],
        extended=columns["extended"],
        fd=columns["fd"],
        brs=columns["brs"],
        dlc=dlc,
        payload=payload,
        sender=sender.tolist(),
        queued_ns=columns["queued_ns"],
        start_ns=columns["start_ns"],
        end_ns=found.log_time_ns[rows],
    )


_COLUMNS = {"id": np.int64, "extended": bool, "fd": bool, "brs": bool, "queued_ns": np.int64, "start_ns": np.int64}
