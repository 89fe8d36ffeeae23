"""The central PC's cycle: SYNC, read the cycle's sensor frames, estimate, control, send setpoints.

Per host cycle of ``matrix.host_cycle_ns`` (2 ms, ``dbc/README.md``): at the cycle start the host sends SYNC on
every bus (the boards sample and answer with feedback), at ``compute_offset_ns`` into the cycle it takes what
arrived, flags what did not (last value kept), runs the controller and sends the setpoints; the boards apply
them before the next SYNC. Missing frames are counted per message over consecutive cycles; beyond
``stale_cycles_limit`` the host stops safely (every board to its safe state, ``HostState.SAFE_STOP``). The same
happens when a board's heartbeat is lost or reports that the board left ENABLED (its watchdog, a fault, a
reboot), and when the estimate or the controller's setpoints hold a NaN or an infinity (they are never sent).
In SAFE_STOP the host repeats DISABLE with its heartbeat while a board still reports ENABLED (the first
one may have been lost on a faulty bus). The host never blocks on a frame.

This module does no I/O: :class:`Host` takes delivered frames and the time, and returns frames to send and
telemetry records; ``host_process`` connects it to the buses and the clock.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from canbus.bus_timing import Delivery
from canbus.codec import BusCodec
from canbus.frame import Frame
from canbus.matrix import MS, CommunicationMatrix
from canbus.protocol import BoardCommand, BoardState, ControlMode, HostState
from host_controller.robot_state import RobotState

HEARTBEAT_PERIOD_NS = 100 * MS


@dataclass(frozen=True)
class HostTiming:
    """Timing parameters of the host (virtual time in lockstep)."""

    compute_offset_ns: int = 1_200_000  # when in the cycle the host computes (all feedback is in by then)
    # Computation time before a cycle's setpoints leave (the paper's 4 ms for computed torque). Modeled as latency:
    # the host keeps its cycle, and each cycle's setpoints leave this long after its compute point (pipelined when
    # longer than a cycle), so the boards get torques computed from the state of that much earlier.
    modeled_compute_ns: int = 0
    stale_cycles_limit: int = 5  # consecutive cycles a message may be missing before the safe stop
    heartbeat_timeout_ns: int = 350 * MS  # board heartbeat lost ⇒ safe stop
    enable_timeout_ns: int = 2_000 * MS  # boards must report ENABLED within this


@dataclass
class JointSetpoints:
    """Setpoints of the 17 joints in the matrix's joint order: position [rad], velocity [rad/s], torque [N·m]
    (ANKLE_TORQUE: on ankle_roll and ankle_pitch the foot torques T_x, T_y of the sole, dbc/README.md)."""

    position: np.ndarray
    velocity: np.ndarray
    torque: np.ndarray


class Controller(Protocol):
    """A host control law: from the estimated state to joint setpoints, once per host cycle.

    ``mode``: the boards' control mode; a controller may set ``board_modes`` (board kind → mode) for kinds that
    run another one (computed torque: joint boards TORQUE, ankle boards ANKLE_TORQUE); and
    ``active_while_enabling = True`` to be started with the ENABLE command and asked for setpoints while the boards
    come up (torque modes: the host's hold setpoints would drive no torque)."""

    mode: ControlMode

    def start(self, t_ns: int, state: RobotState) -> None: ...

    def setpoints(self, t_ns: int, state: RobotState) -> JointSetpoints: ...

    @property
    def finished(self) -> bool: ...


class HoldController:
    """Holds the joint positions measured when the host enabled the boards (standing still)."""

    mode = ControlMode.POSITION
    walks = False

    def __init__(self) -> None:
        self._q: np.ndarray | None = None

    def start(self, t_ns: int, state: RobotState) -> None:
        self._q = state.q.copy()

    def setpoints(self, t_ns: int, state: RobotState) -> JointSetpoints:
        q = self._q if self._q is not None else state.q
        zero = np.zeros_like(q)
        return JointSetpoints(q.copy(), zero, zero.copy())

    @property
    def finished(self) -> bool:
        return False


@dataclass
class CycleReport:
    """What the host did in one cycle, for the timing channel."""

    cycle: int
    t_ns: int
    state: HostState
    compute_ns: int = 0
    stale: list[str] = field(default_factory=list)
    late_frames: int = 0
    reference: dict | None = None  # the controller's references of this cycle (COG, ZMP, feet), if it has them
    footsteps: dict | None = None  # the controller's footstep plan, when it is new this cycle


def _non_finite_estimate(robot: RobotState) -> list[str]:
    """The parts of the host's estimate that hold a NaN or an infinity: nothing to control on (safe stop)."""
    parts = {
        "q": robot.q,
        "qd": robot.qd,
        "tau": robot.tau,
        "orientation": robot.orientation,
        "rate": robot.rate,
        "acceleration": robot.acceleration,
    }
    for side, foot in robot.feet.items():
        parts |= {f"force {side}": foot.force, f"torque {side}": foot.torque}
    return [name for name, values in parts.items() if not np.isfinite(values).all()]


def _non_finite_setpoints(setpoints: JointSetpoints, joints: list[str]) -> list[str]:
    """The joints whose setpoint holds a NaN or an infinity (a singular Jacobian, a bad estimate): never sent."""
    finite = np.isfinite(setpoints.position) & np.isfinite(setpoints.velocity) & np.isfinite(setpoints.torque)
    return [] if finite.all() else [joints[i] for i in np.flatnonzero(~finite)]


class Host:
    """The host's logic; feed it every tick with :meth:`tick`."""

    def __init__(self, matrix: CommunicationMatrix, controller: Controller, timing: HostTiming | None = None) -> None:
        self.matrix = matrix
        self.controller = controller
        self.timing = timing or HostTiming()
        self.cycle_ns = matrix.host_cycle_ns
        self.codecs = {name: BusCodec(bus) for name, bus in matrix.buses.items()}
        self.robot = RobotState(matrix)
        self.state = HostState.IDLE
        self.cycle = -1
        self.board_states: dict[str, BoardState] = {}
        self.heartbeat_seen: dict[str, int] = {}
        self.missing_cycles: dict[str, int] = {}
        self.reports: list[CycleReport] = []  # drained by the caller (telemetry)
        self.events: list[tuple[int, str]] = []  # drained by the caller
        self._enable_sent_ns: int | None = None
        self._pending_setpoints: deque[tuple[int, list[Frame]]] = deque()
        self._setpoint_counter = 0
        self._heartbeat_counter = 0
        self._heartbeat_boards = {f"HEARTBEAT_{b.upper()}": b for b in matrix.boards}
        modes = getattr(controller, "board_modes", {})
        self.board_modes = {b.name: modes.get(b.kind, controller.mode) for b in matrix.boards.values()}
        self._joint_modes = [self.board_modes[j.board] for j in matrix.joints.values()]
        # Per joint, in the matrix's order: its index, its SETPOINT message's payload encoder, frame id and id format,
        # its bus, when it is due, its mode.
        self._setpoint_table = [
            (i, *self.codecs[j.bus].payload_encoder(j.setpoint), j.bus, j.offset_ns, j.period_ns, int(mode))
            for (i, j), mode in zip(enumerate(matrix.joints.values()), self._joint_modes, strict=True)
        ]
        self._active_while_enabling = bool(getattr(controller, "active_while_enabling", False))

    # ---------------------------------------------------------------------------------------------------------
    def tick(self, t_ns: int, deliveries: list[Delivery]) -> list[Frame]:
        """Process the frames delivered up to ``t_ns`` and return the frames to send at ``t_ns``."""
        for delivery in deliveries:
            if delivery.frame.sender != "host":
                self._receive(delivery)
        out: list[Frame] = []
        phase = t_ns % self.cycle_ns
        if phase == 0:
            self.cycle = t_ns // self.cycle_ns
            out += self._cycle_start(t_ns)
        if phase == self.timing.compute_offset_ns and self.cycle >= 0:
            out += self._compute(t_ns)
        while self._pending_setpoints and t_ns >= self._pending_setpoints[0][0]:
            out += self._pending_setpoints.popleft()[1]
        return out

    def _receive(self, delivery: Delivery) -> None:
        frame = delivery.frame
        decoded = self.codecs[frame.bus].decode(frame)
        if decoded is None:
            return
        board = self._heartbeat_boards.get(decoded.name)
        if board is not None:
            self.board_states[board] = BoardState(int(decoded.signals["state"]))
            self.heartbeat_seen[board] = delivery.end_ns
            return
        frame_cycle = delivery.end_ns // self.cycle_ns
        self.robot.update(decoded.name, decoded.signals, frame_cycle)

    def _cycle_start(self, t_ns: int) -> list[Frame]:
        out = [codec.encode("SYNC", {"cycle": self.cycle % 65536}, sender="host") for codec in self.codecs.values()]
        if t_ns % HEARTBEAT_PERIOD_NS == 0:
            self._heartbeat_counter = (self._heartbeat_counter + 1) % 256
            values = {"state": int(self.state), "counter": self._heartbeat_counter}
            out += [codec.encode("HEARTBEAT_HOST", values, sender="host") for codec in self.codecs.values()]
        out += self._network_management(t_ns)
        return out

    def _nmt(self, command: BoardCommand, mode: ControlMode = ControlMode.OFF) -> list[Frame]:
        values = {"command": int(command), "node": 0, "mode": int(mode)}
        return [codec.encode("NMT", values, sender="host") for codec in self.codecs.values()]

    def _set_modes(self) -> list[Frame]:
        """SET_MODE to every board at once, or per board when the controller runs kinds in different modes."""
        if len(set(self.board_modes.values())) == 1:
            return self._nmt(BoardCommand.SET_MODE, self.controller.mode)
        frames = []
        for name, mode in self.board_modes.items():
            board = self.matrix.boards[name]
            values = {"command": int(BoardCommand.SET_MODE), "node": board.node_id, "mode": int(mode)}
            frames.append(self.codecs[board.bus].encode("NMT", values, sender="host"))
        return frames

    def _network_management(self, t_ns: int) -> list[Frame]:
        boards = set(self.matrix.boards)
        if self.state is HostState.IDLE:
            if boards <= set(self.board_states) and all(
                s in (BoardState.READY, BoardState.ENABLED) for s in self.board_states.values()
            ):
                self.state = HostState.ENABLING
                self._enable_sent_ns = t_ns
                self._event(t_ns, "all boards READY: SET_MODE and ENABLE")
                if self._active_while_enabling:
                    self.controller.start(t_ns, self.robot)
                return self._set_modes() + self._nmt(BoardCommand.ENABLE)
            return []
        if self.state is HostState.ENABLING:
            if all(self.board_states.get(b) is BoardState.ENABLED for b in boards):
                self.state = HostState.WALKING if getattr(self.controller, "walks", False) else HostState.STANDING
                if not self._active_while_enabling:
                    self.controller.start(t_ns, self.robot)
                self._event(t_ns, "all boards ENABLED: controller started")
            elif t_ns - self._enable_sent_ns > self.timing.enable_timeout_ns:
                not_enabled = sorted(b for b in boards if self.board_states.get(b) is not BoardState.ENABLED)
                return self._safe_stop(t_ns, f"boards not ENABLED in time: {', '.join(not_enabled)}")
            return []
        if self.state in (HostState.WALKING, HostState.STANDING):
            lost = sorted(
                b for b in boards if t_ns - self.heartbeat_seen.get(b, t_ns) > self.timing.heartbeat_timeout_ns
            )
            if lost:
                return self._safe_stop(t_ns, f"heartbeat lost: {', '.join(lost)}")
            left = sorted(b for b in boards if self.board_states.get(b) is not BoardState.ENABLED)
            if left:  # a board's own watchdog, a fault or a reboot took it out of ENABLED: the gait cannot go on
                states = ", ".join(f"{b} {self.board_states[b].name}" for b in left)
                return self._safe_stop(t_ns, f"board left ENABLED: {states}")
            if self.controller.finished and self.state is HostState.WALKING:
                self.state = HostState.STANDING
                self._event(t_ns, "gait finished: standing")
        still_enabled = any(s is BoardState.ENABLED for s in self.board_states.values())
        if self.state is HostState.SAFE_STOP and t_ns % HEARTBEAT_PERIOD_NS == 0 and still_enabled:
            return self._nmt(BoardCommand.DISABLE)  # a DISABLE lost on a faulty bus: say it again
        return []

    def _safe_stop(self, t_ns: int, reason: str) -> list[Frame]:
        self.state = HostState.SAFE_STOP
        self._pending_setpoints.clear()
        self._event(t_ns, f"SAFE STOP: {reason}")
        return self._nmt(BoardCommand.DISABLE)

    def _compute(self, t_ns: int) -> list[Frame]:
        report = CycleReport(self.cycle, t_ns, self.state)
        self.reports.append(report)
        if self.state not in (HostState.ENABLING, HostState.WALKING, HostState.STANDING):
            return []
        report.stale = self.robot.stale(self._expected(self.cycle), self.cycle)
        out = self._check_stale(t_ns, report.stale)
        if self.state is HostState.SAFE_STOP:
            return out
        if bad := _non_finite_estimate(self.robot):
            return self._safe_stop(t_ns, f"non-finite estimate: {', '.join(bad)}")
        started = time.perf_counter_ns()
        active = self.state is not HostState.ENABLING or self._active_while_enabling
        setpoints = self.controller.setpoints(t_ns, self.robot) if active else None
        if setpoints is not None and (bad := _non_finite_setpoints(setpoints, self.robot.joint_names)):
            return self._safe_stop(t_ns, f"non-finite setpoint: {', '.join(bad)}")
        frames = self._setpoint_frames(setpoints)
        report.compute_ns = time.perf_counter_ns() - started
        report.reference = getattr(self.controller, "reference_record", lambda: None)()
        report.footsteps = getattr(self.controller, "footsteps_record", lambda: None)()
        if self.timing.modeled_compute_ns:
            self._pending_setpoints.append((t_ns + self.timing.modeled_compute_ns, frames))
            return out
        return out + frames

    def _expected(self, cycle: int) -> list[str]:
        names = []
        for joint in self.matrix.joints.values():
            if (cycle * self.cycle_ns - joint.offset_ns) % joint.period_ns == 0:
                names.append(joint.feedback)
        for board in self.matrix.boards.values():
            if board.kind == "ankle":
                foot = board.name[-1].upper()
                names += [f"FT_FORCES_{foot}", f"FT_TORQUES_{foot}"]
            elif board.kind == "imu":
                names += ["IMU_ANGLES", "IMU_RATES"]
        return names

    def _check_stale(self, t_ns: int, stale: list[str]) -> list[Frame]:
        for name in self._expected(self.cycle):
            self.missing_cycles[name] = self.missing_cycles.get(name, 0) + 1 if name in stale else 0
        worst = [n for n, c in self.missing_cycles.items() if c > self.timing.stale_cycles_limit]
        if worst and self.state is not HostState.ENABLING:
            return self._safe_stop(
                t_ns, f"no fresh {', '.join(sorted(worst))} for {self.timing.stale_cycles_limit} cycles"
            )
        return []

    def _setpoint_frames(self, setpoints: JointSetpoints | None) -> list[Frame]:
        """SETPOINT frames of the joints due this cycle; while enabling: hold the measured positions."""
        self._setpoint_counter = counter = (self._setpoint_counter + 1) % 16
        frames = []
        if setpoints is not None:  # as Python floats: the same values, cheaper for the encoders than numpy scalars
            position = np.asarray(setpoints.position, dtype=float).tolist()
            velocity = np.asarray(setpoints.velocity, dtype=float).tolist()
            torque = np.asarray(setpoints.torque, dtype=float).tolist()
        t_cycle = self.cycle * self.cycle_ns
        for i, encode, frame_id, extended, bus, offset_ns, period_ns, mode in self._setpoint_table:
            if (t_cycle - offset_ns) % period_ns:
                continue
            if setpoints is None:
                values = {"position": self.robot.q[i], "velocity": 0.0, "torque": 0.0, "mode": mode, "counter": counter}
            else:
                values = {"position": position[i], "velocity": velocity[i], "torque": torque[i], "mode": mode,
                          "counter": counter}  # fmt: skip
            frames.append(Frame(bus, frame_id, encode(values), 0, extended, sender="host"))
        return frames

    def _event(self, t_ns: int, text: str) -> None:
        self.events.append((t_ns, text))
