"""Bus replay: the frames of a bench log put back onto CAN buses with their recorded timing.

Every logged frame is sent at its log time (the receive time, i.e. the end of its transmission in the log),
paced by the wall clock and divided by ``rate``, on logical bus i of a transport spec
(:func:`canbus.transport.open_bus`). The process sleeps until a send time (no busy wait); frames that share a send
time go out together, their python-can messages built before the timed loop. A frame leaves late by the
scheduler's wake-up latency plus the send calls before it, and on a virtual machine by the time its hypervisor
takes the CPU away; :class:`ReplayStats` reports that send-time error and the machine's steal share meanwhile.
Times of ``--start``/``--end`` are seconds from the log's first frame (a realtime log has epoch timestamps).
With ``loop`` the selection repeats; the next pass starts one median frame gap after the last frame of a pass.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field

import can
import numpy as np

from bench.log.log_reader import BenchLogReader
from bench.log.logged_frames import LoggedFrames, logged_frames
from bench.machine_cpu import CpuTimes, steal_share_since
from canbus.bus_timing import Delivery
from canbus.frame import Frame
from canbus.transport import prepared_send

FALLBACK_LOOP_GAP_NS = 1_000_000  # loop gap of a selection without two distinct frame times
REALTIME_PRIORITY = 20  # SCHED_FIFO priority of the replay loop, where the process may have one
SPIN_NS = 300_000  # with SCHED_FIFO: sleep until this long before a send time, then spin


class ReplayError(ValueError):
    """An option or log that replay cannot use; the message says which and why."""


def logged_deliveries(log: BenchLogReader, buses: Iterable[str] | None = None) -> list[Delivery]:
    """The raw frames of the log (of ``buses``, default all) as deliveries in log-time order; the frame's
    ``sender`` is the logged sender, its ``timestamp_ns`` the receive time."""
    return deliveries_of(logged_frames(log, buses))


def deliveries_of(frames: LoggedFrames) -> list[Delivery]:
    """:class:`Delivery` objects of logged frames."""
    end = frames.end_ns.tolist()
    return [
        Delivery(Frame(bus, frame_id, data, end_ns, extended, fd, brs, sender), queued, start, end_ns)
        for bus, frame_id, data, end_ns, extended, fd, brs, sender, queued, start in zip(
            frames.bus_names(),
            frames.frame_id.tolist(),
            frames.data,
            end,
            frames.extended.tolist(),
            frames.fd.tolist(),
            frames.brs.tolist(),
            frames.sender,
            frames.queued_ns.tolist(),
            frames.start_ns.tolist(),
            strict=True,
        )
    ]


def parse_ids(text: str) -> tuple[tuple[int, int], ...]:
    """``0x180-0x1FF,0x080`` → ((0x180, 0x1FF), (0x80, 0x80)): inclusive identifier ranges."""
    ranges = []
    for part in text.split(","):
        lo_text, dash, hi_text = part.strip().partition("-")
        try:
            lo = int(lo_text, 0)
            hi = int(hi_text, 0) if dash else lo
        except ValueError:
            example = "e.g. 0x180-0x1FF,0x080"
            raise ReplayError(f"--ids {text!r}: {part.strip()!r} is not an id or id range ({example})") from None
        if not 0 <= lo <= hi <= 0x1FFFFFFF:
            raise ReplayError(f"--ids {text!r}: {part.strip()!r} must be 0 <= low <= high <= 0x1FFFFFFF")
        ranges.append((lo, hi))
    return tuple(ranges)


@dataclass(frozen=True)
class ReplayOptions:
    """What to replay and how fast. ``passes`` bounds ``loop`` (None: until interrupted)."""

    rate: float = 1.0
    loop: bool = False
    passes: int | None = None
    start_s: float = 0.0
    end_s: float | None = None
    ids: tuple[tuple[int, int], ...] = ()
    buses: tuple[str, ...] = ()


@dataclass
class ReplayStats:
    """Frames sent per bus and the send-time error (actual − scheduled wall time) of every frame [µs]."""

    sent: dict[str, int] = field(default_factory=dict)
    errors_us: list[float] = field(default_factory=list)
    passes: int = 0
    interrupted: bool = False
    wall_s: float = 0.0
    scheduling: str = "normal"  # "SCHED_FIFO" where the replay loop ran at real-time priority
    steal_share: float | None = None  # of the machine's CPU the hypervisor took meanwhile (bench.machine_cpu)

    def error_percentiles(self) -> tuple[float, float, float]:
        """(p50, p99, max) of the send-time error [µs]; NaN without frames."""
        if not self.errors_us:
            return float("nan"), float("nan"), float("nan")
        a = np.asarray(self.errors_us)
        return float(np.percentile(a, 50)), float(np.percentile(a, 99)), float(a.max())


def select(deliveries: list[Delivery], options: ReplayOptions) -> tuple[list[Delivery], list[int], int]:
    """The frames to send, each one's offset from the start of a pass [ns], and the loop period [ns]."""
    if options.end_s is not None and options.end_s <= options.start_s:
        raise ReplayError(f"--end {options.end_s:g} must be after --start {options.start_s:g}")
    origin = deliveries[0].end_ns if deliveries else 0
    start = origin + round(options.start_s * 1e9)
    end = origin + round(options.end_s * 1e9) if options.end_s is not None else None
    buses = set(options.buses)

    def wanted(d: Delivery) -> bool:
        if d.end_ns < start or (end is not None and d.end_ns >= end):
            return False
        if buses and d.frame.bus not in buses:
            return False
        return not options.ids or any(lo <= d.frame.arbitration_id <= hi for lo, hi in options.ids)

    chosen = [d for d in deliveries if wanted(d)]
    offsets = [d.end_ns - start for d in chosen]
    if end is not None:
        period = end - start
    else:
        gaps = np.diff(np.unique(offsets)) if offsets else np.array([])
        gap = int(np.median(gaps)) if gaps.size else FALLBACK_LOOP_GAP_NS
        period = (offsets[-1] if offsets else 0) + gap
    return chosen, offsets, period


