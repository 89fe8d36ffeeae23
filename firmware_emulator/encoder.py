"""Evaluation of a joint's motor-shaft encoder: counts → joint angle and velocity (section II-A).

The HP 5550 gives 2000 counts per motor revolution, so one count is 2π/(2000·N) rad at the joint. The C167CS
counts it in a 16-bit GPT1 timer (T2–T4) that wraps; the evaluator unwraps the counter into an unbounded count
(valid while fewer than 2¹⁵ counts pass between two samples: 160 counts at 12000 rpm in 0.4 ms).

Reference: the angle is ``count·2π/(2000·N) + offset`` with offset 0 at power-up (the count is taken as absolute
until referenced). When the light barrier's reference mark is passed, the board latches the counter value at
the mark (as the C167 capture unit does) and the offset is set so that this count maps to the mark's known joint
angle; the joint is then ``referenced``.

Velocity: count difference per sample, low-passed by a first-order filter (exact discretization
α = 1 − e^(−2π f_c T)). One count per sample is 2π/(2000·N·T) = 0.079 rad/s at N = 100 and T = 0.4 ms; the filter
averages this quantization at the cost of a lag of 1/(2π f_c).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class EncoderConfig:
    """Encoder evaluation parameters.

    ``radians_per_count``: 2π/(2000·N) (:attr:`JointConfig.radians_per_count`); ``reference_angle``: joint angle
    of the reference mark, rad; ``counter_bits``: width of the hardware counter (None: counts are not wrapped).
    """

    radians_per_count: float
    sample_period: float = 400e-6
    velocity_cutoff_hz: float = 200.0
    reference_angle: float = 0.0
    counter_bits: int | None = 16


class EncoderEvaluator:
    """Joint angle (rad) and velocity (rad/s) from encoder counter readings, one per :meth:`update`."""

    def __init__(self, config: EncoderConfig) -> None:
        self.config = config
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * config.velocity_cutoff_hz * config.sample_period)
        self._velocity_gain = config.radians_per_count / config.sample_period
        self._modulus = None if config.counter_bits is None else 1 << config.counter_bits
        self._raw: int | None = None
        self.count = 0  # unwrapped count
        self.offset = 0.0  # rad
        self.referenced = False
        self.position = 0.0
        self.velocity = 0.0

    def _unwrap(self, raw: int) -> int:
        """Unwrapped count for a raw counter reading."""
        if self._modulus is None:
            return raw
        if self._raw is None:
            half = self._modulus >> 1
            raw %= self._modulus
            return raw - self._modulus if raw >= half else raw
        delta = (raw - self._raw) % self._modulus
        if delta >= self._modulus >> 1:
            delta -= self._modulus
        return self.count + delta

    def update(self, raw_count: int, reference_count: int | None = None) -> tuple[float, float]:
        """Advance one sample with the counter reading and, if the mark was passed, the latched count there.

        Returns (position rad, velocity rad/s).
        """
        count = self._unwrap(raw_count)
        first = self._raw is None
        delta = 0 if first else count - self.count
        self._raw, self.count = raw_count, count
        if reference_count is not None:
            latched = count + self._wrapped_delta(raw_count, reference_count)
            self.offset = self.config.reference_angle - latched * self.config.radians_per_count
            self.referenced = True
        self.position = count * self.config.radians_per_count + self.offset
        self.velocity += self._alpha * (delta * self._velocity_gain - self.velocity)
        return self.position, self.velocity

    def _wrapped_delta(self, raw_now: int, raw_then: int) -> int:
        """Signed count difference raw_then − raw_now respecting the counter wrap."""
        delta = raw_then - raw_now
        if self._modulus is None:
            return delta
        delta %= self._modulus
        return delta - self._modulus if delta >= self._modulus >> 1 else delta
