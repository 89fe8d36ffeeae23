"""Online reference generator for x_ref of section III-B.

x_ref = (COG xyz, upper-body rotation, swing-foot position and orientation, pelvis joint, arms). The
horizontal COG follows the lumped-mass model (eq. 6–7, `lipm`) during single support, in the support foot's
frame. Double supports between single supports run at constant velocity when the gait is periodic (the
paper), at the constant acceleration that joins the two velocities where it is not (curves, changed steps):
each single support starts where that double support arrives (`_single`). The first single support starts
from rest and reaches the periodic state, the last one leaves it and comes to rest (ZMP fixed, `lipm`), so
start and stop need no transition blend that could push the ZMP out of the support polygon. The start and
stop shifts are fifth-order polynomials that also match the LIPM acceleration (continuous ZMP). Everything
else is a fifth-order polynomial per phase (`quintic`). Phases are rebuilt from the footstep plan, so the
remaining plan can be changed online (`shift_remaining`, `move_landing`, `touch_down`).

Phase sequence: a double-support start shift (COG from rest in the middle of the feet over to the first
support foot), then single supports i = 0 … n_steps, each followed by a double support, the last one a
double-support stop shift back to the middle of the feet at rest.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from enum import Enum
from functools import cached_property

import numpy as np

from host_controller.footstep_plan import Footstep, FootstepPlan, plan_footsteps
from host_controller.gait_parameters import GaitParameters
from host_controller.lipm import (
    FrontalPeriodic,
    LipmSegment,
    frontal_periodic,
    lateral_sway_segment,
    lipm_constant,
)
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

    def raised(self, dz: float) -> FootReference:
        """The same reference with the sole ``dz`` [m] higher (negative: lower)."""
        position = self.position.copy()
        position[2] += dz
        return _changed(self, position=position)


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

    def record(self) -> dict:
        """The references the host logs each cycle (``/host/reference``): COG, ZMP, both soles, support phase."""
        return {
            "cog": [float(v) for v in self.cog_position],
            "zmp": [float(v) for v in self.zmp],
            "left_foot": [float(v) for v in self.left_foot.position],
            "right_foot": [float(v) for v in self.right_foot.position],
            "support": self.support.name,
        }

    def with_feet(self, left: FootReference | None = None, right: FootReference | None = None) -> ReferenceState:
        """The same references with the given sole references in place of the planned ones."""
        left = self.left_foot if left is None else left
        return _changed(self, left_foot=left, right_foot=self.right_foot if right is None else right)

    @property
    def swing_foot(self) -> FootReference | None:
        """The foot swinging forward (x_Fs, φ_Fs of x_ref), None in double support."""
        if self.support is SupportPhase.LEFT:
            return self.right_foot
        if self.support is SupportPhase.RIGHT:
            return self.left_foot
        return None


def _changed(record, **changes):
    """``dataclasses.replace(record, **changes)`` for the frozen references above (no ``__post_init__``, no cached
    property: their ``__dict__`` holds their fields and nothing else) without its per-field Python: 0.7 µs instead
    of 6 µs, up to five a host cycle."""
    if not changes.keys() <= record.__dataclass_fields__.keys():
        unknown = sorted(changes.keys() - record.__dataclass_fields__.keys())
        raise TypeError(f"{type(record).__name__} has no field {unknown}")
    new = object.__new__(type(record))
    new.__dict__.update(record.__dict__, **changes)
    return new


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
        h, lat, origin = self._axes
        y += self.line_offset
        zy += self.line_offset
        pos = _with_z(origin + x * h + y * lat, self.z)
        vel = _with_z(vx * h + vy * lat, 0.0)
        acc = _with_z(ax * h + ay * lat, 0.0)
        return pos, vel, acc, origin + zx * h + zy * lat

    @cached_property
    def _axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The stance sole's heading and lateral axes and its (x, y), built once (the stance never moves)."""
        return self.stance.heading_axis(), self.stance.lateral_axis(), self.stance.position[:2]


