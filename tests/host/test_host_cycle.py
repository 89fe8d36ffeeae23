"""The host's cycle against scripted boards: SYNC, enabling, setpoints per the DBC schedule, safe stop."""

from __future__ import annotations

import itertools

from canbus.bus_timing import Delivery
from canbus.codec import BusCodec
from canbus.frame import Frame
from canbus.matrix import CommunicationMatrix
from canbus.protocol import BoardCommand, BoardState, ControlMode, HostState
from host_controller.host import HoldController, Host, HostTiming

MATRIX = CommunicationMatrix.load()
CODECS = {name: BusCodec(bus) for name, bus in MATRIX.buses.items()}
TICK = 400_000


class ScriptedBoards:
    """Every board: heartbeat with its state every cycle, feedback on SYNC; ``silent`` messages are never sent."""

    def __init__(self) -> None:
        self.state = BoardState.READY
        self.silent: set[str] = set()
        self.sync_cycles: list[int] = []
        self.k = 0  # the next tick: time goes on across calls of _run

    def answer(self, frames: list[Frame], t_ns: int) -> list[Delivery]:
        out = []
        for frame in frames:
            decoded = CODECS[frame.bus].decode(frame)
            if decoded.name == "NMT" and decoded.signals["command"] == BoardCommand.ENABLE:
                self.state = BoardState.ENABLED
            if decoded.name == "SYNC":
                self.sync_cycles.append(decoded.signals["cycle"])
                out += self._feedback(frame.bus, decoded.signals["cycle"])
        if t_ns % 2_000_000 == 0:
            for board in MATRIX.boards.values():
                out.append(
                    CODECS[board.bus].encode(
                        f"HEARTBEAT_{board.name.upper()}", {"state": int(self.state)}, sender=board.name
                    )
                )
        return [Delivery(f, t_ns, t_ns, t_ns + TICK) for f in out if _name(f) not in self.silent]

    def _feedback(self, bus: str, cycle: int) -> list[Frame]:
        frames = []
        for joint in MATRIX.joints.values():
            if joint.bus == bus and (cycle * 2_000_000 - joint.offset_ns) % joint.period_ns == 0:
                frames.append(
                    CODECS[bus].encode(joint.feedback, {"position": 0.1 * joint.index / 17}, sender=joint.board)
                )
        sensors = {
            "FT_FORCES_L": {"fz": 196.0},
            "FT_FORCES_R": {"fz": 196.0},
            "FT_TORQUES_L": {},
            "FT_TORQUES_R": {},
            "IMU_ANGLES": {},
            "IMU_RATES": {},
        }
        for name, values in sensors.items():
            if name in _names(bus):
                frames.append(CODECS[bus].encode(name, values))
        return frames


def _names(bus: str) -> set[str]:
    return {m.name for m in MATRIX.buses[bus].db.messages}


def _name(frame: Frame) -> str:
    return CODECS[frame.bus].decode(frame).name


def _run(host: Host, boards: ScriptedBoards, ticks: int) -> list[tuple[int, Frame]]:
    sent: list[tuple[int, Frame]] = []
    pending: list[Delivery] = []
    for k in range(boards.k, boards.k + ticks):
        t = k * TICK
        due = [d for d in pending if d.end_ns <= t]
        pending = [d for d in pending if d.end_ns > t]
        frames = host.tick(t, due)
        sent += [(t, f) for f in frames]
        pending += boards.answer(frames, t)
    boards.k += ticks
    return sent


def test_sync_on_every_bus_at_every_cycle_start():
    host, boards = Host(MATRIX, HoldController()), ScriptedBoards()
    sent = _run(host, boards, 5 * 10)
    syncs = [(t, f.bus) for t, f in sent if _name(f) == "SYNC"]
    assert len(syncs) == 10 * 5 and all(t % 2_000_000 == 0 for t, _ in syncs)
    assert boards.sync_cycles[:5] == [0] * 5 and boards.sync_cycles[-1] == 9


