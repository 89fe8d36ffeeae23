"""Board firmware state machine: boot, enable, watchdog → safe hold → ramp → safe off, commands, bad frames."""

from __future__ import annotations

import pytest

from canbus.protocol import BoardCommand, BoardState, ControlMode, ErrorCode
from firmware_emulator.firmware_state import FirmwareConfig, FirmwareState

MS = 1_000_000
CONFIG = FirmwareConfig(boot_ns=50 * MS, host_cycle_ns=2 * MS, watchdog_cycles=5, hold_ns=500 * MS, ramp_ns=200 * MS)


def ready() -> FirmwareState:
    fw = FirmwareState(CONFIG, now_ns=0)
    fw.tick(50 * MS)
    assert fw.state == BoardState.READY
    return fw


def enabled(at: int = 60 * MS) -> FirmwareState:
    fw = ready()
    fw.on_command(BoardCommand.ENABLE, 0, at)
    assert fw.state == BoardState.ENABLED
    return fw


def test_boot_waits_for_the_boot_time_then_ready():
    fw = FirmwareState(CONFIG, now_ns=0)
    assert fw.state == BoardState.BOOT
    assert fw.tick(49 * MS) == []
    assert fw.torque_scale(49 * MS) == 0.0
    events = fw.tick(50 * MS)
    assert [(e.state, e.error) for e in events] == [(BoardState.READY, ErrorCode.NONE)]
    assert not fw.amplifiers_on


def test_enable_only_after_boot():
    fw = FirmwareState(CONFIG, now_ns=0)
    events = fw.on_command(BoardCommand.ENABLE, 0, 10 * MS)
    assert fw.state == BoardState.BOOT
    assert [e.error for e in events] == [ErrorCode.MODE_REJECTED]
    fw.tick(50 * MS)
    events = fw.on_command(BoardCommand.ENABLE, 0, 51 * MS)
    assert [(e.state, e.error) for e in events] == [(BoardState.ENABLED, ErrorCode.NONE)]
    assert fw.torque_scale(51 * MS) == 1.0
    assert fw.on_command(BoardCommand.ENABLE, 0, 52 * MS) == []  # already enabled


def test_setpoints_keep_the_watchdog_quiet():
    fw = enabled()
    for k in range(1, 200):
        now = 60 * MS + k * 2 * MS
        fw.on_setpoint(now)
        assert fw.tick(now + MS) == []
    assert fw.state == BoardState.ENABLED


def test_watchdog_after_the_configured_host_cycles():
    fw = enabled(at=60 * MS)
    fw.on_setpoint(100 * MS)
    assert fw.tick(110 * MS) == []  # exactly 5 cycles: still fine
    assert not fw.setpoint_stale(101 * MS)
    assert fw.setpoint_stale(103 * MS)
    events = fw.tick(110 * MS + 1)
    assert [(e.state, e.error) for e in events] == [
        (BoardState.SAFE_HOLD, ErrorCode.NONE),
        (BoardState.SAFE_HOLD, ErrorCode.WATCHDOG),
    ]
    assert fw.last_error == ErrorCode.WATCHDOG
    assert fw.amplifiers_on


def test_watchdog_also_fires_if_no_setpoint_ever_follows_enable():
    fw = enabled(at=60 * MS)
    assert fw.tick(70 * MS) == []
    assert fw.tick(70 * MS + 1)[0].state == BoardState.SAFE_HOLD


def test_safe_hold_then_torque_ramps_to_zero_then_safe_off():
    fw = enabled(at=0)
    start = CONFIG.watchdog_ns + 1
    fw.tick(start)
    assert fw.state == BoardState.SAFE_HOLD
    assert fw.torque_scale(start + 499 * MS) == 1.0  # hold with full torque (damped PD)
    assert fw.torque_scale(start + 600 * MS) == pytest.approx(0.5)
    assert fw.tick(start + 699 * MS) == []
    fw.on_setpoint(start + 650 * MS)  # setpoints alone do not leave the safe state
    events = fw.tick(start + 700 * MS)
    assert [e.state for e in events] == [BoardState.SAFE_OFF]
    assert fw.torque_scale(start + 700 * MS) == 0.0
    assert not fw.amplifiers_on


