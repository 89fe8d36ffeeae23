"""Encode and decode the bench's frames with cantools, counting bad input instead of raising it.

A control loop must never die of a frame: an unknown id, a wrong DLC or a value outside the DBC range is
counted in :class:`CodecStats` (with a one-line description of the last one) and the frame is dropped (decode)
or the value clamped to its DBC range (encode). Only programming errors — encoding a message name the DBC does
not have — raise :class:`CodecError`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import NamedTuple

import cantools

from canbus.frame import Frame
from canbus.matrix import BusInfo

Value = int | float


class CodecError(Exception):
    """Encoding a message the DBC does not define."""


@dataclass
class CodecStats:
    """Bad input seen by one codec. ``recent`` keeps the last descriptions for reports and logs."""

    unknown_id: int = 0
    wrong_dlc: int = 0
    out_of_range: int = 0  # decoded values outside the DBC [min|max]
    clamped: int = 0  # encoded values clamped to the DBC [min|max]
    recent: deque[str] = field(default_factory=lambda: deque(maxlen=16))

    @property
    def invalid(self) -> int:
        return self.wrong_dlc + self.out_of_range

    def note(self, text: str) -> None:
        self.recent.append(text)


class Decoded(NamedTuple):
    name: str
    signals: dict[str, Value]
    frame: Frame


class BusCodec:
    """The codec of one bus (one DBC)."""

    def __init__(self, bus: BusInfo) -> None:
        self.bus = bus
        self.stats = CodecStats()
        self._by_id = {m.frame_id: m for m in bus.db.messages}
        self._by_name = {m.name: m for m in bus.db.messages}
        self._ranges = {m.name: {s.name: (s.minimum, s.maximum) for s in m.signals} for m in bus.db.messages}
        # a range bound that is no multiple of the scale quantizes up to half an LSB outside: tolerate one LSB
        self._lsb = {m.name: {s.name: s.scale for s in m.signals} for m in bus.db.messages}

    def knows(self, frame_id: int) -> bool:
        return frame_id in self._by_id

    def message(self, name: str) -> cantools.database.Message:
        try:
            return self._by_name[name]
        except KeyError:
            raise CodecError(f"bus {self.bus.name} has no message {name!r} ({self.bus.path})") from None

    def encode(self, name: str, values: dict[str, Value], timestamp_ns: int = 0, sender: str = "") -> Frame:
        """The frame of message ``name``; values outside the DBC range are clamped and counted."""
        message = self.message(name)
        clean = dict(values)
        for signal, (lo, hi) in self._ranges[name].items():
            value = clean.get(signal, 0)
            if lo is not None and value < lo:
                clean[signal] = lo
            elif hi is not None and value > hi:
                clean[signal] = hi
            else:
                clean.setdefault(signal, 0)
                continue
            self.stats.clamped += 1
            self.stats.note(f"{self.bus.name} {name}.{signal}={value} outside [{lo}, {hi}]: clamped")
        data = message.encode(clean, scaling=True, padding=False, strict=False)
        return Frame(
            self.bus.name,
            message.frame_id,
            bytes(data),
            timestamp_ns,
            message.is_extended_frame,
            sender=sender,
        )

    def decode(self, frame: Frame) -> Decoded | None:
        """The decoded message, or None (counted) for an unknown id, a wrong DLC or a value out of range."""
        message = self._by_id.get(frame.arbitration_id)
        if message is None or message.is_extended_frame != frame.is_extended_id:
            self.stats.unknown_id += 1
            self.stats.note(f"{self.bus.name}: unknown frame id 0x{frame.arbitration_id:03X}")
            return None
        if len(frame.data) != message.length:
            self.stats.wrong_dlc += 1
            self.stats.note(
                f"{self.bus.name} {message.name} (0x{frame.arbitration_id:03X}): "
                f"DLC {len(frame.data)}, expected {message.length}"
            )
            return None
        signals = message.decode(frame.data, decode_choices=False, scaling=True)
        lsb = self._lsb[message.name]
        for signal, (lo, hi) in self._ranges[message.name].items():
            value, tol = signals[signal], lsb[signal]
            if (lo is not None and value < lo - tol) or (hi is not None and value > hi + tol):
                self.stats.out_of_range += 1
                self.stats.note(f"{self.bus.name} {message.name}.{signal}={value} outside [{lo}, {hi}]")
                return None
        return Decoded(message.name, signals, frame)