def test_enables_all_boards_then_sends_setpoints_on_the_dbc_schedule():
    host, boards = Host(MATRIX, HoldController()), ScriptedBoards()
    sent = _run(host, boards, 5 * 20)
    nmt = [CODECS[f.bus].decode(f).signals for _, f in sent if _name(f) == "NMT"]
    assert [n["command"] for n in nmt[:10]] == [BoardCommand.SET_MODE] * 5 + [BoardCommand.ENABLE] * 5
    assert all(n["mode"] == ControlMode.POSITION for n in nmt[:5])
    assert host.state is HostState.STANDING
    per_cycle: dict[int, set[str]] = {}
    for t, f in sent:
        if _name(f).startswith("SETPOINT_"):
            assert t % 2_000_000 == host.timing.compute_offset_ns
            per_cycle.setdefault(t // 2_000_000, set()).add(_name(f))
    even, odd = per_cycle[18], per_cycle[19]
    assert "SETPOINT_SHOULDER_PITCH_L" in even and "SETPOINT_SHOULDER_PITCH_L" not in odd
    assert "SETPOINT_SHOULDER_PITCH_R" in odd and "SETPOINT_SHOULDER_PITCH_R" not in even
    assert len(even) == len(odd) == 15
    knee = [CODECS[f.bus].decode(f).signals["position"] for _, f in sent if _name(f) == "SETPOINT_KNEE_L"]
    assert abs(knee[-1] - 0.1 * 3 / 17) < 1e-4  # holds the measured position


def test_missing_feedback_flags_it_then_stops_safely_after_the_limit():
    host, boards = Host(MATRIX, HoldController(), HostTiming(stale_cycles_limit=3)), ScriptedBoards()
    _run(host, boards, 5 * 10)
    assert host.state is HostState.STANDING
    boards.silent.add("FEEDBACK_KNEE_L")
    sent = _run(host, boards, 5 * 10)
    stale = [r for r in host.reports if "FEEDBACK_KNEE_L" in r.stale]
    assert 3 <= len(stale) <= 5
    assert host.state is HostState.SAFE_STOP
    assert any("FEEDBACK_KNEE_L" in text for _, text in host.events)
    commands = [CODECS[f.bus].decode(f).signals["command"] for _, f in sent if _name(f) == "NMT"]
    assert BoardCommand.DISABLE in commands


def test_lost_heartbeat_stops_safely():
    host, boards = Host(MATRIX, HoldController()), ScriptedBoards()
    _run(host, boards, 5 * 10)
    boards.silent.add("HEARTBEAT_ARM_R")
    _run(host, boards, 5 * 200)
    assert host.state is HostState.SAFE_STOP
    assert any("heartbeat lost: arm_r" in text for _, text in host.events)


class TorqueModes(HoldController):
    """A controller that runs the boards in computed torque's modes and is active while they come up."""

    mode = ControlMode.TORQUE
    board_modes = {"ankle": ControlMode.ANKLE_TORQUE}  # noqa: RUF012
    active_while_enabling = True


def test_set_mode_per_board_when_kinds_run_different_modes_and_setpoints_carry_their_board_mode():
    controller = TorqueModes()
    host, boards = Host(MATRIX, controller), ScriptedBoards()
    sent = _run(host, boards, 5 * 20)
    set_mode = {
        s["node"]: s["mode"]
        for s in (CODECS[f.bus].decode(f).signals for _, f in sent if _name(f) == "NMT")
        if s["command"] == BoardCommand.SET_MODE
    }
    expected = {
        b.node_id: (ControlMode.ANKLE_TORQUE if b.kind == "ankle" else ControlMode.TORQUE)
        for b in MATRIX.boards.values()
    }
    assert set_mode == expected
    for _, f in sent:
        if _name(f).startswith("SETPOINT_"):
            joint = next(j for j in MATRIX.joints.values() if j.setpoint == _name(f))
            assert CODECS[f.bus].decode(f).signals["mode"] == expected[MATRIX.boards[joint.board].node_id]


def test_modeled_compute_latency_delays_every_cycles_setpoints_by_that_much():
    host, boards = Host(MATRIX, HoldController(), HostTiming(modeled_compute_ns=4_000_000)), ScriptedBoards()
    sent = _run(host, boards, 5 * 30)
    times = sorted({t for t, f in sent if _name(f) == "SETPOINT_KNEE_L"})
    assert len(times) >= 10
    assert all(t % 2_000_000 == host.timing.compute_offset_ns for t in times)  # 4 ms after a compute point
    assert all(b - a == 2_000_000 for a, b in itertools.pairwise(times))  # one per cycle: pipelined
    first_compute = min(r.t_ns for r in host.reports if r.state is not HostState.IDLE)
    assert times[0] >= first_compute + 4_000_000
