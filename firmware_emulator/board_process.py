"""A process running one or more emulated boards on their CAN buses.

``python -m firmware_emulator.board_process --board NAME [--board NAME …] [options]`` (the bench's
``johnnie-bench board NAME --bus SPEC`` calls :func:`main` with the same arguments). One board per process is
the default; several ``--board`` options host several boards in one process (fewer processes on 2 cores).

Clocks:

* ``lockstep`` (``--clock-socket PATH``): the process is one follower of the plant's lockstep master, named
  after its board (``boards:a+b`` for several). Per tick: read the frames the bus models deliver, read the
  sensors from the wires, :meth:`Board.step`, write the commands, send the frames, acknowledge the tick.
* ``realtime``: a 0.4 ms periodic task on the wall clock (``time.monotonic_ns``; the process sleeps until the
  next period, overruns are counted and the missed periods skipped), frames received without blocking. With
  ``--clock-socket`` the first period waits for the plant's START (the bench's common t = 0).

Wires: ``--wiring-prefix PREFIX`` attaches the plant's shared-memory regions; ``--plant none`` (the default
without a prefix) closes each board's loop with :class:`~firmware_emulator.bench_top.BenchTopDrives`, its
unloaded motors, so a board started alone works against any host — e.g. beside real hardware.

Board events (state changes, errors) go to the logger as ``foxglove.Log`` records on ``/log``
(``--telemetry PATH``), or to stderr when there is no logger. SIGTERM and SIGINT end the loop cleanly.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import NoReturn, Protocol

import can
import numpy as np

from canbus.bus_faults import FaultEvent, bus_faults_from_json
from canbus.bus_timing import Delivery
from canbus.frame import Frame
from canbus.lockstep_bus import BusPort, LockstepBuses, missed_deliveries, received_by
from canbus.lockstep_clock import TICK_NS, LockstepClock, LockstepError, common_start_ns, yield_to_the_master
from canbus.matrix import CommunicationMatrix
from canbus.protocol import BoardState, ErrorCode
from canbus.telemetry import TelemetrySender
from canbus.transport import TransportError, default_spec, open_bus, receive, send
from firmware_emulator.bench_top import BenchTopDrives
from firmware_emulator.board import SAMPLE_PERIOD_NS, Board, BoardConfig, BoardReport
from firmware_emulator.board_faults import BoardFault, BoardFaults, board_faults_from_json
from firmware_emulator.wiring import BoardSensors, BoardWiring, region_name

LOG_TOPIC = "/log"
FAULTS_TOPIC = "/faults"
_INFO, _WARNING, _ERROR = 2, 3, 4  # foxglove.Log levels


class Wires(Protocol):
    """What a board drives and reads: the plant's region or the bench-top motors."""

    def read_sensors(self) -> BoardSensors: ...
    def write_commands(self, joint_torque: np.ndarray, amplifier_enable: np.ndarray, t_ns: int = 0) -> None: ...
    def close(self) -> None: ...


class Shutdown(BaseException):
    """SIGTERM or SIGINT: leave the loop and clean up. A BaseException, as KeyboardInterrupt is: the signal may land
    inside any ``except Exception`` on the way (a transport's unpacking, a codec's), which must not turn it into an
    error and the clean end into exit code 1."""


@dataclass
class HostedBoard:
    board: Board
    wires: Wires
    step_ns: int = 0  # wall time of all its periods so far [ns] (a sum, not a list: runs last hours)
    steps: int = 0
    faults: BoardFaults = field(default_factory=lambda: BoardFaults([]))