class ReferenceGenerator:
    """Samples x_ref(t) for a gait; t in s from t0 (the start of the start shift)."""

    def __init__(self, gait: GaitParameters, plan: FootstepPlan | None = None, t0: float = 0.0) -> None:
        self.gait = gait
        self.t0 = t0
        self.a = lipm_constant(gait.z_cog)
        self.plan = plan if plan is not None else plan_footsteps(gait)
        self._logged_plan: FootstepPlan | None = None
        self._build()

    # --- public -----------------------------------------------------------------------------------------

    def plan_record_if_new(self) -> dict | None:
        """The footstep plan as a log record if it is new (a re-plan makes a new plan) since the last call."""
        if self.plan is self._logged_plan:
            return None
        self._logged_plan = self.plan
        return self.plan.record()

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

    def single_support_at(self, t: float) -> int | None:
        """The single support under way at t (its index i: stance footsteps[i + 1], landing footsteps[i + 2]), or
        None in a double support or a shift."""
        k = max(0, min(bisect.bisect_right(self._starts, t) - 1, len(self._starts) - 1))
        return self._single_of_phase[k] if self._kinds[k] == "single" else None

    def single_support_end(self, i: int) -> float:
        """When single support i ends, the planned touch-down of its swing foot [s]."""
        s = self._singles[i]
        return s.t0 + s.duration

    def move_landing(self, t: float, xy: Sequence[float], defer: bool = False) -> None:
        """Land the swing foot of the single support under way at t on (x, y) [m, world] instead (capture-point
        step adjustment, :mod:`capture_point`); height and yaw as planned. The COG and ZMP of this single support
        stay as they are (the reference is continuous); the swing foot goes on from its state at t to the new
        landing; the phases after it are re-planned as `_build` plans them (eq. 6–7): the next single support (on
        the new footstep), the one after it (whose swing starts there), the double supports around them, and the
        ones after them until the change has died out. Timing is unchanged.

        ``defer``: re-plan only the swing now and the following phases one single support per `replan_step` (the
        host calls it once a cycle, so that no cycle does more than one); `sample` finishes what is left before it
        is needed (at the end of this single support). The result is the same either way."""
        i = self.single_support_at(t)
        if i is None:
            raise ValueError(f"t = {t:.3f} s is in no single support")
        steps = list(self.plan.footsteps)
        old = steps[i + 2]
        steps[i + 2] = replace(old, position=np.array([float(xy[0]), float(xy[1]), float(old.position[2])]))
        self.plan = FootstepPlan(steps)
        s = self._singles[i]
        self._singles[i] = replace(s, swing=s.swing.redirected(t, steps[i + 2]))
        self._pending = (i, i + 1, s.t0 + s.duration)
        if not defer:
            self.finish_replan()

    def touch_down(self, t: float, xy: Sequence[float], settle: float, defer: bool = False) -> np.ndarray:
        """The swing foot of the single support under way at t has met the ground at (x, y) [m, world], sooner than
        planned (the host sees it on the foot's F/T sensor, :mod:`impedance_walk`). It lands there: from its state
        at t it comes to rest on that spot within ``settle`` [s], height and yaw as planned, and every later
        footstep moves by the same offset, so that the plan goes on from where the foot is and not from where it
        was to be. The single support ends then and the double support after it is longer by the time saved: the
        later phases keep their times, and the COG gets that time to move over to the new support. The phases
        after it are re-planned from the new footsteps (eq. 6–7), ``defer`` as in `move_landing`. Returns the
        offset [m, world x, y]."""
        i = self.single_support_at(t)
        if i is None:
            raise ValueError(f"t = {t:.3f} s is in no single support")
        s = self._singles[i]
        end = t + settle
        if not end < s.t0 + s.duration:
            raise ValueError(f"touch-down at {end:.3f} s is not before the planned one at {s.t0 + s.duration:.3f} s")
        steps = list(self.plan.footsteps)
        landing = steps[i + 2].position
        offset = np.array([float(xy[0]) - landing[0], float(xy[1]) - landing[1], 0.0])
        steps[i + 2 :] = [replace(step, position=step.position + offset) for step in steps[i + 2 :]]
        self.plan = FootstepPlan(steps)
        self._touch_downs[i] = end
        self._singles[i] = replace(s, duration=end - s.t0, swing=s.swing.landed(t, end, steps[i + 2]))
        k = self._single_of_phase.index(i)
        self._timeline()
        for pattern in (self._pelvis, self._arms):  # reached sooner, then held over the longer phase after it
            held = pattern[k].end
            pattern[k] = _towards(pattern[k], t, end, held)
            pattern[k + 1] = Quintic(self._starts[k + 1], self._durations[k + 1], held, held)
        self._pending = (i, i + 1, end)
        if not defer:
            self.finish_replan()
        return offset[:2]

    def turn_remaining(self, t: float, angle: float, defer: bool = False) -> None:
        """Turn every footstep after the landing of the single support under way at t by ``angle`` [rad] about
        that landing (a heading correction, :mod:`heading`): the next swing turns its foot by the angle, as on a
        curve, and the walk goes on in the new direction. The phases after this single support are re-planned
        (eq. 6–7), ``defer`` as in `move_landing`; this single support is unchanged."""
        i = self.single_support_at(t)
        if i is None:
            raise ValueError(f"t = {t:.3f} s is in no single support")
        self.plan = self.plan.turned(i + 3, self.plan.footsteps[i + 2].position, angle)
        s = self._singles[i]
        self._pending = (i, i + 1, s.t0 + s.duration)
        if not defer:
            self.finish_replan()

    def replan_step(self) -> bool:
        """Re-plan the next single support a deferred `move_landing` or `touch_down` left; True while some are
        left."""
        if self._pending is None:
            return False
        i, j, due = self._pending
        n = len(self._singles)
        if j < n:
            before = self._singles[j]
            self._singles[j] = after = self._single(j, before.t0, self._singles[j - 1])
            k = self._single_of_phase.index(j)
            self._blends[k - 1] = self._blend(k - 1)  # from single j − 1 (re-planned) into j
            # Each single support starts where the one before it arrives: the change dies out step by step.
            if not (j > i + 2 and _same_cog(before, after)) and j + 1 < n:
                self._pending = (i, j + 1, due)
                return True
            if j + 1 < n:
                self._blends[self._single_of_phase.index(j + 1) - 1] = self._blend(
                    self._single_of_phase.index(j + 1) - 1
                )
        self._blends[len(self._kinds) - 1] = self._blend(len(self._kinds) - 1)
        self._pending = None
        return False

    def finish_replan(self) -> None:
        """Everything a deferred `move_landing` left, now."""
        while self.replan_step():
            pass

    def sample(self, t: float) -> ReferenceState:
        if self._pending is not None and t >= self._pending[2]:
            self.finish_replan()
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

    def _frontal_step(self, step: float) -> tuple[float, FrontalPeriodic]:
        """(ZMP half travel e, periodic frontal solution) for a step of frontal advance `step` [m]."""
        g = self.gait
        e = math.copysign(min(g.max_zmp_half_travel, abs(step) * g.single_support_time / (2 * g.step_duration)), step)
        return e, frontal_periodic(step, e, self.a, g.single_support_time, g.double_support_time)

    def _single(self, i: int, t0: float, previous: _Single | None) -> _Single:
        """Single support i: eq. 7 in the support foot's frame, the ZMP moving from the rear to the front
        (frontal) and fixed laterally. The first one starts at rest and reaches the periodic gait's end state,
        so the double support after it runs at the periodic velocity; the last one takes over the state of
        the double support before it and ends at rest. The others end at the periodic state and start where
        the double support from `previous`, at the constant acceleration that joins the two velocities,
        arrives: x(t0) = x_e + T_d·(v_e + ẋ(t0))/2 with (x_e, v_e) the previous single support's end state.
        ẋ(t0) of eq. 7 through x(t0) and x(t0 + T_s) is affine in x(t0), ẋ(t0) = α − β·x(t0) with
        β = a·coth(a·T_s), and the frontal and lateral axes do not mix, so each axis solves in closed form:
        x(t0) = (x_e + T_d·(v_e + α)/2) / (1 + β·T_d/2)."""
        g = self.gait
        fs = self.plan.footsteps
        before, stance, after = fs[i], fs[i + 1], fs[i + 2]
        h, lat = stance.heading_axis(), stance.lateral_axis()
        e_in, fp_in = self._frontal_step(float(h @ (stance.position[:2] - before.position[:2])))
        e_out, fp_out = self._frontal_step(float(h @ (after.position[:2] - stance.position[:2])))
        ts, td, a = g.single_support_time, g.double_support_time, self.a
        s = 1.0 if stance.side == "left" else -1.0
        d = s * g.lateral_zmp_offset
        periodic_lateral = lateral_sway_segment(t0, d, a, ts, td)
        y0, vy0, _, _ = periodic_lateral.evaluate(t0)
        y1, vy1, _, _ = periodic_lateral.evaluate(t0 + ts)
        x0, vx0 = -0.5 * fp_in.travel, fp_in.double_support_speed
        x1, vx1 = 0.5 * fp_out.travel, fp_out.double_support_speed
        line_offset = -s * 0.5 * g.step_width
        swing = _SwingFoot.between(before, after, t0, ts, g.foot_lift)
        z = float(stance.position[2]) + g.z_cog

        def make(frontal: LipmSegment, lateral: LipmSegment) -> _Single:
            return _Single(t0, ts, stance, frontal, lateral, line_offset, swing, z)

        def local(p: np.ndarray, v: np.ndarray) -> tuple[float, float, float, float]:
            """World COG position and velocity in this support's (frontal, lateral) coordinates."""
            rel = p[:2] - stance.position[:2]
            return float(h @ rel), float(lat @ rel) - line_offset, float(h @ v[:2]), float(lat @ v[:2])

        first, last = i == 0, i == len(fs) - 3
        if previous is None or (first and not last):
            if first and not last:
                return make(LipmSegment.from_rest(t0, ts, a, x1, vx1), LipmSegment.from_rest(t0, ts, a, y1, vy1))
            frontal = LipmSegment.through(t0, ts, a, x0, x1, -e_in, e_out)
            return make(frontal, periodic_lateral)
        p_end, v_end, _, _ = previous.cog(previous.t0 + previous.duration)
        td = self._durations[self._single_of_phase.index(i) - 1]  # the double support before: longer after a touch_down
        if last and not first:
            x0, y0, vx0, vy0 = local(p_end + td * v_end, v_end)
            return make(LipmSegment.to_rest(t0, ts, a, x0, vx0), LipmSegment.to_rest(t0, ts, a, y0, vy0))
        x_on, y_on, _, _ = local(p_end + 0.5 * td * v_end, v_end)  # x_e + T_d·v_e/2, in this support's frame
        ch, sh = math.cosh(a * ts), math.sinh(a * ts)
        beta = a * ch / sh
        alpha_x = (e_out + e_in) / ts + a * (x1 - e_out - e_in * ch) / sh  # ẋ(t0) = α − β·x0, ZMP −e_in → e_out
        alpha_y = a * (y1 - d + d * ch) / sh  # ZMP fixed at d
        x0 = (x_on + 0.5 * td * alpha_x) / (1.0 + 0.5 * td * beta)
        y0 = (y_on + 0.5 * td * alpha_y) / (1.0 + 0.5 * td * beta)
        return make(LipmSegment.through(t0, ts, a, x0, x1, -e_in, e_out),
                    LipmSegment.through(t0, ts, a, y0, y1, d, d))  # fmt: skip

    def _build(self) -> None:
        """Every phase planned anew from the plan, at the gait's timing."""
        self._pending: tuple[int, int, float] | None = None  # deferred re-plan: (moved single, next one, due at)
        # single support → when its swing foot met the ground [s], where that was sooner than planned (`touch_down`)
        self._touch_downs: dict[int, float] = {}
        self._timeline()
        self._singles: list[_Single] = []
        for i in range(len(self.plan) - 2):
            self._singles.append(self._single(i, self._single_start(i), self._singles[-1] if i else None))
        self._blends = {k: self._blend(k) for k, kind in enumerate(self._kinds) if kind != "single"}
        self._build_joint_patterns()

    def _timeline(self) -> None:
        """The phases' starts, durations and kinds: the gait's, except that a single support whose swing foot met
        the ground early (`touch_down`) ends then and the double support (or the stop shift) after it begins then."""
        g = self.gait
        n_single = len(self.plan) - 2
        ts, td, T = g.single_support_time, g.double_support_time, g.step_duration
        first_ss = self.t0 + g.start_time
        early = self._touch_downs
        starts, durations, kinds, single_of_phase = [self.t0], [g.start_time], ["start"], [-1]
        for i in range(n_single):
            t0 = first_ss + i * T
            if i > 0:
                start = early.get(i - 1, t0 - td)
                starts.append(start)
                durations.append(t0 - start if i - 1 in early else td)
                kinds.append("double")
                single_of_phase.append(-1)
            starts.append(t0)
            durations.append(early[i] - t0 if i in early else ts)
            kinds.append("single")
            single_of_phase.append(i)
        stop = first_ss + (n_single - 1) * T + ts
        starts.append(early.get(n_single - 1, stop))
        durations.append(g.stop_time + stop - starts[-1] if n_single - 1 in early else g.stop_time)
        kinds.append("stop")
        single_of_phase.append(-1)
        self._starts, self._durations, self._kinds = starts, durations, kinds
        self._single_of_phase = single_of_phase

    def _single_start(self, i: int) -> float:
        return self._starts[self._single_of_phase.index(i)]

    def _blend(self, k: int) -> Quintic:
        """The COG of double-support phase k (a shift or between single supports) as a quintic."""
        g = self.gait
        fs = self.plan.footsteps
        kinds, starts, durations, single_of_phase = self._kinds, self._starts, self._durations, self._single_of_phase
        kind = kinds[k]

        def rest_between(a: Footstep, b: Footstep) -> BoundaryState:
            mid = 0.5 * (a.position + b.position)
            mid[2] = max(a.position[2], b.position[2]) + g.z_cog
            return BoundaryState(mid)

        i_next = single_of_phase[k + 1] if k + 1 < len(kinds) else -1
        i_prev = single_of_phase[k - 1] if k > 0 else -1
        # The start and stop shifts also match the LIPM acceleration of the first / last single support
        # (continuous ZMP from standing and back). Between single supports the blend runs at the constant
        # acceleration that joins the two velocities (the paper's constant velocity when the gait is
        # periodic; on curves it spreads the velocity change over the whole double support).
        if kind == "start":
            begin = rest_between(fs[0], fs[1])
            p, v, acc, _ = self._singles[i_next].cog(starts[k + 1])
            end = BoundaryState(p, v, acc)
        elif kind == "stop":
            p, v, acc, _ = self._singles[i_prev].cog(starts[k])
            begin = BoundaryState(p, v, acc)
            end = rest_between(fs[-2], fs[-1])
        else:
            p0, v0, _, _ = self._singles[i_prev].cog(starts[k])
            p1, v1, _, _ = self._singles[i_next].cog(starts[k + 1])
            mean_acc = (v1 - v0) / durations[k]
            begin, end = BoundaryState(p0, v0, mean_acc), BoundaryState(p1, v1, mean_acc)
        return Quintic(starts[k], durations[k], begin, end)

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