def replay_to_buses(
    deliveries: list[Delivery], buses: Mapping[str, can.BusABC], options: ReplayOptions = ReplayOptions()
) -> ReplayStats:
    """Send the selected frames on ``buses`` (bus name → python-can bus) at their logged times / rate."""
    chosen, offsets, period = select(deliveries, options)
    missing = sorted({d.frame.bus for d in chosen} - set(buses))
    if missing:
        raise ReplayError(f"no bus opened for {', '.join(missing)}")
    stats = ReplayStats(sent={name: 0 for name in sorted({d.frame.bus for d in chosen})})
    passes = options.passes if options.loop else 1
    batches = _batches(chosen, offsets, buses, options.rate)
    errors: list[int] = []
    with realtime_scheduling() as stats.scheduling:
        spin_ns = SPIN_NS if stats.scheduling == "SCHED_FIFO" else 0
        cpu0 = CpuTimes.now()
        wall0 = time.perf_counter_ns()
        try:
            while chosen and (passes is None or stats.passes < passes):
                base = wall0 + round(stats.passes * period / options.rate)
                for offset, sends in batches:
                    target = base + offset
                    _wait_until(target, spin_ns)
                    for send, message, bus in sends:
                        errors.append(time.perf_counter_ns() - target)
                        send(message)
                        stats.sent[bus] += 1
                stats.passes += 1
        except KeyboardInterrupt:
            stats.interrupted = True
        stats.wall_s = (time.perf_counter_ns() - wall0) / 1e9
        stats.steal_share = steal_share_since(cpu0)
    stats.errors_us = (np.asarray(errors, dtype=float) / 1e3).tolist()
    return stats


@contextlib.contextmanager
def realtime_scheduling() -> Iterator[str]:
    """Run the block under ``SCHED_FIFO`` where this process may (root, or CAP_SYS_NICE): no ordinary process
    then delays a send; yields the policy in force ("SCHED_FIFO" or "normal"). Elsewhere the replay sleeps
    to each send time and frames leave by the scheduler's wake-up latency late."""
    try:
        previous = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITY))
    except (AttributeError, OSError):
        yield "normal"
        return
    try:
        yield "SCHED_FIFO"
    finally:
        os.sched_setscheduler(0, previous[0], previous[1])


def _batches(
    chosen: list[Delivery], offsets: list[int], buses: Mapping[str, can.BusABC], rate: float
) -> list[tuple[int, list[tuple]]]:
    """(offset from the pass's start [ns, at ``rate``], [(send, its argument, bus name)]) per send time, the
    messages (datagrams on the host-local fallback) built before the timed loop."""
    batches: list[tuple[int, list[tuple]]] = []
    for d, offset in zip(chosen, offsets, strict=True):
        at = round(offset / rate)
        if not batches or batches[-1][0] != at:
            batches.append((at, []))
        batches[-1][1].append((*prepared_send(buses[d.frame.bus], d.frame), d.frame.bus))
    return batches


def _wait_until(target_ns: int, spin_ns: int = 0) -> None:
    """Sleep until ``spin_ns`` before ``target_ns`` (perf_counter), then spin. Spin only under SCHED_FIFO: an
    ordinary process that spins on a shared 2-core machine is preempted and sends milliseconds late."""
    delay = target_ns - spin_ns - time.perf_counter_ns()
    if delay > 0:
        time.sleep(delay / 1e9)
    while time.perf_counter_ns() < target_ns:
        pass
