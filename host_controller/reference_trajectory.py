"""Online reference generator for x_ref of section III-B.

x_ref = (COG xyz, upper-body rotation, swing-foot position and orientation, pelvis joint, arms). The
horizontal COG follows the lumped-mass model (eq. 6–7, `lipm`) during single support, in the support foot's
frame; double-support phases join consecutive single supports by fifth-order polynomials in position and
velocity with zero acceleration at both ends, which is exactly the paper's constant velocity whenever the
gait is periodic and a smooth blend where it is not (curves, changed steps); next to the first and the last
single support (start and stop, COG at rest over the support foot) the blend also matches the LIPM
acceleration. Everything else is
a fifth-order polynomial per phase (`quintic`). Phases are rebuilt from the footstep plan, so the remaining
plan can be changed online (`shift_remaining`).

Phase sequence: a double-support start shift (COG from rest in the middle of the feet over to the first
support foot), then single supports i = 0 … n_steps, each followed by a double support, the last one a
double-support stop shift back to the middle of the feet at rest.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from host_controller.footstep_plan import Footstep, FootstepPlan, plan_footsteps
from host_controller.gait_parameters import GaitParameters
from host_controller.lipm import LipmSegment, frontal_periodic, lateral_sway_segment, lipm_constant
from host_controller.quintic import BoundaryState, Quintic


class SupportPhase(Enum):
    DOUBLE = "double"
    LEFT = "left"
    RIGHT = "right"


@dataclass(frozen=True)
class FootReference:
    """Sole-centre position, velocity, acceleration (world, [m], [m/s], [m/s²]) and yaw (rad, rad/s, rad/s²).
    Roll and pitch are zero (sole parallel to the level ground piece it lands on)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    yaw: float
    yaw_rate: float
    yaw_acceleration: float


@dataclass(frozen=True)
class ReferenceState:
    """x_ref and its derivatives at time t, for the inverse kinematics and the controllers.

    cog_*: COG (x, y, z) in world [m, m/s, m/s²]; upper_body_*: torso (roll, pitch, yaw) in world, ZYX
    Euler angles [rad, rad/s, rad/s²] (roll = pitch = 0: upright); left_foot / right_foot: both sole poses
    (the support foot's is constant); pelvis_yaw*: the pelvis_yaw joint (torso relative to pelvis) [rad];
    arms*: (shoulder_pitch_l, shoulder_roll_l, shoulder_pitch_r, shoulder_roll_r) joint angles [rad];
    zmp: reference ZMP (x, y) in world [m] (eq. 6: COG − ẍ/a²); support: which feet carry the robot;
    phase_index, phase_time [s] since the phase began, phase_duration [s].
    """

    t: float
    support: SupportPhase
    cog_position: np.ndarray
    cog_velocity: np.ndarray
    cog_acceleration: np.ndarray
    upper_body_rotation: np.ndarray
    upper_body_rate: np.ndarray
    upper_body_acceleration: np.ndarray
    left_foot: FootReference
    right_foot: FootReference
    pelvis_yaw: float
    pelvis_yaw_rate: float
    pelvis_yaw_acceleration: float
    arms: np.ndarray
    arms_rate: np.ndarray
    arms_acceleration: np.ndarray
    zmp: np.ndarray
    phase_index: int
    phase_time: float
    phase_duration: float

    @property
    def swing_foot(self) -> FootReference | None:
        """The foot swinging forward (x_Fs, φ_Fs of x_ref), None in double support."""
        if self.support is SupportPhase.LEFT:
            return self.right_foot
        if self.support is SupportPhase.RIGHT:
            return self.left_foot
        return None