def _same_cog(a: _Single, b: _Single, tol: float = 2e-4) -> bool:
    """Two plans of one single support on the same foot whose COG (eq. 7 constants, in that foot's frame) agree
    within ``tol`` [m]."""
    return np.array_equal(a.stance.position, b.stance.position) and all(
        abs(getattr(x, c) - getattr(y, c)) < tol
        for x, y in ((a.frontal, b.frontal), (a.lateral, b.lateral))
        for c in ("c1", "c2", "zmp0")
    )


def _still(step: Footstep) -> FootReference:
    zero = np.zeros(3)
    return FootReference(step.position.copy(), zero, zero.copy(), step.yaw, 0.0, 0.0)


@dataclass(frozen=True)
class _SwingFoot:
    """Swing foot: quintics in x, y and yaw over the single support; z up to the apex and down again. A redirected
    swing (`redirected`) keeps its horizontal motion up to the redirection in ``earlier``."""

    xy: Quintic
    yaw: Quintic
    up: Quintic
    down: Quintic
    earlier: _SwingFoot | None = None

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

    def redirected(self, t: float, landing: Footstep) -> _SwingFoot:
        """The same swing from its horizontal state at t on to ``landing`` at the planned touch-down (height and
        yaw profile unchanged: the clearance of `between` stays)."""
        xy = _towards(self.xy, t, self.xy.t1, BoundaryState(landing.position[:2].copy()))
        return replace(self, xy=xy, earlier=self)

    def landed(self, t: float, t1: float, landing: Footstep) -> _SwingFoot:
        """The same swing from its state at t to rest on ``landing`` at t1 [s] (`ReferenceGenerator.touch_down`):
        x, y, yaw and height each one quintic."""
        height = self.up if t < self.down.t0 else self.down
        z = _towards(height, t, t1, BoundaryState(float(landing.position[2])))
        xy = _towards(self.xy, t, t1, BoundaryState(landing.position[:2].copy()))
        return _SwingFoot(xy, _towards(self.yaw, t, t1, BoundaryState(landing.yaw)), z, z, earlier=self)

    def evaluate(self, t: float) -> FootReference:
        if self.earlier is not None and t < self.xy.t0:
            return self.earlier.evaluate(t)
        p, v, acc = self.xy.evaluate(t)
        pz, vz, az = (self.up if t < self.down.t0 else self.down).evaluate(t)
        y, yv, ya = self.yaw.evaluate(t)
        return FootReference(_with_z(p, pz), _with_z(v, vz), _with_z(acc, az), float(y), float(yv), float(ya))


def _towards(q: Quintic, t: float, t1: float, end: BoundaryState) -> Quintic:
    """A quintic from ``q``'s state at t to ``end``, reached at t1 [s] (at once where t1 is not after t)."""
    p, v, a = q.evaluate(t)
    return Quintic(t, max(t1 - t, 1e-6), BoundaryState(p, v, a), end)


def _with_z(xy: np.ndarray, z: float) -> np.ndarray:
    """(x, y, z) [m, m/s or m/s²] from a horizontal vector and its vertical part."""
    out = np.empty(3)
    out[:2] = xy
    out[2] = z
    return out
