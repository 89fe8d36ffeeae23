"""The board firmware's calibration of its drives: motor constants, rotor inertias, winding temperature estimate.

A C167CS board knows its drives only through constants flashed with the firmware. They are the datasheet values
of the drives the robot is built with (the same ones the plant models in bench/plant/drive.py, which the
firmware must not import): maxon RE 40, 150 W, 48 V winding (order no. 148877) on every joint, Harmonic Drive
HFUC gears of size 25 (hip roll, hip pitch, knee), 20 (hip yaw, ankles), 17 (pelvis yaw), 14 (shoulders).

The torque estimate of a joint's feedback is τ = k_t·i·N from the amplifier's current reading. The winding
temperature (STATUS ``temperature``, and the eq. 3 derating λ_max(q̇, T)) is estimated from the measured currents
with the motor's two-node thermal network (winding → housing → ambient), because the boards have no temperature
sensor on the windings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MOTOR_TORQUE_CONSTANT = 0.0603
"""RE 40 (148877) torque constant k_t, N·m/A."""

MOTOR_ROTOR_INERTIA = 134e-7
"""RE 40 rotor inertia, kg·m²."""

WAVE_GENERATOR_INERTIA = {14: 0.033e-4, 17: 0.079e-4, 20: 0.193e-4, 25: 0.413e-4}
"""HFUC wave generator inertia by gear size, kg·m²."""

_GEAR_SIZE = {"hip_yaw": 20, "hip_roll": 25, "hip_pitch": 25, "knee": 25, "ankle_pitch": 20, "ankle_roll": 20}


def gear_size(joint: str) -> int:
    """Harmonic Drive size of ``joint`` (docs/conventions.md names)."""
    if joint.startswith("pelvis"):
        return 17
    if joint.startswith("shoulder"):
        return 14
    return _GEAR_SIZE[joint.rsplit("_", 1)[0]]


def rotor_inertia(joint: str) -> float:
    """Motor-side inertia of ``joint``'s drive (rotor + wave generator), kg·m²."""
    return MOTOR_ROTOR_INERTIA + WAVE_GENERATOR_INERTIA[gear_size(joint)]


@dataclass(frozen=True)
class ThermalCalibration:
    """RE 40 thermal data: resistances K/W, time constants s, temperatures °C; derating above ``derating_start``."""

    terminal_resistance: float = 1.16  # Ω at 25 °C
    resistance_tempco: float = 0.0039  # 1/K
    winding_housing: float = 1.93
    housing_ambient: float = 4.65
    winding_time_constant: float = 41.6
    motor_time_constant: float = 1120.0
    ambient: float = 25.0
    derating_start: float = 125.0
    max_winding: float = 155.0


class WindingTemperature:
    """Winding and housing temperatures (°C) of a board's motors from their measured currents (I²R heating)."""

    def __init__(self, motors: int, calibration: ThermalCalibration | None = None) -> None:
        self.calibration = c = calibration or ThermalCalibration()
        self.winding = np.full(motors, c.ambient)
        self.housing = np.full(motors, c.ambient)
        self._c_winding = c.winding_time_constant / c.winding_housing
        self._c_housing = c.motor_time_constant / c.housing_ambient

    def update(self, current: np.ndarray, dt: float) -> None:
        """Advance by ``dt`` s with the motor currents ``current`` (A) held (explicit Euler: dt ≪ 41.6 s)."""
        c = self.calibration
        resistance = c.terminal_resistance * (1.0 + c.resistance_tempco * (self.winding - 25.0))
        to_housing = (self.winding - self.housing) / c.winding_housing
        to_ambient = (self.housing - c.ambient) / c.housing_ambient
        self.winding = self.winding + dt * (np.square(current) * resistance - to_housing) / self._c_winding
        self.housing = self.housing + dt * (to_housing - to_ambient) / self._c_housing

    def derating(self) -> np.ndarray:
        """Torque-limit factor per motor (eq. 3): 1 up to ``derating_start``, falling to 0 at ``max_winding``."""
        c = self.calibration
        return np.clip((c.max_winding - self.winding) / (c.max_winding - c.derating_start), 0.0, 1.0)

    @property
    def hottest(self) -> float:
        """Hottest winding, °C (ambient for a board without motors)."""
        return float(self.winding.max()) if self.winding.size else self.calibration.ambient
