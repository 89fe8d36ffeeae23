"""The crane the robot hangs on at the start of a run, as the real robot does before its amplifiers are on.

Until every joint's amplifier has been switched on once, the plant holds the start pose with a joint PD (so the
robot does not sag while the boards boot and the host enables them); from then on the crane is gone for good
and the boards alone carry the robot — a later safe state or a dead board lets it fall, as it would.
"""

from __future__ import annotations

from collections.abc import Mapping

from bench.plant.plant import PDHold, Plant
from firmware_emulator.wiring import BoardCommands


class StartCrane:
    def __init__(self, hold: PDHold) -> None:
        self.hold = hold
        self.released_ns: int | None = None

    def apply(self, plant: Plant, commands: Mapping[str, BoardCommands]) -> None:
        """Apply the boards' commands, or the crane's hold while the robot is still on it."""
        plant.apply_board_commands(commands)
        if self.released_ns is not None:
            return
        if plant.amplifiers_enabled.all():
            self.released_ns = plant.t_ns
            return
        plant.set_commands(self.hold.torque(plant.joint_positions(), plant.joint_velocities()), enable=True)
