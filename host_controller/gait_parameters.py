"""Gait parameters of the walking pattern (section III-B), one frozen dataclass.

Defaults are the paper's fast gait: 2.4 km/h (0.667 m/s) with 0.55 m steps (section III-F), with the COG
height, double-support share and foot lift chosen on the bench's model (bench/plant/johnnie.xml, human
proportions for 1.8 m: 0.884 m hip to ankle, ankle pitch ±45° by docs/conventions.md) so that the inverse
kinematics follows the whole walk without touching a joint limit: at constant COG height the trailing leg's
ankle (flat foot 0.34 m behind the hip at the end of double support) is the binding limit, and a stretched
knee in double support the other; z_cog = 0.93 m, 10 % double support and 3 cm foot lift leave both open
(tests/host/test_inverse_kinematics.py). The COG of the straight robot is at 1.02 m; standing at 0.93 m
bends the knees by about 56°. Slower gaits allow a higher COG (1.2 km/h with 0.35 m steps: up to 0.97 m).
step_width 0.18 m: the hip joints are 0.172 m apart, 8 mm more keeps the legs clear of each other.
Foot size and friction come from docs/conventions.md via FootContact.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from host_controller.contact_limits import FootContact

Side = Literal["left", "right"]


@dataclass(frozen=True)
class GaitParameters:
    """speed [m/s], step_length [m] (advance of one foot over the other), step_time [s] (None: L/speed),
    double_support_share [-] of the step time (> 0), step_width [m] between the sole centres, foot_lift [m]
    above the higher of the two ground heights, lateral_zmp ("middle" of the support foot: largest margin,
    "inner_edge": least sway, kept zmp_margin inside the edge), n_steps (regular steps; a closing step that
    puts the feet side by side follows), turn_per_step [rad] (e.g. π/2 over 6 steps: π/12), ground_heights
    [m] per landing (1 … n_steps + 1; shorter tuples repeat their last value), z_cog [m] above the support
    sole, zmp_margin [m] kept between the frontal ZMP travel and the foot's front and rear edges,
    start_time / stop_time [s] of the double-support shifts from standing and back, first_swing side,
    arm_swing [rad] shoulder-pitch amplitude opposite to the legs, pelvis_yaw_amplitude [rad],
    step_adjustment: re-plan the next landing from the measured capture point each host cycle
    (:mod:`capture_point`, impedance control only) and land a swing foot that meets the ground early where it is
    (``ImpedanceWalkController._take_early_touch_down``) and, in the double support, carry the load on the
    feet as the reference ZMP shares it (:mod:`load_share`), multibody_zmp: the COG reference of eq. 6–7 corrected for
    the legs' dynamics on the host's model (:mod:`multibody_zmp`; impedance control, fixed footstep plan),
    hold_swing: the swing leg turned against the stance leg's measured deviation from the inverse kinematics
    (``ImpedanceWalkController._hold_swing``; impedance control), heading_hold: the footsteps after each landing
    turned against the heading the robot lost to its feet turning on the ground, seen by the orientation sensor's
    yaw with the gyro bias taken while standing (:mod:`heading`; with step_adjustment).
    """

    speed: float = 0.667
    step_length: float = 0.55
    step_time: float | None = None
    double_support_share: float = 0.1
    step_width: float = 0.18
    foot_lift: float = 0.03
    lateral_zmp: Literal["middle", "inner_edge"] = "middle"
    n_steps: int = 20
    turn_per_step: float = 0.0
    ground_heights: tuple[float, ...] = ()
    z_cog: float = 0.93
    zmp_margin: float = 0.02
    start_time: float = 1.0
    stop_time: float = 1.0
    first_swing: Side = "left"
    arm_swing: float = 0.0
    pelvis_yaw_amplitude: float = 0.0
    step_adjustment: bool = False
    multibody_zmp: bool = False
    hold_swing: bool = False
    heading_hold: bool = False
    foot: FootContact = field(default_factory=FootContact)

    def __post_init__(self) -> None:
        if not 0.0 < self.double_support_share < 1.0:
            raise ValueError("double_support_share must be in (0, 1)")
        if self.step_time is None and self.speed <= 0.0:
            raise ValueError("speed must be positive when step_time is derived")
        if self.lateral_zmp_offset < 0.0:
            raise ValueError("step width too small for the lateral ZMP choice")
        if self.multibody_zmp and self.step_adjustment:
            raise ValueError("multibody_zmp is computed for a fixed footstep plan: not with step_adjustment")
        if self.heading_hold and not self.step_adjustment:
            raise ValueError("heading_hold re-plans the footsteps as the step adjustment does: only with it")

    @property
    def step_duration(self) -> float:
        """Time per step [s]: given, or step_length / speed."""
        return self.step_time if self.step_time is not None else self.step_length / self.speed

    @property
    def double_support_time(self) -> float:
        return self.double_support_share * self.step_duration

    @property
    def single_support_time(self) -> float:
        return self.step_duration - self.double_support_time

    @property
    def lateral_zmp_offset(self) -> float:
        """Distance d of the single-support ZMP from the walking line [m] (eq. 7)."""
        half = 0.5 * self.step_width
        if self.lateral_zmp == "middle":
            return half
        return half - (0.5 * self.foot.width_y - self.zmp_margin)

    @property
    def max_zmp_half_travel(self) -> float:
        """e_max: the frontal ZMP moves from −e to +e about the sole centre [m]."""
        return 0.5 * self.foot.length_x - self.zmp_margin

    def ground_height(self, landing: int) -> float:
        """Ground height of landing 1 … n_steps + 1 (0 for the initial stance)."""
        if landing <= 0 or not self.ground_heights:
            return 0.0
        return self.ground_heights[min(landing, len(self.ground_heights)) - 1]
