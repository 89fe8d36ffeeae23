"""A scripted host and a bench-top "plant" around one in-process :class:`Board`, for the board tests.

Timing is the lockstep bus's: a frame sent in tick k is received in tick k + 1. The host sends SYNC (cycle
counter) every 2 ms and, while ``setpoints`` is set, each joint's setpoint in its DBC period/offset. Each joint of
the board is a :class:`SimulatedJoint` whose encoder counts, reference bit and motor current are wired back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from canbus.codec import BusCodec, Decoded
from canbus.frame import Frame
from canbus.matrix import CommunicationMatrix
from canbus.protocol import BoardCommand, ControlMode
from firmware_emulator.board import Board, BoardConfig, BoardOutput
from firmware_emulator.drive_calibration import MOTOR_TORQUE_CONSTANT, rotor_inertia
from firmware_emulator.wiring import BoardSensors

from .simulated_joint import SimulatedJoint

MATRIX = CommunicationMatrix.load()
TICK_NS = 400_000
MS = 1_000_000


@dataclass
class Received:
    t_ns: int
    name: str
    signals: dict[str, float]


@dataclass
class BoardBench:
    board_name: str
    config: BoardConfig | None = None
    joints: list[SimulatedJoint] = field(default_factory=list)
    sync: bool = True
    setpoints: dict[str, tuple[float, float, float]] | None = None
    setpoint_mode: ControlMode = ControlMode.POSITION
    wrench: np.ndarray = field(default_factory=lambda: np.zeros(6))
    gyro: np.ndarray = field(default_factory=lambda: np.zeros(3))
    accel: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 9.81]))

    def __post_init__(self) -> None:
        self.board = Board(MATRIX, self.board_name, self.config)
        self.info = MATRIX.boards[self.board_name]
        self.codec = BusCodec(MATRIX.buses[self.info.bus])
        self.joint_infos = [MATRIX.joints[j] for j in self.info.joints]
        if not self.joints:
            self.joints = [
                SimulatedJoint(inertia=rotor_inertia(j.name) * j.gear**2 + 0.01, coulomb=0.5, viscous=0.5)
                for j in self.joint_infos
            ]
        self.k = 0
        self.cycle = 0
        self.inbox: list[Frame] = []
        self.outbox: list[Frame] = []
        self.received: list[Received] = []
        self.last: BoardOutput | None = None
        self.torque_log: list[np.ndarray] = []

    @property
    def t_ns(self) -> int:
        return self.k * TICK_NS

    def send(self, name: str, **values: float) -> None:
        self.outbox.append(self.codec.encode(name, values, self.t_ns, sender="host"))

    def send_raw(self, frame_id: int, data: bytes) -> None:
        self.outbox.append(Frame(self.info.bus, frame_id, data, self.t_ns, sender="host"))

    def nmt(self, command: BoardCommand, mode: ControlMode = ControlMode.OFF, node: int | None = None) -> None:
        self.send("NMT", command=int(command), node=self.info.node_id if node is None else node, mode=int(mode))

    def sensors(self) -> BoardSensors:
        counts = [
            j.encoder_count(2 * math.pi / (2000 * info.gear))
            for j, info in zip(self.joints, self.joint_infos, strict=True)
        ]
        torque = self.last.joint_torque if self.last is not None else np.zeros(len(self.joints))
        enable = self.last.amplifier_enable if self.last is not None else np.zeros(len(self.joints), bool)
        gears = np.array([info.gear for info in self.joint_infos], dtype=float)
        current = np.where(enable, torque, 0.0) / (MOTOR_TORQUE_CONSTANT * gears) if len(gears) else np.zeros(0)
        counts_arr = np.array(counts, dtype=np.int64)
        return BoardSensors(
            tick=self.k,
            t_ns=self.t_ns,
            encoder_counts=counts_arr,
            reference_mark=np.abs(counts_arr) < 1000,
            motor_current=current,
            foot_wrench=self.wrench.copy() if self.info.kind == "ankle" else None,
            gyro=self.gyro.copy() if self.info.kind == "imu" else None,
            accel=self.accel.copy() if self.info.kind == "imu" else None,
        )

    def _host_cycle(self) -> None:
        t = self.t_ns
        if not self.sync or t % MATRIX.host_cycle_ns:
            return
        self.send("SYNC", cycle=self.cycle)
        if self.setpoints is not None:
            for info in self.joint_infos:
                if (t - info.offset_ns) % info.period_ns == 0 and info.name in self.setpoints:
                    position, velocity, torque = self.setpoints[info.name]
                    self.send(
                        info.setpoint, position=position, velocity=velocity, torque=torque, mode=int(self.setpoint_mode)
                    )
        self.cycle = (self.cycle + 1) % 65536

    def tick(self) -> BoardOutput:
        self._host_cycle()
        delivered, self.inbox, self.outbox = self.inbox, self.outbox, []
        out = self.board.step(self.t_ns, self.sensors(), delivered)
        self.last = out
        for frame in out.frames:
            decoded: Decoded | None = self.codec.decode(frame)
            assert decoded is not None, f"board sent an undecodable frame 0x{frame.arbitration_id:03X}"
            self.received.append(Received(self.t_ns, decoded.name, decoded.signals))
        for joint, torque, enable in zip(self.joints, out.joint_torque, out.amplifier_enable, strict=True):
            joint.advance(float(torque) if enable else 0.0, TICK_NS * 1e-9)
        self.torque_log.append(np.where(out.amplifier_enable, out.joint_torque, 0.0))
        self.k += 1
        return out

    def run(self, seconds: float) -> None:
        for _ in range(round(seconds * 1e9 / TICK_NS)):
            self.tick()

    def frames(self, name: str, since_ns: int = 0) -> list[Received]:
        return [r for r in self.received if r.name == name and r.t_ns >= since_ns]

    def heartbeat(self) -> Received:
        return self.frames(f"HEARTBEAT_{self.board_name.upper()}")[-1]
