"""The CPU time of this whole machine by kind, from ``/proc/stat``: busy, idle, and *steal*, the time its virtual
CPUs were ready to run while the hypervisor ran something else.

On a shared virtual machine the hypervisor takes a virtual CPU away for milliseconds at a time. A process that
must act on the wall clock (bus replay, the realtime clock) is then late by that much, whatever its scheduling
priority. So the commands judged on the wall clock report the steal share beside their figures: on this
project's 2-core machines, bus replay's send-time p99 rose with it, from 0.35 ms at 0.5 % steal to 2.6 ms at
7.3 % (README "Speed").
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

_CLK_TCK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
STAT = "/proc/stat"


@dataclass(frozen=True)
class CpuTimes:
    """CPU seconds of all of this machine's CPUs since boot: ``busy`` (user, nice, system, irq, softirq),
    ``idle`` (idle, iowait) and ``steal`` (taken by the hypervisor)."""

    busy: float
    idle: float
    steal: float

    @classmethod
    def now(cls, path: str | None = None) -> CpuTimes | None:
        """The current totals (of ``path``, default ``/proc/stat``); None where the kernel does not report them
        (not Linux)."""
        try:
            with open(path or STAT) as f:
                fields = f.readline().split()
        except OSError:
            return None
        if not fields or fields[0] != "cpu":
            return None
        values = [int(v) for v in fields[1:9]]
        user, nice, system, idle, iowait, irq, softirq, steal = values + [0] * (8 - len(values))
        tick = 1.0 / _CLK_TCK
        return cls((user + nice + system + irq + softirq) * tick, (idle + iowait) * tick, steal * tick)

    def since(self, earlier: CpuTimes) -> CpuTimes:
        """The CPU time spent between ``earlier`` and this sample."""
        return CpuTimes(self.busy - earlier.busy, self.idle - earlier.idle, self.steal - earlier.steal)

    @property
    def steal_share(self) -> float:
        """Steal over all CPU time [-] (of an interval from :meth:`since`); NaN for an empty interval."""
        total = self.busy + self.idle + self.steal
        return self.steal / total if total > 0 else float("nan")


def steal_share_since(earlier: CpuTimes | None) -> float | None:
    """The machine's steal share from ``earlier`` to now; None where not measured (no ``/proc/stat``, or not one
    clock tick of the kernel's in between)."""
    if earlier is None or (later := CpuTimes.now()) is None:
        return None
    share = later.since(earlier).steal_share
    return None if math.isnan(share) else share
