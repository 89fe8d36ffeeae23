"""Host faults: cycles that overrun their deadline, by a computation delay injected for a while.

``HostOverrun``: from ``start_ns`` to ``end_ns`` every cycle's setpoints leave ``delay_ns`` later than they would
(on top of the scenario's ``modeled_compute_ns``), as if the dynamics took that much longer. A delay beyond the
next cycle's computation loses the cycle's setpoints (the next computation replaces them), as on a host that
skips an overrun cycle. Applied by changing :attr:`Host.timing` at the window's edges; the start and end are
reported as :class:`canbus.bus_faults.FaultEvent` for the log's ``/faults`` channel.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace
from typing import TYPE_CHECKING

from canbus.bus_faults import FaultEvent, FaultWindows

if TYPE_CHECKING:
    from host_controller.host import Host


@dataclass(frozen=True)
class HostOverrun:
    start_ns: int
    end_ns: int
    delay_ns: int
    index: int = 0

    def active(self, t_ns: int) -> bool:
        return self.start_ns <= t_ns < self.end_ns


def host_faults_to_json(faults: list[HostOverrun]) -> str:
    return json.dumps([asdict(f) for f in faults])


def host_faults_from_json(text: str) -> list[HostOverrun]:
    return [HostOverrun(**d) for d in json.loads(text)]


class HostFaults(FaultWindows):
    """Call :meth:`before_tick` before every ``host.tick``."""

    def __init__(self, host: Host, faults: list[HostOverrun]) -> None:
        super().__init__(faults)
        self.host = host
        self.base = host.timing

    def before_tick(self, t_ns: int) -> None:
        if not self.faults:
            return
        delay = 0
        computing = t_ns % self.host.cycle_ns == self.base.compute_offset_ns
        for fault in self.faults:
            active = fault.active(t_ns)
            self._mark(fault, t_ns, active)
            if active:
                delay += fault.delay_ns
                if computing:
                    self._count(fault, "cycles")
        modeled = self.base.modeled_compute_ns + delay
        if modeled != self.host.timing.modeled_compute_ns:
            self.host.timing = replace(self.base, modeled_compute_ns=modeled)

    def _event(self, fault: HostOverrun, t_ns: int, phase: str) -> FaultEvent:
        return FaultEvent(t_ns, fault.index, "host_overrun", "host", phase, dict(self.counts[fault.index]))
