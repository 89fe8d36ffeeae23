"""Complementary filter of the orientation sensor (section II-C, Fig. 3).

Per tilt axis the gyro's Euler-angle rate is integrated and high-passed, G_Gyro(s) = τs/(τs+1)·1/s, and the angle
computed from the accelerometer is low-passed, G_Acc(s) = 1/(τs+1), with the same time constant τ. For a true
angle θ (rate θ̇ = sθ, accelerometer angle θ) the sum is τs/(τs+1)·θ + 1/(τs+1)·θ = θ: the filter is the identity
for the true angle, and each sensor is used where it is good (gyro at high, accelerometer at low frequency).

Consequences, all proportional to τ (the choice the paper discusses):

- a constant gyro bias b gives a bounded angle error: b·τs/(τs+1)·1/s → b·τ at steady state (not b·t);
- a linear acceleration a (horizontal, in m/s²) tilts the accelerometer angle by atan(a/g) and reaches the
  estimate only through 1/(τs+1): a step of duration d moves it by at most atan(a/g)·(1 − e^(−d/τ)), a sinusoid
  at ω is attenuated by 1/√(1 + ω²τ²).

Angles are Z-Y-X Euler angles (yaw ψ, pitch θ, roll φ) of the torso in the world frame (docs/conventions.md).
From the specific force f in the torso frame (at rest upright f = (0, 0, +9.81)): φ = atan2(f_y, f_z),
θ = atan2(−f_x, √(f_y² + f_z²)). The body rates ω are turned into Euler-angle rates with the current estimate
(φ̇ = p + (q sinφ + r cosφ) tanθ, θ̇ = q cosφ − r sinφ, ψ̇ = (q sinφ + r cosφ)/cosθ), which for small tilt is the
per-axis scheme of Fig. 3.

Yaw has no accelerometer reference (gravity carries no heading): it is the gyro's Euler rate integrated only,
so a gyro bias b_z makes it drift as b_z·t without bound. It is published for short-term use (turning) and is
re-zeroed with :meth:`ComplementaryFilter.reset_yaw`.

Discretization: bilinear (Tustin). The integrator and both first-order filters share the substitution
s = (2/T)(z−1)/(z+1), so the discrete high- and low-pass still add up to exactly one; the two paths are merged
into the single state x = (τ·θ̇_gyro + θ_acc)/(τs+1) per axis. Tustin keeps the filter stable for any τ > 0 and
its frequency warping is below 10⁻⁴ at 10 Hz for T = 0.4 ms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

DEFAULT_TIME_CONSTANT = 1.0
"""τ, s. Gyro bias of the CRS04 (order 0.5 °/s) ⇒ ≤ 0.5° steady error; torso accelerations during walking
(≈ 1.5 m/s² at the ≈ 1 Hz step frequency) ⇒ ≈ 1.4° error. Shorter τ trades the second for the first."""


GRAVITY_WINDOW = (0.8 * 9.80665, 1.2 * 9.80665)  # m/s²: a specific force that can be used to align at power-up


@dataclass(frozen=True)
class ComplementaryFilterConfig:
    """τ of both filter paths (s, equal as Fig. 3 requires) and the sampling period (s)."""

    time_constant: float = DEFAULT_TIME_CONSTANT
    sample_period: float = 400e-6


def accelerometer_tilt(fx: float, fy: float, fz: float) -> tuple[float, float]:
    """Roll and pitch (rad) of the torso from the specific force in the torso frame (m/s²)."""
    return math.atan2(fy, fz), math.atan2(-fx, math.sqrt(fy * fy + fz * fz))


class ComplementaryFilter:
    """Orientation estimate from three gyros and three accelerometers, one sample per :meth:`update`."""

    def __init__(self, config: ComplementaryFilterConfig | None = None) -> None:
        self.config = config or ComplementaryFilterConfig()
        tau, period = self.config.time_constant, self.config.sample_period
        if tau <= 0.0 or period <= 0.0:
            raise ValueError("time constant and sample period must be positive")
        self._tau = tau
        self._a = (2.0 * tau - period) / (2.0 * tau + period)
        self._b = period / (2.0 * tau + period)
        self._half_period = 0.5 * period
        self._started = False
        self.roll = 0.0
        self.pitch = 0.0
        self.yaw = 0.0
        self._u_roll = 0.0
        self._u_pitch = 0.0
        self._yaw_rate = 0.0

    def update(self, gyro: tuple[float, float, float], accel: tuple[float, float, float]) -> tuple[float, float, float]:
        """Advance one sample: body rates (rad/s) and specific force (m/s²), both in the torso frame.

        Returns (roll, pitch, yaw) in rad. The first sample whose specific force is a plausible gravity vector
        (0.8…1.2 g) initializes roll and pitch from the accelerometer and yaw to zero, as the sensor's firmware
        does at power-up; before that the outputs stay zero (a sample in free fall — |f| ≈ 0, e.g. the instant the
        robot is set down — would give an arbitrary tilt that the filter then takes seconds to forget).
        """
        p, q, r = gyro
        acc_roll, acc_pitch = accelerometer_tilt(*accel)
        sin_roll, cos_roll = math.sin(self.roll), math.cos(self.roll)
        cos_pitch = math.cos(self.pitch)
        if abs(cos_pitch) < 1e-6:
            cos_pitch = math.copysign(1e-6, cos_pitch)
        turn = q * sin_roll + r * cos_roll
        roll_rate = p + turn * math.sin(self.pitch) / cos_pitch
        pitch_rate = q * cos_roll - r * sin_roll
        yaw_rate = turn / cos_pitch
        u_roll = self._tau * roll_rate + acc_roll
        u_pitch = self._tau * pitch_rate + acc_pitch
        if not self._started:
            if not GRAVITY_WINDOW[0] <= math.sqrt(sum(a * a for a in accel)) <= GRAVITY_WINDOW[1]:
                return self.roll, self.pitch, self.yaw
            self._started = True
            self.roll, self.pitch = acc_roll, acc_pitch
            self._u_roll, self._u_pitch, self._yaw_rate = u_roll, u_pitch, yaw_rate
            return self.roll, self.pitch, self.yaw
        self.roll = self._a * self.roll + self._b * (u_roll + self._u_roll)
        self.pitch = self._a * self.pitch + self._b * (u_pitch + self._u_pitch)
        yaw = self.yaw + self._half_period * (yaw_rate + self._yaw_rate)
        if yaw > math.pi:
            yaw -= 2.0 * math.pi
        elif yaw <= -math.pi:
            yaw += 2.0 * math.pi
        self.yaw = yaw
        self._u_roll, self._u_pitch, self._yaw_rate = u_roll, u_pitch, yaw_rate
        return self.roll, self.pitch, self.yaw

    def reset_yaw(self, yaw: float = 0.0) -> None:
        """Set the free-running yaw angle (rad), e.g. when the host re-zeroes the heading."""
        self.yaw = yaw
