"""When a board sends its frames: the DBC's cycle times and start delays (dbc/README.md).

Two kinds of transmit messages, told apart by the DBC attribute ``GenMsgSendType``:

* ``OnSync`` (feedback, F/T, IMU): sent when a SYNC arrives whose host cycle c is in the message's phase,
  c·T_host ≡ GenMsgStartDelayTime (mod GenMsgCycleTime). A 2 ms message goes out on every SYNC, an arm's 4 ms
  feedback on every second one (left arm in even, right arm in odd cycles), ``IMU_ACCEL`` in cycles ≡ 2 (mod 5).
  The SYNC counter is 16 bits; where the cycle time does not divide 2¹⁶ host cycles (``IMU_ACCEL``) one frame
  is off its phase once per wrap (131 s).
* ``Cyclic`` (heartbeat, status): on the board's own clock, first at the start delay after power-on, then every
  cycle time (lockstep: the plant's virtual time, which starts with the host's; dbc/README.md staggers these
  so that no host cycle carries two of them).
"""

from __future__ import annotations

from dataclasses import dataclass

import cantools

MS = 1_000_000


def _attribute(message: cantools.database.Message, name: str, default: int | str) -> int | str:
    attr = message.dbc.attributes.get(name) if message.dbc else None
    return attr.value if attr is not None else default


@dataclass(frozen=True)
class SyncSlot:
    """An OnSync message: sent on SYNC cycles with ``cycle · host_cycle_ns ≡ offset_ns (mod period_ns)``."""

    name: str
    period_ns: int
    offset_ns: int

    def due(self, cycle: int, host_cycle_ns: int) -> bool:
        return (cycle * host_cycle_ns - self.offset_ns) % self.period_ns == 0


class CyclicTimer:
    """A Cyclic message: due at ``start_ns + offset_ns + k·period_ns``; missed slots are skipped, not bunched."""

    def __init__(self, name: str, period_ns: int, offset_ns: int, start_ns: int = 0) -> None:
        self.name = name
        self.period_ns = period_ns
        self.offset_ns = offset_ns
        self.restart(start_ns)

    def restart(self, start_ns: int) -> None:
        self.next_ns = start_ns + self.offset_ns

    def due(self, now_ns: int) -> bool:
        """True (once) if a slot has come; advances to the next slot after ``now_ns``."""
        if now_ns < self.next_ns:
            return False
        missed = (now_ns - self.next_ns) // self.period_ns
        self.next_ns += (missed + 1) * self.period_ns
        return True


def sync_slots(db: cantools.database.Database, sender: str) -> list[SyncSlot]:
    """The OnSync messages ``sender`` transmits, in identifier order (the order their frames are queued)."""
    slots = []
    for m in sorted(db.messages, key=lambda m: m.frame_id):
        if m.senders == [sender] and m.send_type == "OnSync":
            slots.append(SyncSlot(m.name, int(m.cycle_time) * MS, int(_attribute(m, "GenMsgStartDelayTime", 0)) * MS))
    return slots


def cyclic_timers(db: cantools.database.Database, sender: str, start_ns: int = 0) -> list[CyclicTimer]:
    """The Cyclic messages ``sender`` transmits (heartbeat, status), with their DBC cycle times and start delays."""
    timers = []
    for m in sorted(db.messages, key=lambda m: m.frame_id):
        if m.senders == [sender] and m.send_type == "Cyclic" and m.cycle_time:
            delay = int(_attribute(m, "GenMsgStartDelayTime", 0)) * MS
            timers.append(CyclicTimer(m.name, int(m.cycle_time) * MS, delay, start_ns))
    return timers


def event_gap_ns(db: cantools.database.Database, name: str) -> int:
    """Minimum gap between two frames of the Event message ``name`` (``GenMsgDelayTime``), ns."""
    return int(_attribute(db.get_message_by_name(name), "GenMsgDelayTime", 0)) * MS
