"""Capture-point step adjustment: where the next swing foot lands after a push.

The COG of the lumped-mass model (eq. 6, a = ω = sqrt(g/z_c)) splits into a stable and a divergent part; the
divergent one, the capture point (divergent component of motion, Pratt et al. 2006; Englsberger et al. 2015)

    ξ = x + ẋ/ω,   ξ̇ = ω·(ξ − p),   so about a fixed ZMP p:   ξ(t) = p + (ξ(0) − p)·e^{ωt},

is where the ZMP must go for the COG to come to rest over it. The reference of eq. 6–7 has its own capture point
ξ_ref; a push makes the measured one differ by Δξ. The ankles (Fig. 10) move the ZMP off the reference's by Δp,
but only within the sole (eq. 4): with |Δp| ≤ c (``ankle_capacity``, per axis of the stance sole) the error at the
landing, T later, is Δξ_T = Δp + (Δξ − Δp)·e^{ωT} (both capture points obey eq. 6, about ZMPs Δp apart). An
error within c is held by the ankles (Δp = Δξ, no growth, no step); a larger one grows from the sole's edge,
Δξ_T = ±c + (Δξ ∓ c)·e^{ωT}, and is taken by moving the landing by Δξ_T, so that the capture point has the
offset from the new support foot that the reference planned from the old one. Across the sole only a share of
Δξ enters (`CapturePointStepper.lateral_share`): answering all of it overshoots from step to step. The walk's
closing step (the feet side by side, then the stop) takes only the error across the sole (``adjust``'s
``closing``).

The landing is kept in the region the legs reach (`StepLimits`, relative to the stance sole in its own frame):
forward and backward step length (the trailing ankle's pitch limit binds first, gait_parameters), the
lateral distance between the soles (never below the gait's width: the legs do not cross, so a push towards the
stance side is left to the step after, whose swing foot is on that side), and not after ``latest_share`` of the
single support (the swing foot's horizontal motion would need too large an acceleration to keep its clearance).

The host measures Δξ without the plant's ground truth (`TiltCapturePointEstimate`): the joint loops keep the
robot close to the posture the inverse kinematics asks for, so what a push changes is the whole robot's tilt
about its support sole, seen by the orientation sensor in the torso (section II-C: angles from the
complementary filter, rates from the gyros): Δx ≈ z_c·(R·e_z)_xy, Δẋ ≈ z_c·(ω × e_z)_xy. The complementary
filter's slow angle error after the start (up to 0.09 rad, floating_base) and the gyros' bias are removed by
subtracting their running mean over ``bias_time_s`` (a push's tilt lasts a fraction of a step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from host_controller.footstep_plan import Footstep
from host_controller.gait_parameters import GaitParameters
from host_controller.lipm import GRAVITY, lipm_constant


def capture_point(position: np.ndarray, velocity: np.ndarray, omega: float) -> np.ndarray:
    """ξ = x + ẋ/ω [m] of a horizontal COG position [m] and velocity [m/s], ω = sqrt(g/z_c) [1/s] (eq. 6)."""
    return np.asarray(position, dtype=float) + np.asarray(velocity, dtype=float) / omega


def capture_point_after(xi: np.ndarray, zmp: np.ndarray, omega: float, dt: float) -> np.ndarray:
    """The capture point dt [s] later about a ZMP held at ``zmp`` [m]: p + (ξ − p)·e^{ω·dt} (eq. 6)."""
    zmp = np.asarray(zmp, dtype=float)
    return zmp + (np.asarray(xi, dtype=float) - zmp) * math.exp(omega * dt)


@dataclass(frozen=True)
class StepLimits:
    """The landings the swing leg reaches, in the stance sole's frame (x along its heading, y across towards the
    swing foot's side) [m]: step length in [min_forward, max_forward] (negative: a step back), width (sole centre
    to sole centre) in [min_width, max_width]; ``latest_share`` of the single support [-] after which the landing
    stays put;
    ``ankle_capacity`` (frontal, lateral) [m]: how far the ankles move the ZMP off the reference's within the
    sole (eq. 4; module docstring). Frontally the reference's ZMP already travels over the sole (eq. 7, e_max) and
    the estimate's own error in undisturbed walking is up to 6 cm (pitch oscillation of the stride), so the
    frontal figure is the estimate's noise floor rather than the sole; laterally the ZMP sits in the middle of the
    sole, 6 cm from its edges (l_y = 0.12 m): half of that, leaving the rest to the ankle loop's own margin."""

    min_forward: float
    max_forward: float
    min_width: float
    max_width: float
    latest_share: float = 0.6
    ankle_capacity: tuple[float, float] = (0.08, 0.03)

    def __post_init__(self) -> None:
        if not (self.min_forward <= self.max_forward and 0.0 < self.min_width <= self.max_width):
            raise ValueError(f"StepLimits: inconsistent reach {self}")
        if not 0.0 <= self.latest_share <= 1.0:
            raise ValueError("StepLimits: latest_share must be in [0, 1]")

    @classmethod
    def for_gait(cls, gait: GaitParameters) -> StepLimits:
        """Limits measured with the host's inverse kinematics on the bench's model (tests/host/test_capture_point):
        at z_cog 0.93 m a 0.56 m step is the longest without a clamped joint (0.58 m clamps the trailing ankle), so
        the landing goes no further than the gait's own step or 0.56 m; backwards to a 0.1 m step; the soles up to
        0.30 m apart (0.32 m clamps the legs at 0.55 m steps), never closer than the gait's width (the legs 8 mm
        clear of each other at 0.18 m)."""
        longest = max(gait.step_length, 0.56)
        return cls(
            min_forward=0.1,
            max_forward=longest,
            min_width=gait.step_width,
            max_width=max(gait.step_width, 0.30),
        )


