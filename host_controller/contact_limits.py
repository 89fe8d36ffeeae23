"""Unilateral contact limits of a foot, eq. 4–5, and the measured ZMP.

Wrenches are those the ground exerts on the foot (docs/conventions.md), in the foot sole frame, torques about
the sole centre. Foot size l_x × l_y and friction μ_t, μ_d default to docs/conventions.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FootContact:
    """Foot plate and friction (eq. 4–5): l_x, l_y [m], μ_t [-], μ_d [m]."""

    length_x: float = 0.24
    width_y: float = 0.12
    mu_t: float = 0.8
    mu_d: float = 0.02

    def torque_limits(self, fz: float) -> tuple[float, float]:
        """(T_x,max, T_y,max) = (0.5·Fz·l_y, 0.5·Fz·l_x) of eq. 4; zero without contact (Fz ≤ 0)."""
        f = max(fz, 0.0)
        return 0.5 * f * self.width_y, 0.5 * f * self.length_x

    def clamp_torque(self, tx: float, ty: float, fz: float) -> tuple[float, float]:
        """A desired ankle torque (T_x, T_y) limited to eq. 4, each component independently."""
        tx_max, ty_max = self.torque_limits(fz)
        return float(np.clip(tx, -tx_max, tx_max)), float(np.clip(ty, -ty_max, ty_max))

    def violations(self, wrench: np.ndarray, tol: float = 0.0) -> dict[str, bool]:
        """Which of eq. 4–5 a wrench (Fx, Fy, Fz, Tx, Ty, Tz) violates (beyond tol in the limit's unit)."""
        fx, fy, fz, tx, ty, tz = (float(w) for w in wrench)
        tx_max, ty_max = self.torque_limits(fz)
        f = max(fz, 0.0)
        return {
            "normal": fz < -tol,
            "tilt_x": abs(tx) > tx_max + tol,
            "tilt_y": abs(ty) > ty_max + tol,
            "slip": float(np.hypot(fx, fy)) > self.mu_t * f + tol,
            "spin": abs(tz) > self.mu_d * f + tol,
        }

    def within_limits(self, wrench: np.ndarray, tol: float = 0.0) -> bool:
        return not any(self.violations(wrench, tol).values())


def zmp_of_foot(wrench: np.ndarray, min_fz: float = 1.0) -> np.ndarray | None:
    """ZMP (x, y) in the sole frame relative to the sole centre from one foot wrench; None below min_fz [N].

    For torques about the sole centre: p_x = −T_y/F_z, p_y = T_x/F_z.
    """
    fz, tx, ty = float(wrench[2]), float(wrench[3]), float(wrench[4])
    if fz < min_fz:
        return None
    return np.array([-ty / fz, tx / fz])


def zmp_of_feet(wrenches: list[np.ndarray], positions: list[np.ndarray], min_fz: float = 1.0) -> np.ndarray | None:
    """Common ZMP (x, y) in world coordinates of several feet on (locally) level ground.

    wrenches: per foot (Fx, Fy, Fz, Tx, Ty, Tz) already rotated into world axes, torques about the sole
    centre; positions: the sole centres in world coordinates (x, y, z). The ZMP is the Fz-weighted mean of the
    per-foot ZMPs (the horizontal-force moment arms vanish at the sole). None if the total Fz < min_fz.
    """
    total = 0.0
    acc = np.zeros(2)
    for w, p in zip(wrenches, positions, strict=True):
        fz = float(w[2])
        if fz <= 0.0:
            continue
        acc += fz * np.asarray(p[:2], dtype=float) + np.array([-float(w[4]), float(w[3])])
        total += fz
    if total < min_fz:
        return None
    return acc / total
