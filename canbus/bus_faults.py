"""Bus faults in virtual time: frames dropped, delayed, duplicated or corrupted, a babbling node, a bus-off.

A fault acts inside :class:`FaultyBusModel`, the bus timing model every node of a bus runs identically
(:mod:`canbus.bus_timing`), so every node — host, boards, logger — sees the same faulty bus without a frame
being told apart on the transport: whether a frame is hit is a pure function of the scenario seed, the fault
and what every node knows of the frame (bus, identifier, payload, queue time), never of the order a node
happened to queue it in. The in-process harness and the multi-process bench use this one model.

Kinds (``BusFault.kind``), each active for queue times in ``[start_ns, end_ns)``:

* ``drop``: a share of the matching frames never reaches the wire (counted ``dropped``);
* ``delay``: a share of the matching frames is queued ``delay_ns`` late (``delayed``);
* ``duplicate``: a share is queued twice (``duplicated``; the copy is ``Frame.injected``);
* ``corrupt``: a share has one payload bit flipped (``corrupted``; frames without payload are left alone);
* ``babble``: a node that is not in the matrix floods identifier ``babble_id`` every ``period_ns`` (default:
  back to back, the bus is full) — frames ``injected``, delivered to everyone as any frame is;
* ``bus_off``: every frame queued during the window is lost (``dropped``), as the controllers of a bus that is
  off discard their transmit queues.

"Matching" is every frame of the bus, or those whose identifier is in ``ids``. Each fault reports when it starts
and ends (:attr:`FaultyBusModel.events`) with its counts, for the log's ``/faults`` channel.
"""

from __future__ import annotations

import hashlib
import json
import struct
from dataclasses import asdict, dataclass, field, replace

from canbus.bus_timing import BusTimingModel, Delivery
from canbus.frame import Frame
from canbus.frame_length import exact_bits, transmission_ns

BUS_FAULT_KINDS = ("drop", "delay", "duplicate", "corrupt", "babble", "bus_off")
BABBLE_SENDER = "babbler"


@dataclass(frozen=True)
class BusFault:
    """One fault on bus ``bus``; ``index`` is its place in the scenario's fault list (names it in the log)."""

    kind: str
    bus: str
    start_ns: int
    end_ns: int
    index: int = 0
    seed: int = 0
    share: float = 1.0  # drop, delay, duplicate, corrupt: probability that a matching frame is hit
    ids: frozenset[int] | None = None  # None: every identifier
    delay_ns: int = 0
    babble_id: int = 0x001
    period_ns: int = 0  # babble: 0 = back to back
    babble_data: bytes = b"\xff" * 8

    def active(self, t_ns: int) -> bool:
        return self.start_ns <= t_ns < self.end_ns

    def matches(self, frame: Frame) -> bool:
        return self.ids is None or frame.arbitration_id in self.ids


@dataclass(frozen=True)
class FaultEvent:
    """A fault started or ended at ``t_ns``; ``counts`` are its totals so far."""

    t_ns: int
    index: int
    kind: str
    target: str
    phase: str  # "start" | "end"
    counts: dict[str, int] = field(default_factory=dict)

    def record(self) -> dict:
        """The ``/faults`` log record (bench.telemetry_schemas)."""
        return {
            "t_ns": self.t_ns,
            "index": self.index,
            "kind": self.kind,
            "target": self.target,
            "phase": self.phase,
            "counts": dict(self.counts),
        }


def hit(fault: BusFault, frame: Frame, queued_ns: int, salt: int = 0) -> float:
    """A uniform number in [0, 1) that every node computes alike for this fault and frame."""
    key = struct.pack("<IIQqI", fault.seed, fault.index, frame.arbitration_id, queued_ns, salt)
    digest = hashlib.blake2b(key + frame.bus.encode() + frame.data, digest_size=8).digest()
    return int.from_bytes(digest, "little") / 2**64


