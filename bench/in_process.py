"""The whole robot in one process: plant, boards and host stepped in lockstep through the same bus timing models.

The nodes are the very classes the processes run (:class:`~firmware_emulator.board.Board`,
:class:`~host_controller.host.Host`), the CAN timing is the same :class:`~canbus.bus_timing.BusTimingModel`, and
a frame sent in tick k is queued at t_k and delivered at the end of its transmission, exactly as
:mod:`canbus.lockstep_bus` does between processes — only the transport is left out. So a run here produces the
same frames at the same virtual times as ``johnnie-bench run`` in lockstep (a test compares them), at a fraction
of the cost: for controller tuning, fast tests and process replay.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from bench.plant.crane import StartCrane
from bench.plant.plant import Plant, PlantConfig
from canbus.bus_timing import BusTimingModel, Delivery
from canbus.matrix import CommunicationMatrix
from firmware_emulator.board import Board, BoardConfig
from firmware_emulator.wiring import BoardCommands
from host_controller.host import Host


@dataclass
class InProcessRun:
    """Frames delivered on each bus (in order) and the plant at the end."""

    deliveries: list[Delivery] = field(default_factory=list)
    ticks: int = 0


class InProcessBench:
    """Plant + every board + host, one tick at a time."""

    def __init__(
        self,
        host: Host,
        plant_config: PlantConfig | None = None,
        matrix: CommunicationMatrix | None = None,
        board_config: BoardConfig | None = None,
        knee: float = 0.4,
    ) -> None:
        """The plant starts as the plant process starts it: standing with ``knee`` bent, on the start crane."""
        self.matrix = matrix or host.matrix
        self.host = host
        self.plant = Plant(plant_config or PlantConfig())
        self.crane = StartCrane(self.plant.reset_standing(knee))
        self.boards = {name: Board(self.matrix, name, board_config, self.plant.t_ns) for name in self.matrix.boards}
        self.models = {name: BusTimingModel(bus.bitrate) for name, bus in self.matrix.buses.items()}
        self.observers: list[Callable[[InProcessBench, list[Delivery]], None]] = []

    def tick(self) -> list[Delivery]:
        """One 400 µs tick; returns the frames delivered in it."""
        plant = self.plant
        t_ns = plant.t_ns
        readings = plant.sample_sensors()
        delivered: dict[str, list[Delivery]] = {bus: model.advance(t_ns) for bus, model in self.models.items()}
        everything = sorted(
            (d for ds in delivered.values() for d in ds), key=lambda d: (d.end_ns, self.matrix.buses[d.frame.bus].index)
        )
        sent = list(self.host.tick(t_ns, everything))
        commands = {}
        for name, board in self.boards.items():
            frames = [d.frame for d in delivered[board.info.bus]]
            out = board.step(t_ns, readings.for_board(name), frames)
            sent += out.frames
            if board.joints:
                commands[name] = BoardCommands(out.joint_torque, out.amplifier_enable, t_ns)
        for frame in sent:
            self.models[frame.bus].enqueue(frame, t_ns)
        self.crane.apply(plant, commands)
        for observer in self.observers:
            observer(self, everything)
        plant.advance_tick()
        return everything

    def run(self, seconds: float) -> InProcessRun:
        result = InProcessRun()
        for _ in range(round(seconds * 1e9 / 400_000)):
            result.deliveries += self.tick()
            result.ticks += 1
        return result
