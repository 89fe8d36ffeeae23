"""Low-pass filter of the foot force/torque signals: 250 Hz crossover (section III-E).

A 2nd-order Butterworth low-pass designed once by ``scipy.signal.butter`` for the ankle board's sampling rate
(2.5 kHz = 1/0.4 ms, section III-C); ``butter(..., fs=...)`` pre-warps the bilinear transform so the digital filter
is −3 dB exactly at the crossover frequency. It then runs one sample at a time with a hand-written biquad
(transposed direct form II) on plain floats: ``scipy.signal.sosfilt`` on a single sample costs tens of µs of call
and array overhead, which is too slow for 6 channels × 2 feet at 2.5 kHz in Python.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from scipy import signal

FT_CHANNELS = 6
"""F_x, F_y, F_z, T_x, T_y, T_z of one foot sensor."""


@dataclass(frozen=True)
class CrossoverFilterConfig:
    """Crossover (−3 dB) frequency and sampling rate in Hz, number of channels filtered alike."""

    cutoff_hz: float = 250.0
    sample_rate_hz: float = 2500.0
    channels: int = FT_CHANNELS


class CrossoverFilter:
    """2nd-order Butterworth low-pass over several channels, one sample per :meth:`update`."""

    def __init__(self, config: CrossoverFilterConfig | None = None) -> None:
        self.config = config or CrossoverFilterConfig()
        sos = signal.butter(2, self.config.cutoff_hz, btype="low", fs=self.config.sample_rate_hz, output="sos")
        b0, b1, b2, a0, a1, a2 = (float(c) for c in sos[0])
        self.b0, self.b1, self.b2 = b0 / a0, b1 / a0, b2 / a0
        self.a1, self.a2 = a1 / a0, a2 / a0
        self.sos = sos
        self._s1 = [0.0] * self.config.channels
        self._s2 = [0.0] * self.config.channels
        self._started = False
        self.output = [0.0] * self.config.channels

    def reset(self, value: Sequence[float]) -> None:
        """Set the filter to steady state at ``value`` (no start-up transient, e.g. standing F_z ≈ m·g/2)."""
        for i, x in enumerate(value):
            # steady state of the transposed direct form II with input = output = x
            self._s2[i] = (self.b2 - self.a2) * x
            self._s1[i] = (self.b1 - self.a1) * x + self._s2[i]
        self.output = list(value)
        self._started = True

    def update(self, sample: Sequence[float]) -> list[float]:
        """Filter one sample per channel; returns the filtered channels (also kept in :attr:`output`)."""
        if not self._started:
            self.reset(sample)
            return self.output
        b0, b1, b2, a1, a2 = self.b0, self.b1, self.b2, self.a1, self.a2
        s1, s2 = self._s1, self._s2
        out = [0.0] * len(s1)
        for i, x in enumerate(sample):
            y = b0 * x + s1[i]
            s1[i] = b1 * x - a1 * y + s2[i]
            s2[i] = b2 * x - a2 * y
            out[i] = y
        self.output = out
        return out
