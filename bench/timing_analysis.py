"""Timing of a run, measured from its log: bus load, message periods, latencies, host compute time.

* bus load per bus: mean over the run and peak over sliding windows (``window_ns``), with exact stuffing (the
  real bits of every frame) and with the Davis et al. 2007 worst-case length of its DLC;
* per message: period, jitter (max − min interval) and largest gap, against its DBC cycle time;
* latencies: SYNC → each feedback frame of the cycle (receive to receive), sensor sample → the setpoint that
  uses it (feedback queued at the board → the host's next setpoint of that joint received at the board), and
  setpoint → applied at the motor (received → the board's next 400 µs step);
* host compute time p50/p99/max, host cycles with missing inputs (deadline misses), unknown/invalid frames.

canbusload (can-utils) is the reference for measured load: it counts the bits of each frame on the wire the same
way (with stuffing) over its interval.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from bench.log_reader import BenchLogReader
from canbus.frame_length import exact_bits, transmission_ns, worst_case_bits
from canbus.matrix import CommunicationMatrix

TICK_NS = 400_000


@dataclass
class BusTiming:
    frames: int = 0
    mean_load: float = 0.0  # exact stuffing
    peak_load: float = 0.0  # exact stuffing, busiest window
    mean_load_worst_case: float = 0.0  # Davis worst-case lengths
    peak_load_worst_case: float = 0.0


@dataclass
class MessageTiming:
    bus: str
    count: int
    cycle_ms: float
    period_ms: float
    jitter_ms: float
    max_gap_ms: float


@dataclass
class Percentiles:
    count: int = 0
    p50: float = float("nan")
    p99: float = float("nan")
    max: float = float("nan")

    @classmethod
    def of(cls, values: list[float]) -> Percentiles:
        if not values:
            return cls()
        a = np.asarray(values, dtype=float)
        return cls(len(a), float(np.percentile(a, 50)), float(np.percentile(a, 99)), float(a.max()))


@dataclass
class TimingReport:
    duration_s: float
    buses: dict[str, BusTiming] = field(default_factory=dict)
    messages: dict[str, MessageTiming] = field(default_factory=dict)
    sync_to_feedback_us: Percentiles = field(default_factory=Percentiles)
    sample_to_setpoint_us: Percentiles = field(default_factory=Percentiles)
    setpoint_to_motor_us: Percentiles = field(default_factory=Percentiles)
    host_compute_us: Percentiles = field(default_factory=Percentiles)
    host_cycles: int = 0
    deadline_misses: int = 0
    unknown_frames: int = 0
    invalid_frames: int = 0


@dataclass(frozen=True)
class _Frame:
    bus: str
    frame_id: int
    data: bytes
    extended: bool
    queued_ns: int
    end_ns: int


def analyse_log(
    log: BenchLogReader, matrix: CommunicationMatrix | None = None, window_ns: int = 10_000_000
) -> TimingReport:
    matrix = matrix or CommunicationMatrix.load()
    frames = [
        _Frame(
            m.topic.split("/")[2],
            m.data["id"],
            bytes(m.data["data"]),
            m.data["extended"],
            m.data["queued_ns"],
            m.log_time_ns,
        )
        for m in log.messages([t for t in log.topics if t.endswith("/frames")])
    ]
    # virtual time starts at 0; a realtime log's times are wall-clock: measure from its first frame
    origin = (
        0
        if log.metadata.get("bench", {}).get("clock", "lockstep") == "lockstep"
        else min((f.queued_ns for f in frames), default=0)
    )
    end = max((f.end_ns for f in frames), default=origin)
    report = TimingReport(duration_s=(end - origin) / 1e9)
    names = {(bus, m.frame_id): m for bus, info in matrix.buses.items() for m in info.db.messages}
    _bus_loads(report, frames, matrix, window_ns, origin)
    _message_periods(report, frames, names)
    _latencies(report, frames, names)
    _host(report, log)
    return report


def _bus_loads(
    report: TimingReport, frames: list[_Frame], matrix: CommunicationMatrix, window_ns: int, origin: int
) -> None:
    by_bus: dict[str, list[_Frame]] = defaultdict(list)
    for f in frames:
        by_bus[f.bus].append(f)
    for bus, items in sorted(by_bus.items()):
        rate = matrix.buses[bus].bitrate
        exact = np.array([transmission_ns(exact_bits(f.frame_id, f.data, f.extended), rate) for f in items])
        worst = np.array([transmission_ns(worst_case_bits(len(f.data), f.extended), rate) for f in items])
        ends = np.array([f.end_ns for f in items]) - origin
        span = max(int(ends.max()), window_ns)
        timing = BusTiming(frames=len(items), mean_load=exact.sum() / span, mean_load_worst_case=worst.sum() / span)
        bins = (ends // window_ns).astype(int)
        timing.peak_load = float(np.bincount(bins, weights=exact).max() / window_ns)
        timing.peak_load_worst_case = float(np.bincount(bins, weights=worst).max() / window_ns)
        report.buses[bus] = timing


def _message_periods(report: TimingReport, frames: list[_Frame], names: dict) -> None:
    times: dict[tuple[str, int], list[int]] = defaultdict(list)
    for f in frames:
        times[(f.bus, f.frame_id)].append(f.queued_ns)
    for key, stamps in sorted(times.items()):
        message = names.get(key)
        if message is None or len(stamps) < 3:
            continue
        intervals = np.diff(np.array(stamps)) / 1e6
        name = message.name if message.name not in ("SYNC", "NMT", "HEARTBEAT_HOST") else f"{message.name}@{key[0]}"
        report.messages[name] = MessageTiming(
            bus=key[0],
            count=len(stamps),
            cycle_ms=float(message.cycle_time or 0),
            period_ms=float(intervals.mean()),
            jitter_ms=float(intervals.max() - intervals.min()),
            max_gap_ms=float(intervals.max()),
        )


def _latencies(report: TimingReport, frames: list[_Frame], names: dict) -> None:
    sync_end: dict[str, int] = {}
    sync_to_feedback, sample_to_setpoint, to_motor = [], [], []
    sampled: dict[str, int] = {}  # joint -> when its last feedback was sampled (queued at the board)
    for f in sorted(frames, key=lambda f: f.end_ns):
        message = names.get((f.bus, f.frame_id))
        if message is None:
            continue
        if message.name == "SYNC":
            sync_end[f.bus] = f.end_ns
        elif message.name.startswith(("FEEDBACK_", "FT_", "IMU_")) and f.bus in sync_end:
            sync_to_feedback.append((f.end_ns - sync_end[f.bus]) / 1e3)
            if message.name.startswith("FEEDBACK_"):
                sampled[message.name.removeprefix("FEEDBACK_")] = f.queued_ns
        elif message.name.startswith("SETPOINT_"):
            joint = message.name.removeprefix("SETPOINT_")
            if joint in sampled:
                sample_to_setpoint.append((f.end_ns - sampled.pop(joint)) / 1e3)
            applied = -(-f.end_ns // TICK_NS) * TICK_NS  # the board's next 400 µs step
            to_motor.append((applied - f.end_ns) / 1e3)
    report.sync_to_feedback_us = Percentiles.of(sync_to_feedback)
    report.sample_to_setpoint_us = Percentiles.of(sample_to_setpoint)
    report.setpoint_to_motor_us = Percentiles.of(to_motor)


def _host(report: TimingReport, log: BenchLogReader) -> None:
    compute = []
    for record in log.messages(["/timing/host"]):
        report.host_cycles += 1
        if record.data.get("compute_ns"):
            compute.append(record.data["compute_ns"] / 1e3)
        report.deadline_misses += record.data.get("stale_count", 0) > 0
    report.host_compute_us = Percentiles.of(compute)
    for name, values in log.metadata.items():
        if name.startswith("codec_"):
            report.unknown_frames += int(values.get("unknown_id", 0))
            report.invalid_frames += int(values.get("invalid", 0))
