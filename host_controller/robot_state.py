"""The host's estimate of the robot, built only from the CAN frames it receives (section II, the sensor system).

Joint angles come from the encoder counts in the boards' feedback (the DBC scales them to rad), the upper-body
orientation from the orientation sensor's complementary filter, foot wrenches from the F/T sensors; from those
the measured ZMP and the support phase (by normal force). Every input carries the host cycle in which it was
last refreshed, so a missing or late frame is visible per cycle and the last value is kept with a flag.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from canbus.codec import Value
from canbus.matrix import CommunicationMatrix
from host_controller.contact_limits import zmp_of_foot

CONTACT_FZ = 40.0  # N: a foot carries load above this (≈ 10 % of the body weight)
FEET = ("l", "r")


@dataclass
class FootWrench:
    """Ground on foot, sensor frame (docs/conventions.md): (Fx, Fy, Fz) [N], (Tx, Ty, Tz) [N·m]."""

    force: np.ndarray = field(default_factory=lambda: np.zeros(3))
    torque: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def fz(self) -> float:
        return float(self.force[2])

    @property
    def loaded(self) -> bool:
        return self.fz > CONTACT_FZ


class RobotState:
    """Latest sensor values by message, with the cycle each was refreshed in."""

    def __init__(self, matrix: CommunicationMatrix) -> None:
        self.joint_names = list(matrix.joints)
        index = {name: i for i, name in enumerate(self.joint_names)}
        self._feedback = {j.feedback: index[j.name] for j in matrix.joints.values()}
        n = len(self.joint_names)
        self.q = np.zeros(n)
        self.qd = np.zeros(n)
        self.tau = np.zeros(n)
        self.orientation = np.zeros(3)  # roll, pitch, yaw of the torso [rad]
        self.rate = np.zeros(3)  # torso body rates [rad/s]
        self.acceleration = np.zeros(3)
        self.feet = {foot: FootWrench() for foot in FEET}
        self.refreshed: dict[str, int] = {}  # message name -> host cycle of its last frame

    def update(self, name: str, signals: dict[str, Value], cycle: int) -> None:
        """Take one decoded frame received in host cycle ``cycle``."""
        self.refreshed[name] = cycle
        joint = self._feedback.get(name)
        if joint is not None:
            self.q[joint] = signals["position"]
            self.qd[joint] = signals["velocity"]
            self.tau[joint] = signals["torque"]
        elif name.startswith("FT_FORCES_"):
            self.feet[name[-1].lower()].force[:] = (signals["fx"], signals["fy"], signals["fz"])
        elif name.startswith("FT_TORQUES_"):
            self.feet[name[-1].lower()].torque[:] = (signals["tx"], signals["ty"], signals["tz"])
        elif name == "IMU_ANGLES":
            self.orientation[:] = (signals["roll"], signals["pitch"], signals["yaw"])
        elif name == "IMU_RATES":
            self.rate[:] = (signals["rate_x"], signals["rate_y"], signals["rate_z"])
        elif name == "IMU_ACCEL":
            self.acceleration[:] = (signals["acc_x"], signals["acc_y"], signals["acc_z"])

    def stale(self, expected: list[str], cycle: int) -> list[str]:
        """The expected messages that were not refreshed in ``cycle``."""
        return [name for name in expected if self.refreshed.get(name, -1) != cycle]

    @property
    def support(self) -> str:
        """ "double", "left", "right" or "none", from the feet's normal forces."""
        left, right = self.feet["l"].loaded, self.feet["r"].loaded
        return {(True, True): "double", (True, False): "left", (False, True): "right"}.get((left, right), "none")

    def foot_zmp(self, foot: str) -> tuple[float, float] | None:
        """ZMP of one foot in its sensor frame [m], None when it carries no load."""
        wrench = self.feet[foot]
        return zmp_of_foot(np.concatenate([wrench.force, wrench.torque]), min_fz=CONTACT_FZ)
