"""Virtual-time model of one CAN bus: arbitration by identifier, delivery when the transmission ends.

In lockstep every node of a bus runs an identical copy of this model over the identical list of queued frames,
so every node agrees on when each frame is delivered without any node being told. A frame queued at ``t``
waits until the bus is idle, wins arbitration against every frame queued before that instant by having the
lowest identifier (ties: the order of :func:`arbitration_key`), occupies the bus for its exact length in bits
(stuff bits from its real bit stream, :func:`canbus.frame_length.exact_bits`) and is delivered to every node at
the end of its transmission. A bus that is too full therefore shows up as late frames, as on the robot.

Arbitration at an instant is decided only once every frame queued up to that instant is known: :meth:`advance`
to ``t`` decides arbitrations strictly before ``t`` and delivers transmissions that end at or before ``t``.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

from canbus.frame import Frame
from canbus.frame_length import exact_bits, transmission_ns


def arbitration_key(frame: Frame) -> tuple:
    """Bus priority of a frame: its identifier (an extended id after the standard id of the same base). Frames of
    equal key keep the order they were queued in — a node's transmit queue is FIFO for one identifier (NMT
    SET_MODE before ENABLE) — so sorts by this key must be stable. Only what every node sees on the wire enters
    the key, so every node's model orders identically."""
    base = frame.arbitration_id >> 18 if frame.is_extended_id else frame.arbitration_id
    return (base, frame.is_extended_id, frame.arbitration_id)


@dataclass(slots=True, unsafe_hash=True)
class Delivery:
    """A frame on the wire: queued at ``queued_ns``, won arbitration at ``start_ns`` (of its last attempt, if
    errors made it send again), received at ``end_ns`` by every node but those in ``missed_by`` (bus-off,
    :mod:`canbus.error_confinement`)."""

    frame: Frame  # timestamp_ns = end_ns (the receive time)
    queued_ns: int
    start_ns: int
    end_ns: int
    missed_by: frozenset[str] = frozenset()

    @property
    def latency_ns(self) -> int:
        return self.end_ns - self.queued_ns


class BusTimingModel:
    """One bus at ``bitrate`` bit/s in virtual time (integer nanoseconds)."""

    def __init__(self, bitrate: int) -> None:
        self.bitrate = bitrate
        self._pending: list[tuple[int, tuple, int, Frame]] = []  # heap of (queued_ns, key, seq, frame)
        # heap of (key, seq, queued_ns, frame): frames that an arbitration reached and that lost it, waiting for the bus
        self._ready: list[tuple[tuple, int, int, Frame]] = []
        self._seq = 0
        self._in_flight: Delivery | None = None
        self._idle_from = 0
        self.busy_ns = 0  # total time the bus carried frames

    def enqueue(self, frame: Frame, queued_ns: int) -> None:
        heapq.heappush(self._pending, (queued_ns, arbitration_key(frame), self._seq, frame))
        self._seq += 1

    @property
    def pending(self) -> int:
        return len(self._pending) + len(self._ready) + (self._in_flight is not None)

    def advance(self, until_ns: int) -> list[Delivery]:
        """Run the bus up to ``until_ns``; returns the frames whose transmission ended by then, in order."""
        delivered: list[Delivery] = []
        while True:
            if self._in_flight is not None:
                if self._in_flight.end_ns > until_ns:
                    return delivered
                delivered.append(self._in_flight)
                self._idle_from = self._in_flight.end_ns
                self._in_flight = None
            if self._ready:  # queued before the bus went idle: it restarts at once
                start = self._idle_from
            elif self._pending:
                start = max(self._idle_from, self._pending[0][0])
            else:
                return delivered
            if start >= until_ns:
                return delivered
            self._in_flight = self._arbitrate(start)

    def _arbitrate(self, start: int) -> Delivery:
        """The winner among the frames queued at or before ``start``: every frame queued by then moves, once, from
        the heap by queue time to the heap by priority (those that lose wait there for the next arbitration)."""
        pending, ready = self._pending, self._ready
        if not ready and (len(pending) == 1 or (pending[1][0] > start and (len(pending) < 3 or pending[2][0] > start))):
            queued, _, _, f = heapq.heappop(pending)  # alone at this instant (the heap's two children queued later)
        else:
            while pending and pending[0][0] <= start:
                queued, key, seq, frame = heapq.heappop(pending)
                heapq.heappush(ready, (key, seq, queued, frame))
            _, _, queued, f = heapq.heappop(ready)
        duration = transmission_ns(exact_bits(f.arbitration_id, f.data, f.is_extended_id), self.bitrate)
        self.busy_ns += duration
        end = start + duration
        received = Frame(  # dataclasses.replace(f, timestamp_ns=end), without its per-call introspection
            f.bus, f.arbitration_id, f.data, end, f.is_extended_id, f.is_fd, f.bitrate_switch, f.sender, f.injected
        )
        return Delivery(received, queued, start, end)