@dataclass
class RunStats:
    periods: int = 0
    overruns: int = 0
    send_errors: int = 0


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="johnnie-bench board", description="Run emulated C167CS boards on their CAN buses."
    )
    parser.add_argument("names", nargs="*", metavar="NAME", help="board name (same as --board)")
    parser.add_argument("--board", action="append", default=[], help="board to run (repeatable)")
    parser.add_argument("--transport", "--bus", dest="transport", help="transport spec, e.g. socketcan:vcan*, udp")
    parser.add_argument("--clock", choices=("lockstep", "realtime"), help="default: lockstep with --clock-socket")
    parser.add_argument("--clock-socket", help="the plant's clock socket (lockstep: every tick; realtime: t = 0)")
    parser.add_argument("--follower-name", help="lockstep follower name (default: the board, or boards:a+b)")
    parser.add_argument("--wiring-prefix", help="shared-memory prefix of the plant's wiring regions")
    parser.add_argument("--plant", choices=("wiring", "none"), help="default: wiring with --wiring-prefix")
    parser.add_argument("--telemetry", help="the logger's telemetry socket")
    parser.add_argument("--duration", type=float, help="realtime: seconds to run (default: until SIGTERM)")
    parser.add_argument(
        "--watchdog-cycles",
        type=int,
        help="setpoint cycles without a setpoint before the safe state (default 5; more beside a slow host)",
    )
    parser.add_argument("--faults", default="[]", help="board faults as JSON (firmware_emulator.board_faults)")
    parser.add_argument("--bus-faults", default="[]", help="lockstep: bus faults as JSON (canbus.bus_faults)")
    parser.add_argument(
        "--join-at-ns", type=int, help="lockstep: a restarted board process joins the running run at this time"
    )
    args = parser.parse_args(argv)
    args.boards = list(dict.fromkeys(args.names + args.board))
    if not args.boards:
        parser.error("name at least one board")
    args.clock = args.clock or ("lockstep" if args.clock_socket else "realtime")
    args.plant = args.plant or ("wiring" if args.wiring_prefix else "none")
    if args.clock == "lockstep" and not args.clock_socket:
        parser.error("--clock lockstep needs --clock-socket")
    if args.plant == "wiring" and not args.wiring_prefix:
        parser.error("--plant wiring needs --wiring-prefix")
    return args


