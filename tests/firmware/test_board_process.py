"""Board processes on the UDP fallback: one started alone (realtime, bench-top motors) answers a scripted host; one
under the plant's lockstep master drives its wiring region and ends on STOP."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from bench.plant.harness import PlantWiring
from bench.plant.lockstep_master import LockstepMaster
from canbus.codec import BusCodec
from canbus.lockstep_bus import BusPort, LockstepBuses
from canbus.lockstep_clock import LockstepClock
from canbus.protocol import BoardCommand, BoardState, ControlMode, ErrorCode
from canbus.transport import open_bus, receive
from firmware_emulator.wiring import BoardSensors

from .board_host import MATRIX, TICK_NS

REPO = Path(__file__).resolve().parents[2]
BOARD = "hip_l"
BUS = MATRIX.boards[BOARD].bus
CODEC = BusCodec(MATRIX.buses[BUS])


def start_board(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "firmware_emulator.board_process", *args],
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        stderr=subprocess.PIPE,
        text=True,
    )


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait(10)


def setpoint_frames(position: float) -> list:
    values = {"position": position, "velocity": 0.0, "torque": 0.0, "mode": int(ControlMode.POSITION)}
    return [CODEC.encode(MATRIX.joints[j].setpoint, values) for j in MATRIX.boards[BOARD].joints]


def test_a_board_started_alone_answers_a_scripted_host_in_realtime(udp_spec: str):
    """The lead's CLI shape; realtime, no plant. The scripted host waits for each SYNC's feedback before the next
    cycle, so what is checked does not depend on how fast a loaded machine runs either process: one feedback per
    SYNC, the bench-top motor follows, the watchdog trips once the host goes quiet. The watchdog is 5 s here
    (2500 cycles): the host's pause between two setpoints is one round trip, which a loaded CI machine once
    stretched past 1 s; the 2 ms pacing a real host keeps is a wall-clock figure (benchmarks/wall_clock_checks.py)."""
    proc = start_board(BOARD, "--bus", udp_spec, "--duration", "600", "--watchdog-cycles", "2500")  # SIGTERM ends it
    bus = open_bus(udp_spec, MATRIX.buses[BUS].index, node="host")
    try:
        received: list = []

        def drain_until(done, hang_s: float = 20.0) -> None:
            """Receive until ``done(received)``; ``hang_s`` only guards against a dead board."""
            deadline = time.monotonic() + hang_s
            while not done(received):
                assert time.monotonic() < deadline, f"the board stopped answering; got {len(received)} frames"
                frame = receive(bus, BUS, 0.01)
                if frame is not None and (decoded := CODEC.decode(frame)) is not None:
                    received.append(decoded)

        def beat(frames: list) -> int | None:
            beats = [d for d in frames if d.name == "HEARTBEAT_HIP_L"]
            return beats[-1].signals["state"] if beats else None

        drain_until(lambda r: beat(r) == BoardState.READY)
        bus.send(CODEC.encode("NMT", {"command": int(BoardCommand.ENABLE), "node": 1}).to_message())
        drain_until(lambda r: beat(r) == BoardState.ENABLED)
        received.clear()
        target = 0.05
        settled, cycle = 0, 0
        while settled < 25:  # the bench-top motor follows the setpoint (settles within 5 mrad, in wall time)
            assert cycle < 5000, "the bench-top motor never settled at the setpoint"
            bus.send(CODEC.encode("SYNC", {"cycle": cycle % 65536}).to_message())
            for frame in setpoint_frames(target):
                bus.send(frame.to_message())
            cycle += 1
            drain_until(lambda r, n=cycle: [d.name for d in r].count("FEEDBACK_HIP_YAW_L") == n)
            last = next(d.signals for d in reversed(received) if d.name == "FEEDBACK_HIP_YAW_L")
            settled = settled + 1 if abs(last["position"] - target) < 0.005 else 0
        names = [d.name for d in received]
        assert names.count("FEEDBACK_HIP_YAW_L") == cycle  # one per SYNC
        errors = [(d.signals["code"], d.signals["joint"]) for d in received if d.name == "ERROR_HIP_L"]
        assert not errors and beat(received) in (None, BoardState.ENABLED), errors
        assert last["status_enabled"] == 1
        received.clear()
        drain_until(lambda r: beat(r) == BoardState.SAFE_HOLD)  # the host goes quiet: the board's watchdog
        drain_until(lambda r: any(d.name == "ERROR_HIP_L" for d in r))  # may come in after the heartbeat
        assert [d.signals["code"] for d in received if d.name == "ERROR_HIP_L"] == [ErrorCode.WATCHDOG]
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(10)
        output = proc.stderr.read()
        assert code == 0, output
        assert "periods" in output
    finally:
        bus.shutdown()
        stop(proc)


def test_a_sigterm_that_lands_while_a_frame_is_unpacked_still_ends_the_board_cleanly(udp_spec, monkeypatch):
    """The realtime loop receives all the time, so SIGTERM often lands inside the transport. Its handler's
    exception must reach ``main`` as a shutdown (exit 0), not as a transport error (exit 1, once seen in CI)."""
    import canbus.host_local_udp as host_local_udp
    from firmware_emulator.board_process import Shutdown, _raise_shutdown

    def unpack_interrupted(*args, **kwargs):
        _raise_shutdown(signal.SIGTERM, None)

    sender = open_bus(udp_spec, MATRIX.buses[BUS].index, node="host")
    board = open_bus(udp_spec, MATRIX.buses[BUS].index, node=BOARD)
    try:
        sender.send(CODEC.encode("SYNC", {"cycle": 1}).to_message())
        monkeypatch.setattr(host_local_udp.msgpack, "unpackb", unpack_interrupted)
        with pytest.raises(Shutdown):
            receive(board, BUS, 5.0)
    finally:
        sender.shutdown()
        board.shutdown()


def _host(path: str, spec: str, ticks: int, seen: list, errors: list) -> None:
    try:
        with LockstepClock(path, "host") as clock:
            port = BusPort(
                BUS, MATRIX.buses[BUS].index, open_bus(spec, MATRIX.buses[BUS].index, node="host"), 1_000_000
            )
            buses = LockstepBuses("host", clock, [port], len(MATRIX.buses))
            try:
                while (began := buses.begin_tick()) is not None:
                    tick, deliveries = began
                    seen += [(tick.k, CODEC.decode(d.frame)) for d in deliveries if d.frame.sender != "host"]
                    if tick.k == 150:
                        buses.send(CODEC.encode("NMT", {"command": int(BoardCommand.ENABLE), "node": 0}))
                    if tick.k % 5 == 0:
                        buses.send(CODEC.encode("SYNC", {"cycle": tick.k // 5}))
                        for frame in setpoint_frames(0.0):
                            buses.send(frame)
                    buses.end_tick()
            finally:
                port.bus.shutdown()
    except Exception as exc:  # reported by the test thread
        errors.append(exc)


def test_a_board_process_under_the_lockstep_master_drives_its_wiring(tmp_path: Path, udp_spec: str):
    path = str(tmp_path / "clock.sock")
    prefix = f"jbboard{os.getpid()}"
    ticks = 400
    seen: list = []
    errors: list = []
    with PlantWiring(prefix, [BOARD]) as wiring, LockstepMaster(path, [BOARD, "host"], timeout_s=30) as master:
        proc = start_board("--board", BOARD, "--transport", udp_spec, "--clock-socket", path, "--wiring-prefix", prefix)
        host = threading.Thread(target=_host, args=(path, udp_spec, ticks, seen, errors), daemon=True)
        host.start()
        try:
            master.wait_for_followers()
            region = wiring.regions[BOARD]
            commands = []
            for k in range(ticks):
                counts = np.array([0, 0, 200], np.int64)  # hip_pitch_l 200 counts off its zero setpoint
                region.write_sensors(
                    BoardSensors(k, k * TICK_NS, counts, np.ones(3, bool), np.zeros(3))
                )  # fmt: skip
                master.tick(k, k * TICK_NS)
                commands.append(region.read_commands())
            master.stop()
            host.join(20)
            assert proc.wait(20) == 0
        finally:
            stop(proc)
    assert not errors
    assert not commands[100].amplifier_enable.any() and commands[-1].amplifier_enable.all()
    assert commands[-1].t_ns == (ticks - 1) * TICK_NS
    assert commands[-1].joint_torque[2] < -1.0  # the PD pushes hip_pitch_l back toward its setpoint
    beats = [d.signals["state"] for k, d in seen if d is not None and d.name == "HEARTBEAT_HIP_L"]
    assert beats == [BoardState.BOOT, BoardState.ENABLED]  # sent at 2 ms and 102 ms of virtual time
    feedback = [k for k, d in seen if d is not None and d.name == "FEEDBACK_HIP_PITCH_L"]
    # SYNC and 3 setpoints queued in tick k, feedback in k+1 behind them: on the wire until 0.89 ms, seen in k+3
    assert len(feedback) == ticks // 5 and all(k % 5 == 3 for k in feedback)
