"""Process replay: a bench log's received frames fed to a fresh host controller, its setpoints compared.

The host (:class:`~host_controller.host.Host`) is stepped in lockstep, one 400 µs tick of virtual time at a time,
with every logged frame it did not send itself delivered at its logged receive time — exactly the deliveries
the host process got in the recorded run (:mod:`canbus.lockstep_bus`). The SETPOINT frames it sends are compared
with the logged ones by (bus, message, tick): payload bytes for a deterministic host, or the decoded signals
within an absolute tolerance. This is the regression test of a controller change against a reference log.
Only lockstep logs can be replayed this way: a realtime log's receive times are not ticks of the host.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bench.log.log_reader import BenchLogReader
from bench.log.logged_frames import LoggedFrames, logged_frames
from bench.replay.bus_replay import ReplayError, deliveries_of
from bench.runner import scenario as scenarios
from canbus.lockstep_clock import TICK_NS
from canbus.matrix import CommunicationMatrix
from host_controller.host import Controller, Host, HostTiming
from host_controller.host_process import make_controller

SETPOINT_PREFIX = "SETPOINT_"
HOST = "host"


@dataclass(frozen=True)
class Difference:
    """One setpoint that differs: ``signal`` is ``MESSAGE.signal``, or ``MESSAGE`` with ``None`` on the side
    that has no such frame in that tick."""

    signal: str
    t_ns: int
    logged: float | None
    replayed: float | None

    def describe(self) -> str:
        def show(value: float | None) -> str:
            return "no frame" if value is None else f"{value:.9g}"

        text = f"at {self.t_ns / 1e9:.4f} s: logged {show(self.logged)}, replayed {show(self.replayed)}"
        if self.logged is not None and self.replayed is not None:
            text += f" (diff {self.replayed - self.logged:+.3g})"
        return text


@dataclass
class ProcessReplayResult:
    """Setpoint frames compared, and per signal the number of differing frames and the first differences."""

    controller: str
    compared: int = 0
    counts: dict[str, int] = field(default_factory=dict)
    first: dict[str, list[Difference]] = field(default_factory=dict)

    @property
    def identical(self) -> bool:
        return not self.counts

    def note(self, difference: Difference, keep: int) -> None:
        self.counts[difference.signal] = self.counts.get(difference.signal, 0) + 1
        kept = self.first.setdefault(difference.signal, [])
        if len(kept) < keep:
            kept.append(difference)


@dataclass(frozen=True)
class HostSetup:
    """How the recorded run built its host: controller name, gait and modeled compute time."""

    controller: str
    gait: dict
    modeled_compute_ms: float = 0.0

    @classmethod
    def from_log(cls, log: BenchLogReader) -> HostSetup | None:
        """From the scenario attached to the log (None if it has none)."""
        texts = {n: d for n, d in log.attachments().items() if n.endswith(".toml")}
        if not texts:
            return None
        name, data = next(iter(sorted(texts.items())))
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / name
            path.write_bytes(data)
            s = scenarios.load(str(path))
        return cls(s.controller, dict(s.gait), float(s.host.get("modeled_compute_ms", 0.0)))


def replay_into_host(
    log: BenchLogReader,
    *,
    controller_name: str | None = None,
    controller: Controller | None = None,
    tolerance: float | None = None,
    keep: int = 3,
) -> ProcessReplayResult:
    """Replay ``log`` into a fresh host. The controller is ``controller`` if given, else ``controller_name``
    built for the logged scenario's gait, else the logged scenario's. ``tolerance`` (absolute, in each signal's
    unit) compares decoded signals instead of payload bytes. ``keep`` differences are kept per signal."""
    if log.metadata.get("bench", {}).get("clock", "lockstep") != "lockstep":
        raise ReplayError(f"{log.path}: process replay needs a lockstep log (this one is realtime)")
    setup = HostSetup.from_log(log)
    if controller is None and controller_name is None and setup is None:
        raise ReplayError(f"{log.path}: no scenario attached: name the controller with --controller")
    given = controller is not None
    gait = setup.gait if setup else {}
    name = controller_name or (setup.controller if setup else "")
    if controller is None:
        try:
            controller = make_controller(name, gait)
        except ValueError as exc:
            raise ReplayError(str(exc)) from None
    matrix = log.matrix()
    timing = HostTiming(modeled_compute_ns=round((setup.modeled_compute_ms if setup else 0.0) * 1e6))
    host = Host(matrix, controller, timing)
    frames = logged_frames(log)
    from_host = np.array(frames.sender, dtype=object) == HOST
    sent_rows, received_rows = np.flatnonzero(from_host), np.flatnonzero(~from_host)
    logged = _logged_setpoints(matrix, frames.take(sent_rows))
    last_tick = int(frames.queued_ns[sent_rows].max()) // TICK_NS if len(sent_rows) else -1
    # received frames by receive time, then bus (a stable sort: log order within a bus), as the host got them
    bus_index = np.array([matrix.buses[b].index for b in frames.buses], dtype=np.int64)
    order = received_rows[np.lexsort((bus_index[frames.bus[received_rows]], frames.end_ns[received_rows]))]
    received = deliveries_of(frames.take(order))
    ticks_ns = np.arange(last_tick + 1, dtype=np.int64) * TICK_NS
    upto = np.searchsorted(frames.end_ns[order], ticks_ns, side="right").tolist()  # delivered by each tick
    sent = []
    i = 0
    for t_ns, j in zip(ticks_ns.tolist(), upto, strict=True):
        sent += [(frame, t_ns) for frame in host.tick(t_ns, received[i:j])]
        i = j
        host.reports.clear()
        host.events.clear()
    replayed = _setpoints(matrix, sent)
    result = ProcessReplayResult(controller_name or (type(controller).__name__ if given else name))
    _compare(result, logged, replayed, matrix, tolerance, keep)
    return result


def _setpoint_ids(matrix: CommunicationMatrix) -> set[tuple[str, int]]:
    """(bus, frame id) of every SETPOINT message."""
    messages = ((b, m) for b, info in matrix.buses.items() for m in info.db.messages)
    return {(b, m.frame_id) for b, m in messages if m.name.startswith(SETPOINT_PREFIX)}


def _logged_setpoints(matrix: CommunicationMatrix, frames: LoggedFrames) -> dict[tuple[int, str, int], bytes]:
    """The SETPOINT frames among logged ``frames`` by (queued time, bus, id), as :func:`_setpoints` keys them."""
    buses = frames.buses
    wanted = [buses.index(b) * (1 << 32) + i for b, i in _setpoint_ids(matrix) if b in buses]
    chosen = frames.take(np.flatnonzero(np.isin(frames.bus * (1 << 32) + frames.frame_id, wanted)))
    names = [buses[b] for b in chosen.bus.tolist()]
    keys = zip(chosen.queued_ns.tolist(), names, chosen.frame_id.tolist(), strict=True)
    return dict(zip(keys, chosen.data, strict=True))


def _setpoints(matrix: CommunicationMatrix, frames) -> dict[tuple[int, str, int], bytes]:
    """SETPOINT frames by (queued time, bus, id)."""
    ids = _setpoint_ids(matrix)
    return {(t_ns, f.bus, f.arbitration_id): f.data for f, t_ns in frames if (f.bus, f.arbitration_id) in ids}


def _compare(
    result: ProcessReplayResult,
    logged: dict,
    replayed: dict,
    matrix: CommunicationMatrix,
    tolerance: float | None,
    keep: int,
) -> None:
    for key in sorted(logged.keys() | replayed.keys()):
        t_ns, bus, frame_id = key
        message = matrix.buses[bus].db.get_message_by_frame_id(frame_id)
        a, b = logged.get(key), replayed.get(key)
        if a is not None:
            result.compared += 1
        if a is None or b is None:
            result.note(Difference(message.name, t_ns, None if a is None else 1.0, None if b is None else 1.0), keep)
            continue
        if tolerance is None and a == b:
            continue
        sa = message.decode(a, decode_choices=False)
        sb = message.decode(b, decode_choices=False)
        limit = tolerance or 0.0
        differing = [s for s in sa if abs(sa[s] - sb[s]) > limit]
        if tolerance is None and not differing:
            differing = ["payload"]  # equal values, different bytes (padding)
        for signal in differing:
            result.note(Difference(f"{message.name}.{signal}", t_ns, sa.get(signal), sb.get(signal)), keep)