def _log(telemetry: TelemetrySender, log_time_ns: int, board: str, level: int, message: str) -> None:
    if telemetry.path is None:
        print(f"{board}: {message}", file=sys.stderr, flush=True)
        return
    record = {
        "timestamp": {"sec": log_time_ns // 1_000_000_000, "nsec": log_time_ns % 1_000_000_000},
        "level": level,
        "message": message,
        "name": board,
        "file": "",
        "line": 0,
    }
    telemetry.send(LOG_TOPIC, log_time_ns, record)


def _report_text(report: BoardReport) -> tuple[int, str]:
    event = report.event
    if event.error == ErrorCode.NONE:
        return _INFO, f"{event.state.name} mode {event.mode.name}: {event.message}"
    level = _ERROR if event.state == BoardState.FAULT else _WARNING
    where = "" if report.joint == 255 else f" joint {report.joint}"
    return level, f"ERROR {event.error.name}{where}: {event.message}"


class BoardProcess:
    """The boards of one process, their wires and their buses."""

    def _board_config(self) -> BoardConfig:
        config = BoardConfig()
        if self.args.watchdog_cycles:
            config = replace(config, firmware=replace(config.firmware, watchdog_cycles=self.args.watchdog_cycles))
        return config

    def __init__(self, args: argparse.Namespace, matrix: CommunicationMatrix) -> None:
        self.args = args
        self.matrix = matrix
        unknown = [b for b in args.boards if b not in matrix.boards]
        if unknown:
            raise SystemExit(f"unknown board {', '.join(unknown)}; boards: {', '.join(matrix.boards)}")
        self.name = args.follower_name or (
            args.boards[0] if len(args.boards) == 1 else "boards:" + "+".join(args.boards)
        )
        self.spec = args.transport or default_spec(len(matrix.buses))
        self.telemetry = TelemetrySender(args.telemetry, blocking=args.clock == "lockstep")
        self.hosted: list[HostedBoard] = []
        self.buses: dict[str, can.BusABC] = {}
        self.stats = RunStats()
        self.clock: LockstepClock | None = None
        self.restarts: list[BoardFault] = []  # lockstep, one board: board_restart faults, done as process deaths

    def open(self) -> None:
        faults = board_faults_from_json(self.args.faults)
        if self.args.clock == "lockstep" and len(self.args.boards) == 1:  # a real process death (run_lockstep)
            self.restarts = sorted((f for f in faults if f.kind == "board_restart"), key=lambda f: f.start_ns)
            faults = [f for f in faults if f.kind != "board_restart"]
        for name in self.args.boards:
            wires: Wires
            if self.args.plant == "wiring":
                wires = BoardWiring.attach(region_name(self.args.wiring_prefix, name), name)
            else:
                wires = BenchTopDrives(name)
            board_faults = BoardFaults([f for f in faults if f.board == name])
            self.hosted.append(HostedBoard(Board(self.matrix, name, self._board_config()), wires, faults=board_faults))
        if self.args.join_at_ns is None:
            self.open_buses()

    def open_buses(self) -> None:
        for bus in dict.fromkeys(h.board.info.bus for h in self.hosted):
            self.buses[bus] = open_bus(self.spec, self.matrix.buses[bus].index, node=self.name)

    def close(self) -> None:
        for hosted in self.hosted:
            hosted.wires.close()
        for bus in self.buses.values():
            bus.shutdown()
        if self.clock is not None:
            self.clock.close()
        self.telemetry.close()

    def step(
        self, t_ns: int, frames: dict[str, list[Frame]], log_time_ns: int, missed: Sequence[Delivery] = ()
    ) -> list[Frame]:
        """Every hosted board's period at board time ``t_ns`` with the frames of its bus (less those it missed
        while bus-off, ``missed``); returns the frames to send."""
        outgoing: list[Frame] = []
        clock = time.perf_counter_ns
        for hosted in self.hosted:
            board = hosted.board
            start = clock()
            received = frames.get(board.info.bus, ())
            if missed:
                received = received_by(board.name, received, missed)
            board, out = hosted.faults.step(board, t_ns, hosted.wires.read_sensors(), received)
            hosted.board = board
            if hosted.faults.events:
                self._report_faults(hosted, log_time_ns - t_ns)
            if board.joints:
                hosted.wires.write_commands(out.joint_torque, out.amplifier_enable, t_ns)
            hosted.step_ns += clock() - start
            hosted.steps += 1
            outgoing += out.frames
            for report in out.reports:
                level, text = _report_text(report)
                _log(self.telemetry, log_time_ns, board.name, level, text)
        self.stats.periods += 1
        return outgoing

    def _report_faults(self, hosted: HostedBoard, epoch_ns: int) -> None:
        """Fault starts and ends to the log (a fault still running when the run ends logs no end)."""
        for event in hosted.faults.events:
            self.telemetry.send(FAULTS_TOPIC, epoch_ns + event.t_ns, event.record())
        hosted.faults.events = []

    def run_lockstep(self) -> None:
        yield_to_the_master()
        join = self.args.join_at_ns
        self.clock = LockstepClock(self.args.clock_socket, self.name, join_at_ns=join)
        if join is not None:
            self._power_on(self.clock.wait_admitted() * TICK_NS)
            self.open_buses()
            self.clock.ready()
        ports = [
            BusPort(b, self.matrix.buses[b].index, bus, self.matrix.buses[b].bitrate) for b, bus in self.buses.items()
        ]
        buses = LockstepBuses(
            self.name, self.clock, ports, len(self.matrix.buses), faults=bus_faults_from_json(self.args.bus_faults)
        )
        while (began := buses.begin_tick()) is not None:
            tick, deliveries = began
            dying = next((f for f in self.restarts if f.start_ns <= tick.t_ns < f.end_ns), None)
            if dying is not None:
                self._die(dying, tick.t_ns)
            frames: dict[str, list[Frame]] = defaultdict(list)
            for delivery in deliveries:
                frames[delivery.frame.bus].append(delivery.frame)
            for frame in self.step(tick.t_ns, frames, tick.t_ns, missed_deliveries(deliveries)):
                buses.send(frame)
            buses.end_tick()

    def _die(self, fault: BoardFault, t_ns: int) -> NoReturn:
        """board_restart: the board's processor dies — its amplifiers' enable line drops (they switch off), the
        process leaves the run and is killed (SIGKILL); the bench starts it again to join at the fault's end."""
        hosted = self.hosted[0]
        _log(self.telemetry, t_ns, hosted.board.name, _ERROR, "processor dead (board_restart): process killed")
        event = FaultEvent(t_ns, fault.index, fault.kind, fault.board, "start", {})
        self.telemetry.send(FAULTS_TOPIC, t_ns, event.record())
        n = len(hosted.board.joints)
        if n:
            hosted.wires.write_commands(np.zeros(n), np.zeros(n, bool), t_ns)
        self.clock.leave(fault.end_ns)
        os.kill(os.getpid(), signal.SIGKILL)
        raise AssertionError("unreachable")

    def _power_on(self, t_ns: int) -> None:
        """The restarted process joins at ``t_ns``: a fresh firmware in BOOT (everything in RAM lost)."""
        for hosted in self.hosted:
            hosted.board = Board(self.matrix, hosted.board.name, self._board_config(), t_ns)
        back = [f for f in self.restarts if f.start_ns < t_ns <= f.end_ns + TICK_NS]
        for fault in back:
            periods = (fault.end_ns - fault.start_ns) // SAMPLE_PERIOD_NS
            event = FaultEvent(t_ns, fault.index, fault.kind, fault.board, "end", {"dead_periods": periods})
            self.telemetry.send(FAULTS_TOPIC, t_ns, event.record())
        self.restarts = [f for f in self.restarts if f.start_ns >= t_ns]

    def run_realtime(self, duration_s: float | None) -> None:
        start = common_start_ns(self.args.clock_socket, self.name) if self.args.clock_socket else time.monotonic_ns()
        end = None if duration_s is None else start + round(duration_s * 1e9)
        k = 0
        while end is None or time.monotonic_ns() < end:
            frames = {name: self._drain(name, bus) for name, bus in self.buses.items()}
            for frame in self.step(k * SAMPLE_PERIOD_NS, frames, time.time_ns()):
                self._send(frame)
            k += 1
            lag = time.monotonic_ns() - (start + k * SAMPLE_PERIOD_NS)
            if lag < 0:
                time.sleep(-lag * 1e-9)
            elif lag > SAMPLE_PERIOD_NS:
                self.stats.overruns += 1
                k += lag // SAMPLE_PERIOD_NS  # skip the periods that are already over

    def _drain(self, name: str, bus: can.BusABC) -> list[Frame]:
        frames = []
        while (frame := receive(bus, name, 0.0)) is not None:
            frames.append(frame)
        return frames

    def _send(self, frame: Frame) -> None:
        try:
            send(self.buses[frame.bus], frame)
        except can.CanError:
            self.stats.send_errors += 1  # a full transmit queue: the frame is lost, as on a real controller

    def summary(self) -> str:
        parts = [f"{self.name}: {self.stats.periods} periods"]
        if self.args.clock == "realtime":
            parts.append(f"{self.stats.overruns} overruns, {self.stats.send_errors} send errors")
        for hosted in self.hosted:
            if hosted.steps:
                parts.append(f"{hosted.board.name} step {hosted.step_ns / hosted.steps / 1e3:.0f} µs mean")
        return ", ".join(parts)


def _raise_shutdown(signum: int, frame: object) -> None:
    raise Shutdown(signal.Signals(signum).name)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the boards until the lockstep master stops, ``--duration`` is over, or SIGTERM/SIGINT."""
    args = parse_args(argv)
    process = BoardProcess(args, CommunicationMatrix.load())
    previous = {s: signal.signal(s, _raise_shutdown) for s in (signal.SIGTERM, signal.SIGINT)}
    code = 0
    try:
        process.open()
        if args.clock == "lockstep":
            process.run_lockstep()
        else:
            process.run_realtime(args.duration)
    except Shutdown:
        pass
    except (LockstepError, TransportError, FileNotFoundError) as exc:
        print(f"{process.name}: {exc}", file=sys.stderr)
        code = 1
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        print(process.summary(), file=sys.stderr, flush=True)
        process.close()
    return code


if __name__ == "__main__":
    sys.exit(main())