def corrupted(fault: BusFault, frame: Frame, queued_ns: int) -> Frame:
    """``frame`` with one payload bit flipped (the bit chosen like :func:`hit`)."""
    bit = int(hit(fault, frame, queued_ns, salt=1) * len(frame.data) * 8)
    data = bytearray(frame.data)
    data[bit // 8] ^= 1 << (bit % 8)
    return replace(frame, data=bytes(data))


class FaultWindows:
    """Start and end bookkeeping of one part's faults (board, host, plant): each fault's start and end is logged
    once as a :class:`FaultEvent` with its counts; :meth:`finish` ends those still running when the run ends.
    ``faults`` need ``index`` and ``end_ns``; subclasses say what an event holds (:meth:`_event`)."""

    def __init__(self, faults: list) -> None:
        self.faults = sorted(faults, key=lambda f: f.index)
        self.events: list[FaultEvent] = []  # drained by the caller (telemetry)
        self.counts: dict[int, dict[str, int]] = {f.index: {} for f in self.faults}
        self._phase: dict[int, str] = {}

    def _mark(self, fault, t_ns: int, active: bool) -> str | None:
        """Log the fault's start (first tick ``active``) or end (first tick at or past its end); returns the
        phase entered, if any."""
        phase = self._phase.get(fault.index)
        if phase is None and active:
            entered = "start"
        elif phase == "start" and t_ns >= fault.end_ns:
            entered = "end"
        else:
            return None
        self._phase[fault.index] = entered
        self.events.append(self._event(fault, t_ns, entered))
        return entered

    def _count(self, fault, what: str, n: int = 1) -> None:
        counts = self.counts[fault.index]
        counts[what] = counts.get(what, 0) + n

    def finish(self, t_ns: int) -> list[FaultEvent]:
        """End events of faults still running when the run ended."""
        for fault in self.faults:
            if self._phase.get(fault.index) == "start":
                self._phase[fault.index] = "end"
                self.events.append(self._event(fault, t_ns, "end"))
        return self.events

    def _event(self, fault, t_ns: int, phase: str) -> FaultEvent:
        raise NotImplementedError


class FaultyBusModel(BusTimingModel):
    """:class:`BusTimingModel` with faults applied as frames are queued; babbling frames generated in time."""

    def __init__(self, bitrate: int, faults: list[BusFault]) -> None:
        super().__init__(bitrate)
        self.faults = sorted(faults, key=lambda f: f.index)
        self.counts: dict[int, dict[str, int]] = {f.index: {} for f in self.faults}
        self.events: list[FaultEvent] = []  # drained by the node that reports them (the logger)
        self._phase: dict[int, str] = {}
        self._babble_next = {f.index: f.start_ns for f in self.faults if f.kind == "babble"}
        self._injecting = True

    def _count(self, fault: BusFault, what: str, n: int = 1) -> None:
        counts = self.counts[fault.index]
        counts[what] = counts.get(what, 0) + n

    def enqueue(self, frame: Frame, queued_ns: int) -> None:
        copies = [(frame, queued_ns)]
        for fault in self.faults:
            if fault.kind == "babble" or not fault.active(queued_ns):
                continue
            if fault.kind == "bus_off":
                self._count(fault, "dropped", len(copies))
                return
            out = []
            for item, t in copies:
                if not fault.matches(item) or hit(fault, item, t) >= fault.share:
                    out.append((item, t))
                elif fault.kind == "drop":
                    self._count(fault, "dropped")
                elif fault.kind == "delay":
                    self._count(fault, "delayed")
                    out.append((item, t + fault.delay_ns))
                elif fault.kind == "duplicate":
                    self._count(fault, "duplicated")
                    out += [(item, t), (replace(item, injected=True), t)]
                elif fault.kind == "corrupt" and item.data:
                    self._count(fault, "corrupted")
                    out.append((corrupted(fault, item, t), t))
                else:
                    out.append((item, t))
            copies = out
        for item, t in copies:
            super().enqueue(item, t)

    def advance(self, until_ns: int) -> list[Delivery]:
        if self._injecting:
            self._babble(until_ns)
        delivered = super().advance(until_ns)
        self._report(until_ns)
        return delivered

    def stop_injecting(self) -> None:
        """No more babbling frames (the run is over: the final flush must not babble forever)."""
        self._injecting = False

    def _babble(self, until_ns: int) -> None:
        """Queue the babbling node's frames up to (not including) ``until_ns``."""
        for fault in self.faults:
            if fault.kind != "babble":
                continue
            t = self._babble_next[fault.index]
            period = fault.period_ns or transmission_ns(exact_bits(fault.babble_id, fault.babble_data), self.bitrate)
            end = min(until_ns, fault.end_ns)
            while t < end:
                frame = Frame(fault.bus, fault.babble_id, fault.babble_data, t, sender=BABBLE_SENDER, injected=True)
                BusTimingModel.enqueue(self, frame, t)
                self._count(fault, "injected")
                t += period
            self._babble_next[fault.index] = t

    def _report(self, until_ns: int) -> None:
        for fault in self.faults:
            phase = self._phase.get(fault.index)
            if phase is None and fault.start_ns < until_ns:
                self._phase[fault.index] = phase = "start"
                self.events.append(self._event(fault, fault.start_ns, "start"))
            if phase == "start" and fault.end_ns < until_ns:
                self._phase[fault.index] = "end"
                self.events.append(self._event(fault, fault.end_ns, "end"))

    def _event(self, fault: BusFault, t_ns: int, phase: str) -> FaultEvent:
        counts = dict(self.counts[fault.index]) if phase == "end" else {}
        return FaultEvent(t_ns, fault.index, fault.kind, fault.bus, phase, counts)

    def finish_events(self) -> list[FaultEvent]:
        """End events of faults still running when the run ended (at their end time: the counts are final)."""
        for fault in self.faults:
            if self._phase.get(fault.index) == "start":
                self._phase[fault.index] = "end"
                self.events.append(self._event(fault, fault.end_ns, "end"))
        return self.events


def bus_model(bitrate: int, faults: list[BusFault] | tuple[BusFault, ...] = ()) -> BusTimingModel:
    """The timing model of a bus: the plain one without faults (no cost), else :class:`FaultyBusModel`."""
    return FaultyBusModel(bitrate, list(faults)) if faults else BusTimingModel(bitrate)


def bus_faults_to_json(faults: list[BusFault] | tuple[BusFault, ...]) -> str:
    """The faults for a node's command line (every node of the run gets the same list)."""
    records = []
    for f in faults:
        record = asdict(f)
        record["ids"] = sorted(f.ids) if f.ids is not None else None
        record["babble_data"] = f.babble_data.hex()
        records.append(record)
    return json.dumps(records)


def bus_faults_from_json(text: str) -> tuple[BusFault, ...]:
    faults = []
    for d in json.loads(text):
        ids = frozenset(d["ids"]) if d["ids"] is not None else None
        faults.append(BusFault(**{**d, "ids": ids, "babble_data": bytes.fromhex(d["babble_data"])}))
    return tuple(faults)
