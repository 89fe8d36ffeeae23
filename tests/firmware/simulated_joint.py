"""A joint drive for the firmware tests: inertia, Coulomb + viscous friction, a constant load, a contact spring.

Inertia = reflected rotor inertia J_rotor·N² + link. The optional contact (stiffness C_F, damping) models a foot
pressed on the ground: the ground's torque on the joint is T = −C_F·q − D·q̇ (section III-E, eq. 15-16). It is
integrated (semi-implicit Euler) at a step finer than the board period with the board's torque held over the
period (zero-order hold), like the plant does. Coulomb friction is smoothed by tanh(q̇/v_s), as a simulator's is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class SimulatedJoint:
    inertia: float  # kg·m²
    coulomb: float = 0.0  # N·m
    viscous: float = 0.0  # N·m·s/rad
    load: float = 0.0  # N·m, constant external torque (gravity, a lever)
    stiffness: float = 0.0  # N·m/rad, contact C_F
    contact_damping: float = 0.0  # N·m·s/rad
    smoothing_velocity: float = 0.005  # rad/s
    substeps: int = 10
    position: float = 0.0
    velocity: float = 0.0

    def friction(self, velocity: float) -> float:
        return self.coulomb * math.tanh(velocity / self.smoothing_velocity) + self.viscous * velocity

    def contact_torque(self) -> float:
        """Ground's torque on the joint, N·m."""
        return -self.stiffness * self.position - self.contact_damping * self.velocity

    def advance(self, torque: float, period: float) -> None:
        """Integrate over ``period`` s with the joint torque held."""
        h = period / self.substeps
        for _ in range(self.substeps):
            acceleration = (torque + self.load + self.contact_torque() - self.friction(self.velocity)) / self.inertia
            self.velocity += h * acceleration
            self.position += h * self.velocity

    def encoder_count(self, radians_per_count: float) -> int:
        """Quantized motor-shaft encoder count."""
        return math.floor(self.position / radians_per_count)