@dataclass(frozen=True)
class StepAdjustment:
    """A re-planned landing: sole-centre (x, y) in world [m]; ``offset`` from the nominal landing [m];
    ``error_at_landing``: the capture-point error Δξ predicted at the landing (world) [m]; ``clamped``: which
    limits of :class:`StepLimits` cut the wanted landing (e.g. ``("min_width",)``)."""

    landing: np.ndarray
    offset: np.ndarray
    error_at_landing: np.ndarray
    clamped: tuple[str, ...]


LATERAL_SHARE = 0.5  # of the measured lateral error that a landing answers (CapturePointStepper)


class CapturePointStepper:
    """Re-plans the next landing from the capture-point error (module docstring). Pure: the same inputs give the
    same landing.

    ``lateral_share`` [-]: the part of the measured error across the stance sole that the landing answers (the
    ankles' capacity and the growth until the touch-down then apply to that part). Answering all of it overshoots
    in the walk: each re-planned landing also moves the reference's own sway (eq. 6–7) towards it, the error
    changes sign from one step to the next and grows until the robot falls (5.5 N·s to the left, early in a
    single support: +4.5, −9, +13, −17, +26 cm, then a fall). Half of it damps that sway (README, push envelope)."""

    def __init__(
        self,
        gait: GaitParameters,
        limits: StepLimits | None = None,
        g: float = GRAVITY,
        lateral_share: float = LATERAL_SHARE,
    ) -> None:
        if not 0.0 <= lateral_share <= 1.0:
            raise ValueError(f"CapturePointStepper: lateral_share {lateral_share} outside [0, 1]")
        self.omega = lipm_constant(gait.z_cog, g)
        self.limits = limits if limits is not None else StepLimits.for_gait(gait)
        self.lateral_share = lateral_share

    def adjust(
        self, stance: Footstep, nominal: Footstep, error: np.ndarray, time_to_landing: float, closing: bool = False
    ) -> StepAdjustment:
        """The landing for the swing foot whose nominal landing is ``nominal``, with the robot on ``stance`` and the
        measured capture point ``error`` [m, world] off the reference's, ``time_to_landing`` [s] before the
        planned touch-down.

        ``closing``: ``nominal`` is the walk's closing step (the feet side by side, then the stop), which answers
        only the error across the stance sole. Moved along it as well, by the sole's capacity and more once the
        error reached it, it landed up to 17 cm ahead and the robot, pitched forward, tipped back over the rear
        heel in the stop shift (README, "The push to the right in mid-stride, followed")."""
        lim = self.limits
        growth = math.exp(self.omega * max(time_to_landing, 0.0))
        heading, lateral = stance.heading_axis(), stance.lateral_axis()
        side = 1.0 if nominal.side == "left" else -1.0  # the swing foot's side of the stance sole
        error = np.asarray(error, dtype=float)
        outward = side * self.lateral_share * float(lateral @ error)  # the share this landing answers
        wanted = np.array([0.0 if closing else float(heading @ error), outward])  # (forward, outward)
        for axis, capacity in enumerate(lim.ankle_capacity):
            beyond = abs(wanted[axis]) - capacity
            wanted[axis] = 0.0 if beyond <= 0.0 else math.copysign(capacity + beyond * growth, wanted[axis])
        grown = wanted[0] * heading + side * wanted[1] * lateral
        rel = nominal.position[:2] - stance.position[:2]
        forward = float(heading @ rel) + wanted[0]
        width = side * float(lateral @ rel) + wanted[1]
        # the region always holds the nominal landing (a closing step of length 0, a curve's inner step)
        nominal_forward, nominal_width = forward - wanted[0], width - wanted[1]
        max_forward, min_forward = max(lim.max_forward, nominal_forward), min(lim.min_forward, nominal_forward)
        max_width, min_width = max(lim.max_width, nominal_width), min(lim.min_width, nominal_width)
        clamped = []
        if forward > max_forward:
            forward, clamped = max_forward, [*clamped, "max_forward"]
        elif forward < min_forward:
            forward, clamped = min_forward, [*clamped, "min_forward"]
        if width < min_width:
            width, clamped = min_width, [*clamped, "min_width"]
        elif width > max_width:
            width, clamped = max_width, [*clamped, "max_width"]
        landing = stance.position[:2] + forward * heading + side * width * lateral
        return StepAdjustment(landing, landing - nominal.position[:2], grown, tuple(clamped))