@dataclass(frozen=True)
class _Single:
    t0: float
    duration: float
    stance: Footstep
    frontal: LipmSegment
    lateral: LipmSegment  # walking-line coordinates
    line_offset: float  # walking line relative to the stance sole, along its lateral axis
    swing: _SwingFoot
    z: float

    def cog(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        x, vx, ax, zx = self.frontal.evaluate(t)
        y, vy, ay, zy = self.lateral.evaluate(t)
        h, lat = self.stance.heading_axis(), self.stance.lateral_axis()
        origin = self.stance.position[:2]
        y += self.line_offset
        zy += self.line_offset
        pos = np.append(origin + x * h + y * lat, self.z)
        vel = np.append(vx * h + vy * lat, 0.0)
        acc = np.append(ax * h + ay * lat, 0.0)
        return pos, vel, acc, origin + zx * h + zy * lat


class ReferenceGenerator:
    """Samples x_ref(t) for a gait; t in s from t0 (the start of the start shift)."""

    def __init__(self, gait: GaitParameters, plan: FootstepPlan | None = None, t0: float = 0.0) -> None:
        self.gait = gait
        self.t0 = t0
        self.a = lipm_constant(gait.z_cog)
        self.plan = plan if plan is not None else plan_footsteps(gait)
        self._build()

    # --- public -----------------------------------------------------------------------------------------

    @property
    def end_time(self) -> float:
        """When the stop shift ends and the robot stands still [s]."""
        return self._starts[-1] + self._durations[-1]

    def single_support_start(self, i: int) -> float:
        return self._singles[i].t0

    def shift_remaining(self, t: float, offset_xy: Sequence[float]) -> int:
        """Move every footstep whose swing has not begun at time t by offset_xy [m]; returns the first
        moved footstep index. The reference up to the end of the current phase is unchanged."""
        i = self._current_or_next_single(t)
        first = min(i + 3, len(self.plan))  # footsteps[i + 2] is the target of single support i
        self.plan = self.plan.shifted(first, offset_xy)
        self._build()
        return first

    def sample(self, t: float) -> ReferenceState:
        k = max(0, min(bisect.bisect_right(self._starts, t) - 1, len(self._starts) - 1))
        t0, dur, kind = self._starts[k], self._durations[k], self._kinds[k]
        if kind == "single":
            s = self._singles[self._single_of_phase[k]]
            pos, vel, acc, zmp = s.cog(t)
            support = SupportPhase.LEFT if s.stance.side == "left" else SupportPhase.RIGHT
        else:
            pos, vel, acc = self._blends[k].evaluate(t)
            zmp = pos[:2] - acc[:2] / self.a**2
            support = SupportPhase.DOUBLE
        left, right = self._feet(t, k)
        yaw = 0.5 * np.array([left.yaw + right.yaw, left.yaw_rate + right.yaw_rate,
                              left.yaw_acceleration + right.yaw_acceleration])  # fmt: skip
        pel, arms = self._pelvis[k].evaluate(t), self._arms[k].evaluate(t)
        return ReferenceState(
            t=t,
            support=support,
            cog_position=pos,
            cog_velocity=vel,
            cog_acceleration=acc,
            upper_body_rotation=np.array([0.0, 0.0, yaw[0]]),
            upper_body_rate=np.array([0.0, 0.0, yaw[1]]),
            upper_body_acceleration=np.array([0.0, 0.0, yaw[2]]),
            left_foot=left,
            right_foot=right,
            pelvis_yaw=float(pel[0]),
            pelvis_yaw_rate=float(pel[1]),
            pelvis_yaw_acceleration=float(pel[2]),
            arms=arms[0],
            arms_rate=arms[1],
            arms_acceleration=arms[2],
            zmp=np.asarray(zmp, dtype=float),
            phase_index=k,
            phase_time=min(max(t - t0, 0.0), dur),
            phase_duration=dur,
        )

    # --- construction -----------------------------------------------------------------------------------

    def _frontal_travel(self, step: float) -> tuple[float, float]:
        """(ZMP half travel e, COG travel during single support) for a step of frontal advance `step`."""
        g = self.gait
        e = math.copysign(min(g.max_zmp_half_travel, abs(step) * g.single_support_time / (2 * g.step_duration)), step)
        fp = frontal_periodic(step, e, self.a, g.single_support_time, g.double_support_time)
        return e, fp.travel

    def _single(self, i: int, t0: float) -> _Single:
        """Single support i: eq. 7 in the support foot's frame. The first one starts and the last one ends
        with the COG at rest over the support foot (ZMP over the full travel of the adjacent step)."""
        g = self.gait
        fs = self.plan.footsteps
        before, stance, after = fs[i], fs[i + 1], fs[i + 2]
        h = stance.heading_axis()
        e_in, travel_in = self._frontal_travel(float(h @ (stance.position[:2] - before.position[:2])))
        e_out, travel_out = self._frontal_travel(float(h @ (after.position[:2] - stance.position[:2])))
        ts, td = g.single_support_time, g.double_support_time
        s = 1.0 if stance.side == "left" else -1.0
        lateral = lateral_sway_segment(t0, s * g.lateral_zmp_offset, self.a, ts, td)
        first, last = i == 0, i == len(fs) - 3
        if first and not last:
            frontal = LipmSegment.from_rest(t0, ts, self.a, 0.5 * travel_out, -e_out, e_out)
            y1 = lateral.evaluate(t0 + ts)[0]
            lateral = LipmSegment.from_rest(t0, ts, self.a, y1, lateral.zmp0, lateral.zmp0)
        elif last and not first:
            frontal = LipmSegment.to_rest(t0, ts, self.a, -0.5 * travel_in, -e_in, e_in)
            y0 = lateral.evaluate(t0)[0]
            lateral = LipmSegment.to_rest(t0, ts, self.a, y0, lateral.zmp0, lateral.zmp0)
        else:
            frontal = LipmSegment.through(t0, ts, self.a, -0.5 * travel_in, 0.5 * travel_out, -e_in, e_out)
        swing = _SwingFoot.between(before, after, t0, ts, g.foot_lift)
        return _Single(t0, ts, stance, frontal, lateral, -s * 0.5 * g.step_width, swing,
                       float(stance.position[2]) + g.z_cog)  # fmt: skip

    def _build(self) -> None:
        g = self.gait
        n_single = len(self.plan) - 2
        ts, td, T = g.single_support_time, g.double_support_time, g.step_duration
        fs = self.plan.footsteps
        first_ss = self.t0 + g.start_time
        self._singles = [self._single(i, first_ss + i * T) for i in range(n_single)]
        starts, durations, kinds, single_of_phase = [self.t0], [g.start_time], ["start"], [-1]
        for i in range(n_single):
            if i > 0:
                starts.append(first_ss + i * T - td)
                durations.append(td)
                kinds.append("double")
                single_of_phase.append(-1)
            starts.append(first_ss + i * T)
            durations.append(ts)
            kinds.append("single")
            single_of_phase.append(i)
        starts.append(first_ss + (n_single - 1) * T + ts)
        durations.append(g.stop_time)
        kinds.append("stop")
        single_of_phase.append(-1)
        self._starts, self._durations, self._kinds = starts, durations, kinds
        self._single_of_phase = single_of_phase

        def rest_between(a: Footstep, b: Footstep) -> BoundaryState:
            mid = 0.5 * (a.position + b.position)
            mid[2] = max(a.position[2], b.position[2]) + g.z_cog
            return BoundaryState(mid)

        blends: dict[int, Quintic] = {}
        for k, kind in enumerate(kinds):
            if kind == "single":
                continue
            i_next = single_of_phase[k + 1] if k + 1 < len(kinds) else -1
            i_prev = single_of_phase[k - 1] if k > 0 else -1
            # After the first and before the last single support the velocities differ from the periodic
            # ones; there the blend also takes over the LIPM acceleration (continuous ZMP) to keep the ZMP
            # inside the support polygon.
            last = len(self._singles) - 1
            if kind == "start":
                begin = rest_between(fs[0], fs[1])
            else:
                p, v, acc, _ = self._singles[i_prev].cog(starts[k])
                begin = BoundaryState(p, v, acc if i_prev == 0 else np.zeros(3))
            if kind == "stop":
                end = rest_between(fs[-2], fs[-1])
            else:
                p, v, acc, _ = self._singles[i_next].cog(starts[k + 1])
                end = BoundaryState(p, v, acc if i_next == last else np.zeros(3))
            blends[k] = Quintic(starts[k], durations[k], begin, end)
        self._blends = blends
        self._build_joint_patterns()

    def _build_joint_patterns(self) -> None:
        """Pelvis joint and arms: per single support a quintic to the swing-side value, held in double
        support, zero at the start and after the stop."""
        g = self.gait
        n_single = len(self._singles)
        self._pelvis: list[Quintic] = []
        self._arms: list[Quintic] = []
        pel_prev, arm_prev = 0.0, np.zeros(4)
        for k, kind in enumerate(self._kinds):
            t0, dur = self._starts[k], self._durations[k]
            if kind == "single":
                i = self._single_of_phase[k]
                swing = self.plan.footsteps[i + 2].side
                s = 1.0 if swing == "left" else -1.0
                last = i == n_single - 1
                pel_next = 0.0 if last else s * g.pelvis_yaw_amplitude
                arm_next = np.zeros(4) if last else np.array([s, 0.0, -s, 0.0]) * g.arm_swing
            else:
                pel_next, arm_next = pel_prev, arm_prev
            self._pelvis.append(Quintic(t0, dur, BoundaryState(pel_prev), BoundaryState(pel_next)))
            self._arms.append(Quintic(t0, dur, BoundaryState(arm_prev), BoundaryState(arm_next)))
            pel_prev, arm_prev = pel_next, arm_next

    # --- feet -------------------------------------------------------------------------------------------

    def _current_or_next_single(self, t: float) -> int:
        for i, s in enumerate(self._singles):
            if t < s.t0 + s.duration:
                return i
        return len(self._singles)

    def _feet(self, t: float, k: int) -> tuple[FootReference, FootReference]:
        fs = self.plan.footsteps
        if self._kinds[k] == "single":
            s = self._singles[self._single_of_phase[k]]
            moving = s.swing.evaluate(t)
            held = _still(s.stance)
            return (held, moving) if s.stance.side == "left" else (moving, held)
        # Double support: the last two footsteps placed before this phase.
        i_next = self._single_of_phase[k + 1] if self._kinds[k] != "stop" else len(self._singles)
        a, b = fs[i_next], fs[i_next + 1]
        left, right = (a, b) if a.side == "left" else (b, a)
        return _still(left), _still(right)


def _still(step: Footstep) -> FootReference:
    zero = np.zeros(3)
    return FootReference(step.position.copy(), zero, zero.copy(), step.yaw, 0.0, 0.0)


@dataclass(frozen=True)
class _SwingFoot:
    """Swing foot: quintics in x, y and yaw over the single support; z up to the apex and down again."""

    xy: Quintic
    yaw: Quintic
    up: Quintic
    down: Quintic

    @classmethod
    def between(cls, a: Footstep, b: Footstep, t0: float, duration: float, lift: float) -> _SwingFoot:
        apex = max(a.position[2], b.position[2]) + lift
        half = 0.5 * duration
        return cls(
            Quintic(t0, duration, BoundaryState(a.position[:2]), BoundaryState(b.position[:2])),
            Quintic(t0, duration, BoundaryState(a.yaw), BoundaryState(b.yaw)),
            Quintic(t0, half, BoundaryState(a.position[2]), BoundaryState(apex)),
            Quintic(t0 + half, half, BoundaryState(apex), BoundaryState(b.position[2])),
        )

    def evaluate(self, t: float) -> FootReference:
        p, v, acc = self.xy.evaluate(t)
        pz, vz, az = (self.up if t < self.down.t0 else self.down).evaluate(t)
        y, yv, ya = self.yaw.evaluate(t)
        return FootReference(np.append(p, pz), np.append(v, vz), np.append(acc, az), float(y), float(yv), float(ya))
