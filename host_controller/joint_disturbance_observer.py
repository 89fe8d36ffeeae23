"""Joint disturbance observer of computed torque (section III-D): "the actual torques of the joints do
significantly depend on the time-variant friction of the gears. Therefore, disturbance observers are used".

Own design (the paper gives no equations): per joint i, with the model's joint inertia M_ii,

    d̂_i ← Q(s) [ M_ii (q̈_i,measured − q̈_i,model) + d̂_i ],    the torque the model did not account for,

where q̈_model is the acceleration eq. 8 predicted for the torques that acted over the last cycle (computed
``lag_cycles`` cycles ago: one, plus the host's computation latency) and q̈_measured the change of the encoder
velocity over the cycle; Q is a first-order low-pass (``cutoff_hz``). The estimate is bounded to the level
of gear friction (``limit_share`` of the joint's tau_max, as the boards' friction observers are,
firmware_emulator.board.BoardConfig): beyond it the difference is the model's error in the coupling of the
joints through the ground, which the task-space law corrects, not the observer. The host subtracts d̂ from the
next torques.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from dbc import joint_drives
from host_controller.robot_model import RobotModel


class JointDisturbanceObserver:
    def __init__(
        self, robot: RobotModel, cycle_s: float, cutoff_hz: float = 2.0, limit_share: float = 0.05, lag_cycles: int = 1
    ) -> None:
        self.robot = robot
        self.cycle_s = cycle_s
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * cycle_s)
        self.limit = limit_share * np.array([d.tau_max for d in joint_drives().values()])
        self.estimate = np.zeros(len(self.limit))
        self._last_qvel: np.ndarray | None = None
        self._predicted: deque[np.ndarray] = deque(maxlen=lag_cycles)

    def update(self, qvel: np.ndarray, qacc_model: np.ndarray, inertia: np.ndarray) -> np.ndarray:
        """This cycle's estimate d̂ [N·m] (17 joints, the paper's order) from the motion since the last cycle and
        the model's q̈ of last cycle; remembers `qacc_model` (for this cycle's torques) for the next one.
        ``inertia``: M_ii of the 17 joints at this cycle's configuration (eq. 8's M, which computed torque has)."""
        dofs = self.robot.dof_adr
        if self._last_qvel is not None and len(self._predicted) == self._predicted.maxlen:
            measured = (qvel[dofs] - self._last_qvel) / self.cycle_s
            raw = inertia * (measured - self._predicted[0]) + self.estimate  # last cycle's torques had d̂ taken off
            self.estimate += self.alpha * (raw - self.estimate)
            np.clip(self.estimate, -self.limit, self.limit, out=self.estimate)
        self._last_qvel = qvel[dofs].copy()
        self._predicted.append(qacc_model[dofs].copy())
        return self.estimate.copy()

    def reset(self) -> None:
        self.estimate[:] = 0.0
        self._last_qvel = None
        self._predicted.clear()