class TiltCapturePointEstimate:
    """Δξ [m, world (x, y)]: the measured capture point less the reference's, from the orientation sensor
    (module docstring). ``update`` once per host cycle with the torso's (roll, pitch, yaw) [rad, ZYX] and body
    rates [rad/s]."""

    def __init__(self, z_cog: float, cycle_s: float, bias_time_s: float = 2.0, g: float = GRAVITY) -> None:
        self.z = z_cog
        self.omega = lipm_constant(z_cog, g)
        self.alpha = cycle_s / bias_time_s
        self._bias: np.ndarray | None = None
        self.error = np.zeros(2)
        self.lean = np.zeros(2)  # the torso axis' horizontal part less its running mean [-] (≈ pitch, −roll)

    def update(self, orientation: np.ndarray, rate: np.ndarray) -> np.ndarray:
        roll, pitch, yaw = (float(v) for v in orientation[:3])
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        cy, sy = math.cos(yaw), math.sin(yaw)
        # third column of R = Rz·Ry·Rx (the torso's z axis in world) and R·ω_body
        ez = (cy * sp * cr + sy * sr, sy * sp * cr - cy * sr)
        r = np.array(
            [
                [cy * cp, cy * sp * sr - sy * cr, ez[0]],
                [sy * cp, sy * sp * sr + cy * cr, ez[1]],
                [-sp, cp * sr, cp * cr],
            ]
        )
        w = r @ np.asarray(rate[:3], dtype=float)
        raw = np.array([ez[0], ez[1], self.z * w[1] / self.omega, -self.z * w[0] / self.omega])
        if self._bias is None:
            self._bias = raw.copy()
        self._bias += self.alpha * (raw - self._bias)
        off = raw - self._bias
        self.lean = off[:2]
        self.error = self.z * off[:2] + off[2:]
        return self.error

    def swing_drop(self, stance: Footstep, swing_xy: np.ndarray) -> float:
        """How far [m] the lateral part of the measured lean lowers a swing foot at ``swing_xy`` (world) below
        where the inverse kinematics puts it, the robot turning about its stance sole: ℓ_lat·r_lat, ℓ the lean, r
        the swing foot from the stance sole, both across the stance sole (the roll a push gives; the stride's own
        pitching is left out)."""
        lateral = stance.lateral_axis()
        return float(lateral @ self.lean) * float(lateral @ (np.asarray(swing_xy) - stance.position[:2]))
