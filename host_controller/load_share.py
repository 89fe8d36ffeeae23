"""Foot force difference control: in the double support the feet carry the load as the reference ZMP shares it.

Position-controlled legs put the load where their lengths put it, not where the reference ZMP of eq. 6–7 asks.
After a push the swing foot meets the ground early and lands where it is (`ImpedanceWalkController.
_take_early_touch_down`): the double support that follows then leaves the weight on the old support foot, the
COG does not pass over to the new one, and the robot falls over the old foot's side a step later ("A forward
push in mid-stride, followed" in the README).

In the double support the reference ZMP p lies between the soles L and R; it asks the left foot for the share

    α = (p − R)·(L − R) / |L − R|²   (clipped to [0, 1])

of the load the feet carry together, F_L + F_R (F/T sensors). Foot force difference control (Kajita et al.,
"Biped walking stabilization based on linear inverted pendulum tracking", IROS 2010) changes the difference of the
two soles' heights so that the measured difference of the normal forces follows the reference's:

    ḋ = K·(ΔF_ref − ΔF) − d/T,   ΔF = F_L − F_R,   ΔF_ref = (2α − 1)·(F_L + F_R),

with the left sole set d/2 lower and the right one d/2 higher than the reference (a leg that carries too little
is lengthened), |d| ≤ ``max_offset``. In a single support d returns to 0 with ``single_support_s``, so the swing
foot's path and the landing are the reference's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from host_controller.reference_trajectory import ReferenceState, SupportPhase

# K [m/(N·s)] and T [s] (T lets d return to 0 where the forces cannot follow, e.g. a foot off the ground): the only
# values measured, with the push envelope and the walks (README, "The load share in the double support").
GAIN = 1e-4
DAMPING_S = 1.0
SINGLE_SUPPORT_S = 0.1
MAX_OFFSET = 0.02
SNAP = 1e-6  # [m]: in a single support, a smaller d is 0 (the reference as it is)
MIN_LOAD = 100.0  # [N] of both feet together: below it the robot does not stand on them (e.g. on the crane)


@dataclass
class FootForceDifference:
    """The state d [m] of the control law above (module docstring); ``cycle_s`` [s] is the host cycle."""

    cycle_s: float
    gain: float = GAIN
    damping_s: float = DAMPING_S
    single_support_s: float = SINGLE_SUPPORT_S
    max_offset: float = MAX_OFFSET
    offset: float = 0.0

    def update(self, ref: ReferenceState, left_fz: float, right_fz: float) -> float:
        """One host cycle: d [m] from the reference (its support and ZMP, the soles' positions) and the feet's
        measured normal forces [N]."""
        d = self.offset
        total = left_fz + right_fz
        if ref.support is SupportPhase.DOUBLE and total > MIN_LOAD:
            share = left_share(ref.zmp, ref.left_foot.position[:2], ref.right_foot.position[:2])
            error = (2.0 * share - 1.0) * total - (left_fz - right_fz)
            d += self.cycle_s * (self.gain * error - d / self.damping_s)
        else:
            d -= self.cycle_s * d / self.single_support_s
            d = d if abs(d) > SNAP else 0.0
        self.offset = min(max(d, -self.max_offset), self.max_offset)
        return self.offset

    def apply(self, ref: ReferenceState, left_fz: float, right_fz: float) -> ReferenceState:
        """The reference with both soles' heights changed by this cycle's d (left −d/2, right +d/2)."""
        d = self.update(ref, left_fz, right_fz)
        if d == 0.0:
            return ref
        return ref.with_feet(ref.left_foot.raised(-0.5 * d), ref.right_foot.raised(0.5 * d))


def left_share(zmp: np.ndarray, left: np.ndarray, right: np.ndarray) -> float:
    """α: the share of the load on the left foot that puts the ZMP at ``zmp`` (x, y) between the soles' centres
    ``left`` and ``right`` (x, y) [m], the ZMP projected on the line between them, clipped to [0, 1]."""
    between = left - right
    span = float(between @ between)
    if span <= 0.0:
        return 0.5
    return min(max(float((zmp - right) @ between) / span, 0.0), 1.0)
