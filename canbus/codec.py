"""Encode and decode the bench's frames by their DBC, counting bad input instead of raising it.

A control loop must never die of a frame: an unknown id, a wrong DLC or a value outside the DBC range is
counted in :class:`CodecStats` (with a one-line description of the last one) and the frame is dropped (decode)
or the value clamped to its DBC range (encode). A value that is not finite (NaN, ±inf: a broken computation, not
a saturated one) is counted apart and sent as 0 — or as the DBC range's end nearest 0 where 0 lies outside it,
as for a signal the caller left out; the host's own guard decides whether to stop. Only programming errors —
encoding a message name the DBC does not have — raise :class:`CodecError`.

cantools parses the DBC; the per-frame work runs in functions compiled per message by
:mod:`canbus.signal_codec`, bit-exact with cantools' own ``Message.encode``/``decode`` and several times faster.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import cantools

from canbus.frame import Frame
from canbus.matrix import BusInfo
from canbus.signal_codec import MessageCodec

Value = int | float


class CodecError(Exception):
    """Encoding a message the DBC does not define, or a DBC message layout the codec cannot compile."""


@dataclass
class CodecStats:
    """Bad input seen by one codec. ``recent`` keeps the last descriptions for reports and logs."""

    unknown_id: int = 0
    wrong_dlc: int = 0
    out_of_range: int = 0  # decoded values outside the DBC [min|max]
    clamped: int = 0  # encoded values clamped to the DBC [min|max] (or to the signal's bit field)
    non_finite: int = 0  # encoded values that were NaN or ±inf, sent as 0 (or the range end nearest 0)
    recent: deque[str] = field(default_factory=lambda: deque(maxlen=16))

    @property
    def invalid(self) -> int:
        return self.wrong_dlc + self.out_of_range

    def note(self, text: str) -> None:
        self.recent.append(text)


class Decoded(NamedTuple):
    """A frame decoded: its message's name and signals (in the DBC's order). The compiled decoders build it with
    ``tuple.__new__``, so it must stay a plain NamedTuple of these three fields."""

    name: str
    signals: dict[str, Value]
    frame: Frame


_COMPILED: dict[int, tuple[cantools.database.Database, list[MessageCodec]]] = {}


def _compiled(bus: BusInfo) -> list[MessageCodec]:
    """The compiled messages of the bus's database, once per database in a process (the boards of a bus and the
    host share them); the entry holds the database, so its id cannot name another one."""
    entry = _COMPILED.get(id(bus.db))
    if entry is None or entry[0] is not bus.db:
        try:
            entry = _COMPILED[id(bus.db)] = (bus.db, [MessageCodec(m) for m in bus.db.messages])
        except ValueError as exc:  # a layout the compiled codec does not handle (multiplexed, odd float size)
            raise CodecError(f"bus {bus.name} ({bus.path}): {exc}") from None
    return entry[1]


class BusCodec:
    """The codec of one bus (one DBC)."""

    def __init__(self, bus: BusInfo) -> None:
        self.bus = bus
        self.stats = CodecStats()
        self._by_name = {m.name: m for m in bus.db.messages}
        compiled = _compiled(bus)
        self._unknown = self._unknown_id_handler()
        self._decoders = {
            c.frame_id: c.decoder(Decoded, self._rejected_handler(c), self._decoded_out_of_range_handler(c))
            for c in compiled
        }
        self._encoders = {
            c.name: (c.encoder(self._out_of_range_handler(c), self._overflow_handler(c)), c.frame_id, c.is_extended)
            for c in compiled
        }

    def knows(self, frame_id: int) -> bool:
        return frame_id in self._decoders

    def message(self, name: str) -> cantools.database.Message:
        try:
            return self._by_name[name]
        except KeyError:
            raise CodecError(f"bus {self.bus.name} has no message {name!r} ({self.bus.path})") from None

    def encode(self, name: str, values: dict[str, Value], timestamp_ns: int = 0, sender: str = "") -> Frame:
        """The frame of message ``name``; values outside the DBC range are clamped and counted, missing ones are 0."""
        encode, frame_id, extended = self.payload_encoder(name)
        return Frame(self.bus.name, frame_id, encode(values), timestamp_ns, extended, sender=sender)

    def payload_encoder(self, name: str) -> tuple[Callable[[dict[str, Value]], bytes], int, bool]:
        """(``encode(values) -> payload``, frame id, extended id) of message ``name``: `encode`'s parts, for a node
        that sends the same messages every cycle (the host's setpoints) and builds the frames itself."""
        try:
            return self._encoders[name]
        except KeyError:
            raise CodecError(f"bus {self.bus.name} has no message {name!r} ({self.bus.path})") from None

    def decode(self, frame: Frame) -> Decoded | None:
        """The decoded message, or None (counted) for an unknown id, a wrong DLC or a value out of range.

        The checks, the counting and the result are the compiled decoder's of the frame's id
        (:meth:`canbus.signal_codec.MessageCodec.decoder`): one call after the id's look-up."""
        return self._decoders.get(frame.arbitration_id, self._unknown)(frame)

    def _unknown_id_handler(self) -> Callable[[Frame], None]:
        def unknown(frame: Frame) -> None:
            self.stats.unknown_id += 1
            self.stats.note(f"{self.bus.name}: unknown frame id 0x{frame.arbitration_id:03X}")

        return unknown

    def _rejected_handler(self, codec: MessageCodec) -> Callable[[Frame], None]:
        """A frame of ``codec``'s id with the other id format is an unknown id, else its DLC is wrong."""

        def rejected(frame: Frame) -> None:
            if codec.is_extended != frame.is_extended_id:
                return self._unknown(frame)
            self.stats.wrong_dlc += 1
            self.stats.note(
                f"{self.bus.name} {codec.name} (0x{frame.arbitration_id:03X}): "
                f"DLC {len(frame.data)}, expected {codec.length}"
            )
            return None

        return rejected

    def _decoded_out_of_range_handler(self, codec: MessageCodec) -> Callable[[Frame, int, Value], None]:
        def out_of_range(frame: Frame, index: int, value: Value) -> None:
            s = codec.signals[index]
            self.stats.out_of_range += 1
            self.stats.note(f"{self.bus.name} {codec.name}.{s.name}={value} outside [{s.minimum}, {s.maximum}]")

        return out_of_range

    def _out_of_range_handler(self, codec: MessageCodec) -> Callable[[int, Value], Value]:
        def out_of_range(index: int, value: Value) -> Value:
            s = codec.signals[index]
            lo, hi = s.minimum, s.maximum
            if value != value or value in (math.inf, -math.inf):
                sent = 0 if lo is None or lo <= 0 else lo
                sent = sent if hi is None or sent <= hi else hi
                self.stats.non_finite += 1
                self.stats.note(f"{self.bus.name} {codec.name}.{s.name}={value} not finite: sent as {sent}")
                return sent
            self.stats.clamped += 1
            self.stats.note(f"{self.bus.name} {codec.name}.{s.name}={value} outside [{lo}, {hi}]: clamped")
            return lo if lo is not None and value < lo else hi

        return out_of_range

    def _overflow_handler(self, codec: MessageCodec) -> Callable[[int, int], int]:
        """Where the DBC range (or its absence) lets a raw value exceed its bit field: saturate to the field."""

        def overflow(index: int, raw: int) -> int:
            s = codec.signals[index]
            fmin, fmax = s.field_range
            self.stats.clamped += 1
            self.stats.note(
                f"{self.bus.name} {codec.name}.{s.name}: raw {raw} outside the {s.length}-bit field: clamped"
            )
            return min(max(raw, fmin), fmax)

        return overflow
