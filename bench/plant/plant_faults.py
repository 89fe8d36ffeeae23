"""Plant faults: pushes on a body and a change of ground friction for a while, applied to a :class:`Plant`.

* ``push``: the force of the scenario's ``[[push]]`` entries (:meth:`Plant.push`, world frame, on the body's
  centre of mass) as a fault: impulse = force × duration [N·s];
* ``ground_friction``: the floor's (and the terrain boxes') sliding friction coefficient μ_t (eq. 5) is
  ``value`` for the window, the torsional one μ_d scaled alike; the ground's friction then decides every foot
  contact (MuJoCo ``geom_priority``: a geom of higher priority imposes its friction on the contact).

:meth:`PlantFaults.apply` is called once per tick, before the plant steps; starts and ends are reported as
:class:`canbus.bus_faults.FaultEvent` for the log's ``/faults`` channel.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from canbus.bus_faults import FaultEvent, FaultWindows

if TYPE_CHECKING:
    from bench.plant.plant import Plant


@dataclass(frozen=True)
class PlantFault:
    kind: str  # "push" | "ground_friction"
    start_ns: int
    end_ns: int
    index: int = 0
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)  # push [N, world]
    body: str = "torso"
    value: float = 0.8  # ground_friction: μ_t

    def active(self, t_ns: int) -> bool:
        return self.start_ns <= t_ns < self.end_ns


def plant_faults_to_json(faults: list[PlantFault]) -> str:
    return json.dumps([asdict(f) for f in faults])


def plant_faults_from_json(text: str) -> list[PlantFault]:
    return [PlantFault(**{**d, "force": tuple(d["force"])}) for d in json.loads(text)]


class PlantFaults(FaultWindows):
    """The plant's faults; pushes are handed to the plant at once, friction is switched at the window's edges."""

    def __init__(self, plant: Plant, faults: list[PlantFault]) -> None:
        super().__init__(faults)
        self.plant = plant
        model = plant.model
        names = [model.geom(g).name for g in range(model.ngeom)]
        self._ground = [g for g, name in enumerate(names) if name == "floor" or name.startswith("terrain_")]
        self._friction = model.geom_friction[self._ground].copy()
        self._priority = model.geom_priority[self._ground].copy()
        for fault in self.faults:
            if fault.kind == "push":
                plant.push(fault.body, fault.force, fault.end_ns - fault.start_ns, start_ns=fault.start_ns)

    def apply(self, plant: Plant) -> None:
        t_ns = plant.t_ns
        for fault in self.faults:
            phase = self._mark(fault, t_ns, fault.active(t_ns))
            if fault.kind == "ground_friction" and phase == "start":
                self._set_friction(fault.value)
            elif fault.kind == "ground_friction" and phase == "end":
                self._restore_friction()

    def _set_friction(self, mu: float) -> None:
        model = self.plant.model
        scale = mu / np.maximum(self._friction[:, 0], 1e-9)
        friction = self._friction.copy()
        friction[:, 0] = mu
        friction[:, 1] *= scale
        model.geom_friction[self._ground] = friction
        model.geom_priority[self._ground] = np.max(model.geom_priority) + 1

    def _restore_friction(self) -> None:
        model = self.plant.model
        model.geom_friction[self._ground] = self._friction
        model.geom_priority[self._ground] = self._priority

    def _event(self, fault: PlantFault, t_ns: int, phase: str) -> FaultEvent:
        counts = {}
        if fault.kind == "push":
            impulse = float(np.linalg.norm(fault.force)) * (fault.end_ns - fault.start_ns) * 1e-9
            counts["impulse_mNs"] = round(1e3 * impulse)
        target = fault.body if fault.kind == "push" else "ground"
        return FaultEvent(t_ns, fault.index, fault.kind, target, phase, counts)
