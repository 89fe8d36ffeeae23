"""The robot's heading in the world, for a footstep plan that holds it (``gait.heading_hold``).

A stance foot that turns on the ground (the swing leg's yaw moment against the sole's torsional friction) turns
the whole robot, and the host cannot see it in its encoders: the plan's feet keep their planned yaw in the host's
frame, and the walk goes off in a curve. The only sensor that sees the turn is the orientation sensor's yaw
gyro, integrated by its filter (section II-C) with the gyro's bias (CRS04: of order 0.5 °/s, 10° over a 20 s
walk), and without an absolute reference (no magnetometer).

So the bias is taken from the standing phase before the gait (the robot does not turn while it is blended into
its standing pose): the slope of the measured yaw over that time, a least-squares line through every host cycle's
sample. What is left of the measured yaw, less the torso's yaw in the host's reference, is the slip
ψ_s = (ψ_m − b̂·t) − ψ_ref: how far the robot has turned in the world against its plan (low-passed over
``SLIP_TIME_CONSTANT_S``, about a step, to average out the torso's tracking errors). The bias estimate's own
error is the gyro's angle random walk (CRS04: 0.05 °/s/√Hz) over the standing time: 0.06–0.07 °/s measured over
0.9 s of standing (README, "The heading hold"), less over the 1.9 s the walk controller takes.
"""

from __future__ import annotations

import math

SLIP_TIME_CONSTANT_S = 0.5


def wrapped(angle: float) -> float:
    """angle [rad] in (−π, π]."""
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


class HeadingEstimate:
    """The gyro bias from the standing phase and the slip of the robot's heading against its reference [rad]."""

    def __init__(self, cycle_s: float) -> None:
        self.cycle_s = cycle_s
        self._sums = [0.0, 0.0, 0.0, 0.0, 0.0]  # n, Σt, Σψ, Σt², Σt·ψ
        self._last: float | None = None
        self._unwrapped = 0.0
        self.bias: float | None = None  # rad/s, once `start_walking` fixed it
        self.slip = 0.0

    def _unwrap(self, yaw: float) -> float:
        """The measured yaw continued over ±π turns [rad]."""
        if self._last is not None:
            self._unwrapped += wrapped(yaw - self._last)
        else:
            self._unwrapped = yaw
        self._last = yaw
        return self._unwrapped

    def stand(self, t: float, yaw: float) -> None:
        """A sample of the measured yaw [rad] at t [s] while the robot stands still."""
        y = self._unwrap(yaw)
        s = self._sums
        s[0] += 1.0
        s[1] += t
        s[2] += y
        s[3] += t * t
        s[4] += t * y

    def start_walking(self) -> None:
        """The bias: the least-squares slope of the standing samples (0 with fewer than two)."""
        n, st, sy, stt, sty = self._sums
        det = n * stt - st * st
        self.bias = (n * sty - st * sy) / det if n >= 2 and det > 0.0 else 0.0

    def walk(self, t: float, yaw: float, reference_yaw: float) -> float:
        """The slip [rad] after a sample of the measured yaw at t [s] against the torso's reference yaw [rad]."""
        if self.bias is None:
            self.start_walking()
        error = wrapped(self._unwrap(yaw) - self.bias * t - reference_yaw)
        self.slip += (error - self.slip) * min(1.0, self.cycle_s / SLIP_TIME_CONSTANT_S)
        return self.slip