def test_enable_leaves_the_safe_state_and_rearms_the_watchdog():
    fw = enabled(at=0)
    fw.tick(CONFIG.watchdog_ns + 1)
    fw.on_command(BoardCommand.ENABLE, 0, 20 * MS)
    assert fw.state == BoardState.ENABLED
    assert fw.tick(30 * MS) == []
    assert fw.tick(30 * MS + 1)[0].state == BoardState.SAFE_HOLD


def test_disable_returns_to_ready_and_reset_reboots():
    fw = enabled()
    events = fw.on_command(BoardCommand.DISABLE, 0, 70 * MS)
    assert [e.state for e in events] == [BoardState.READY]
    assert fw.torque_scale(70 * MS) == 0.0
    assert fw.tick(200 * MS) == []  # no watchdog when not enabled
    fw.on_unknown_frame(201 * MS)
    events = fw.on_command(BoardCommand.RESET, 0, 210 * MS)
    assert [e.state for e in events] == [BoardState.BOOT]
    assert fw.unknown_frames == 0 and fw.last_error == ErrorCode.NONE
    assert fw.tick(259 * MS) == []
    assert fw.tick(260 * MS)[0].state == BoardState.READY


def test_mode_switch_only_from_safe_states():
    fw = ready()
    assert fw.mode == CONFIG.initial_mode
    events = fw.on_command(BoardCommand.SET_MODE, ControlMode.TORQUE, 60 * MS)
    assert fw.mode == ControlMode.TORQUE
    assert [(e.mode, e.error) for e in events] == [(ControlMode.TORQUE, ErrorCode.NONE)]
    fw.on_command(BoardCommand.ENABLE, 0, 61 * MS)
    events = fw.on_command(BoardCommand.SET_MODE, ControlMode.POSITION, 62 * MS)
    assert fw.mode == ControlMode.TORQUE
    assert [e.error for e in events] == [ErrorCode.MODE_REJECTED]
    fw.tick(80 * MS)  # watchdog → SAFE_HOLD, a safe state
    fw.on_command(BoardCommand.SET_MODE, ControlMode.POSITION, 81 * MS)
    assert fw.mode == ControlMode.POSITION


def test_bad_frames_are_counted_and_reported_rate_limited():
    fw = enabled()
    events = fw.on_unknown_frame(61 * MS, "id 0x7ff")
    assert [e.error for e in events] == [ErrorCode.UNKNOWN_FRAME]
    assert fw.on_unknown_frame(62 * MS) == []  # counted, but not reported again within 100 ms
    assert [e.error for e in fw.on_invalid_frame(63 * MS)] == [ErrorCode.INVALID_FRAME]
    assert [e.error for e in fw.on_command(99, 0, 64 * MS)] == []  # unknown command: invalid, rate-limited
    assert fw.on_command(BoardCommand.SET_MODE, 42, 300 * MS)[0].error == ErrorCode.INVALID_FRAME
    assert (fw.unknown_frames, fw.invalid_frames) == (2, 3)
    assert fw.last_error == ErrorCode.INVALID_FRAME
    assert [e.error for e in fw.on_unknown_frame(161 * MS)] == [ErrorCode.UNKNOWN_FRAME]
    assert fw.state == BoardState.ENABLED  # never fatal


def test_fault_until_reset():
    fw = enabled()
    events = fw.on_fault(ErrorCode.ENCODER, 70 * MS, "count jump")
    assert [(e.state, e.error) for e in events] == [
        (BoardState.FAULT, ErrorCode.NONE),
        (BoardState.FAULT, ErrorCode.ENCODER),
    ]
    assert fw.torque_scale(70 * MS) == 0.0
    assert fw.on_command(BoardCommand.ENABLE, 0, 71 * MS)[0].error == ErrorCode.MODE_REJECTED
    assert fw.on_command(BoardCommand.DISABLE, 0, 72 * MS) == []
    assert fw.state == BoardState.FAULT
    fw.on_command(BoardCommand.RESET, 0, 80 * MS)
    assert fw.state == BoardState.BOOT
