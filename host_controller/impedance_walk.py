"""The impedance controller of section III-E: trajectory adaptation in three layers (Fig. 7).

1. reference trajectories of the controlled variables x_ref (section III-B, :mod:`reference_trajectory`);
2. their adaptation by the ankle cascade of Fig. 10 (:mod:`ankle_impedance`, gains by pole placement on the
   linearised pendulum of eq. 15–17, :mod:`impedance_gains`) and the mapping to joint space by inverse kinematics
   on the host's own model (:mod:`inverse_kinematics`);
3. the joint PD loops with friction observers on the boards (K1, K2), which get position and velocity setpoints.

With ``gait.step_adjustment`` the next landing is re-planned every host cycle from the capture point the host
measures (:mod:`capture_point`), and the references after it from the new footsteps (eq. 6–7); a swing foot that
meets the ground well before its planned touch-down lands where it is (`_take_early_touch_down`), and in the
double support the feet carry the load as the reference ZMP shares it (:mod:`load_share`).

For fast gaits: ``gait.multibody_zmp`` corrects the COG reference of eq. 6–7 for the legs' own dynamics, which the
lumped-mass model leaves out (:mod:`multibody_zmp`); ``gait.hold_swing`` keeps the swing foot on its path where the
stance leg is not where the inverse kinematics put it (`_hold_swing`; the shipped walks with the step adjustment
use it too: without it, on a plant that is not the host's model, swing feet met the ground early and short).
``gait.heading_hold`` turns the footsteps against the heading the robot loses to its feet turning on the ground
(`_hold_heading`, :mod:`heading`).

At start the robot is brought from the pose it stands in to the gait's standing pose with a fifth-order blend
over ``settle_s``; the gait (which itself starts and ends standing) follows.
"""

from __future__ import annotations

import math

import numpy as np

from canbus.protocol import ControlMode
from host_controller.ankle_impedance import AnkleImpedanceController
from host_controller.capture_point import CapturePointStepper, StepAdjustment, TiltCapturePointEstimate
from host_controller.gait_parameters import GaitParameters
from host_controller.heading import HeadingEstimate
from host_controller.host import JointSetpoints
from host_controller.impedance_gains import CascadeGains, DesiredPoles, PendulumModel, design_cascade_gains
from host_controller.inverse_dynamics import InverseDynamics
from host_controller.inverse_kinematics import IkSolution, InverseKinematics
from host_controller.load_share import FootForceDifference
from host_controller.multibody_zmp import MultibodyCogCorrection
from host_controller.quintic import BoundaryState, Quintic
from host_controller.reference_trajectory import ReferenceGenerator, ReferenceState, SupportPhase
from host_controller.robot_model import JOINT_NAMES
from host_controller.robot_state import RobotState

# Rotational contact stiffness C_F [N·m/rad] of the feet (the plant model's sole pads, eq. 15): about x (roll)
# and y (pitch). The host's own model of the robot; see bench/plant/johnnie.xml's header for the derivation.
CONTACT_STIFFNESS = {"roll": 34_560.0, "pitch": 138_240.0}
# Placed poles per direction (impedance_gains.DesiredPoles): posture 1.5 Hz, ζ 0.7 in both; the torque loop
# near the body's rocking on the contact (5 Hz lateral, 10 Hz sagittal), 12 Hz ζ 0.5 / 15 Hz ζ 0.3 — the
# slowest torque pairs for which a restoring solution exists.
DESIRED_POLES = {"roll": DesiredPoles(1.5, 0.7, 12.0, 0.5), "pitch": DesiredPoles(1.5, 0.7, 15.0, 0.3)}
# An early touch-down (`_take_early_touch_down`): the swing foot's F/T sensor carries more than TOUCH_DOWN_FZ [N]
# (a quarter of the robot's weight; the sensors' noise is 0.3 N) after the swing's apex, more than
# TOUCH_DOWN_EARLY_S [s] before the planned touch-down (in the undisturbed `walk` 8 of the 21 swing feet carry
# 100 N 11–67 ms early: the plan takes that as it is); its reference comes to rest where the foot is within
# TOUCH_DOWN_SETTLE_S [s].
TOUCH_DOWN_FZ = 100.0
TOUCH_DOWN_EARLY_S = 0.1
TOUCH_DOWN_SETTLE_S = 0.01
# The heading hold (`_hold_heading`): at the start of each single support the footsteps after its landing turn by
# what the robot has turned off its plan, once that exceeds HEADING_DEADBAND [rad] (0.25°, chosen, not tuned), by
# at most HEADING_MAX_TURN [rad] per step (1°; the robot turned by up to 1.3° in one step, and `curve` turns 15°).
HEADING_DEADBAND = math.radians(0.25)
HEADING_MAX_TURN = math.radians(1.0)
_INDEX = {name: i for i, name in enumerate(JOINT_NAMES)}
_FEET = {"l": SupportPhase.LEFT, "r": SupportPhase.RIGHT}
#: Per foot: its support phase and its two ankle loops (roll from the lateral, pitch from the sagittal), each as
#: ((foot, axis), the ankle joint's index).
_ANKLE_LOOPS = tuple(
    (foot, phase, tuple(((foot, axis), _INDEX[f"ankle_{axis}_{foot}"]) for axis in ("roll", "pitch")))
    for foot, phase in _FEET.items()
)


class ImpedanceWalkController:
    """Walks the gait ``gait`` with ankle impedance control (``impedance=False``: pure trajectory playback)."""

    mode = ControlMode.POSITION
    walks = True

    def __init__(
        self,
        gait: GaitParameters,
        settle_s: float = 1.0,
        impedance: bool = True,
        cycle_s: float = 0.002,
        feed_forward: bool = True,
    ) -> None:
        self.gait = gait
        self.settle_s = settle_s
        self.impedance = impedance
        self.feed_forward = feed_forward
        self.cycle_s = cycle_s
        self.ik = InverseKinematics()
        stand = self.ik.stand(gait)
        self.stand_q = stand.q.copy()
        self.dynamics = InverseDynamics()
        nv = self.dynamics.model.nv
        self.stand_tau = self.dynamics.torques(stand.qpos, np.zeros(nv), np.zeros(nv), True, True)
        self._last_qvel: np.ndarray | None = None
        self.reference = ReferenceGenerator(gait)
        mass = self.ik.robot.mass
        self.gains = {
            axis: design_cascade_gains(
                PendulumModel.from_mass(mass, gait.z_cog, stiffness, include_gravity=True),
                desired=DESIRED_POLES[axis],
            )
            for axis, stiffness in CONTACT_STIFFNESS.items()
        }
        lengths = {"roll": gait.foot.width_y, "pitch": gait.foot.length_x}  # eq. 4: T_x by l_y, T_y by l_x
        self.ankles = {
            (foot, axis): AnkleImpedanceController(self.gains[axis], lengths[axis])
            for foot in _FEET
            for axis in lengths
        }
        self._t0_ns = 0
        self._blend: list[Quintic] = []
        self._ramp = Quintic(0.0, settle_s, BoundaryState(0.0), BoundaryState(1.0))  # feed-forward 0 → 1
        self.adaptation = {key: 0.0 for key in self.ankles}
        self.nominal_plan = self.reference.plan
        self.stepper = CapturePointStepper(gait) if gait.step_adjustment else None
        self.load_share = FootForceDifference(cycle_s)  # with the step adjustment (:mod:`load_share`)
        self.capture_error = TiltCapturePointEstimate(gait.z_cog, cycle_s)
        self.last_adjustment: StepAdjustment | None = None
        self.adjustments = 0  # landings moved (re-plans of the reference)
        self.early_touch_downs = 0  # swing feet that met the ground early and landed where they were
        self.cog_correction = MultibodyCogCorrection(self.reference, gait, cycle_s) if gait.multibody_zmp else None
        self.heading = HeadingEstimate(cycle_s) if gait.heading_hold else None
        self.heading_turned = 0.0  # the footsteps' turn by the heading hold so far [rad]
        self._heading_single = -1  # the single support the heading hold last looked at (it turns at a new one)

    def start(self, t_ns: int, state: RobotState) -> None:
        self._t0_ns = t_ns
        self._blend = [
            Quintic(0.0, self.settle_s, BoundaryState(float(a)), BoundaryState(float(b)))
            for a, b in zip(state.q, self.stand_q, strict=True)
        ]

    @property
    def gait_start_ns(self) -> int:
        """When the gait (its start shift) begins, after the blend into the standing pose [ns]."""
        return self._t0_ns + round(self.settle_s * 1e9)

    @property
    def finished(self) -> bool:
        return False  # the host keeps standing after the gait; see `gait_done`

    def footsteps_record(self) -> dict | None:
        """The footstep plan for the log when it is new or was re-planned since the last call, else None."""
        return self.reference.plan_record_if_new()

    def reference_record(self) -> dict | None:
        """The last cycle's references for the log (``/host/reference``): COG, ZMP, feet, support phase."""
        ref = getattr(self, "last_reference", None)
        return None if ref is None else ref.record()

    def gait_done(self, t_ns: int) -> bool:
        return (t_ns - self._t0_ns) / 1e9 > self.settle_s + self.reference.end_time

    def setpoints(self, t_ns: int, state: RobotState) -> JointSetpoints:
        t = (t_ns - self._t0_ns) / 1e9
        if t < self.settle_s:
            samples = [blend.evaluate(t) for blend in self._blend]
            q = np.array([s[0] for s in samples])
            qd = np.array([s[1] for s in samples])
            ramp = self._ramp.evaluate(t)[0]
            tau = ramp * self.stand_tau if self.feed_forward else np.zeros_like(q)
            if self.heading is not None:
                self.heading.stand(t, float(state.orientation[2]))
            return JointSetpoints(q, qd, tau)
        t_gait = min(t - self.settle_s, self.reference.end_time)
        if self.stepper is not None:
            self._adjust_landing(t_gait, state)
        ref = self.reference.sample(t_gait)
        if self.cog_correction is not None:
            ref = self.cog_correction.apply(ref)
        if self.stepper is not None:
            ref = self._keep_clearance(ref)
            ref = self.load_share.apply(ref, state.feet["l"].fz, state.feet["r"].fz)
        self.last_reference = ref
        solution = self.ik.solve_reference(ref, dt=self.cycle_s)
        q, qd = solution.q.copy(), solution.qd.copy()
        tau = self._feed_forward(solution, ref) if self.feed_forward else np.zeros_like(q)
        if self.impedance:
            self._adapt(q, ref, state)
            if self.gait.hold_swing:
                self._hold_swing(q, solution.q, ref, state)
        return JointSetpoints(q, qd, tau)

    def _adjust_landing(self, t: float, state: RobotState) -> None:
        """Capture-point step adjustment (:mod:`capture_point`): while the swing may still be redirected, the
        landing of the current single support goes where the measured capture-point error says; moves under
        1 cm are left out. The phases after the landing are re-planned one single support per cycle (a median
        0.3 ms on this project's 2-core machines; all of them in one cycle take about 1.5 ms, more than the cycle's
        0.8 ms slot)."""
        error = self.capture_error.update(state.orientation, state.rate)
        self.reference.replan_step()  # at most one single support of a re-plan per cycle
        i = self.reference.single_support_at(t)
        if self.heading is not None:
            self._hold_heading(t, i, state)
        if i is None:
            return
        t0 = self.reference.single_support_start(i)
        t1 = self.reference.single_support_end(i)
        if self._take_early_touch_down(t, i, t0, t1, state):
            return
        if t - t0 > self.stepper.limits.latest_share * (t1 - t0):
            return
        steps, nominal = self.reference.plan.footsteps, self.nominal_plan.footsteps
        adjustment = self.stepper.adjust(steps[i + 1], nominal[i + 2], error, t1 - t, closing=i + 3 == len(nominal))
        self.last_adjustment = adjustment
        if float(np.hypot(*(adjustment.landing - steps[i + 2].position[:2]))) > 0.01:
            self.reference.move_landing(t, adjustment.landing, defer=True)
            self.adjustments += 1

    def _hold_heading(self, t: float, i: int | None, state: RobotState) -> None:
        """The heading hold (:mod:`heading`): the gyro bias from the yaw up to the first single support (the blend
        into the standing pose and the start shift, in which the robot does not turn), then at the first cycle of
        each single support i the footsteps after its landing turned against the slip, so that the walk goes on in
        the planned direction in the world."""
        yaw = float(state.orientation[2])
        if t < self.reference.single_support_start(0):
            self.heading.stand(t + self.settle_s, yaw)
            return
        self.heading.walk(t + self.settle_s, yaw, float(self.last_reference.upper_body_rotation[2]))
        if i is None or i == self._heading_single:
            return
        self._heading_single = i
        wanted = -self.heading.slip - self.heading_turned
        if abs(wanted) < HEADING_DEADBAND or i + 3 >= len(self.reference.plan):
            return
        angle = max(-HEADING_MAX_TURN, min(HEADING_MAX_TURN, wanted))
        pivot = self.reference.plan.footsteps[i + 2].position
        self.nominal_plan = self.nominal_plan.turned(i + 3, pivot, angle)
        self.reference.turn_remaining(t, angle, defer=True)
        self.heading_turned += angle

    def _take_early_touch_down(self, t: float, i: int, t0: float, t1: float, state: RobotState) -> bool:
        """A swing foot that meets the ground early (the constants above) lands where it is: the support switches
        now and the plan goes on from the foot's measured landing (`ReferenceGenerator.touch_down`). Without it the
        reference carries the foot on over the ground to its planned landing: a push that leans the robot towards
        the swing foot lowers it, and the foot, held by friction 0.2 s early and 0.28 m short, pushes the robot
        back ("A backward push, followed" in the README). The landing is the swing sole's offset from the stance
        sole by forward kinematics of the encoders, tilted by the orientation sensor."""
        if t - t0 < 0.5 * (t1 - t0) or t1 - t <= TOUCH_DOWN_EARLY_S:
            return False
        stance = self.reference.plan.footsteps[i + 1]
        side = 0 if stance.side == "left" else 1
        if state.feet["rl"[side]].fz <= TOUCH_DOWN_FZ:
            return False
        roll, pitch = state.orientation.tolist()[:2]
        offset = self.ik.sole_offset(state.q, (roll, pitch), stance.yaw, side)
        moved = self.reference.touch_down(t, stance.position[:2] + offset[:2], TOUCH_DOWN_SETTLE_S, defer=True)
        self.nominal_plan = self.nominal_plan.shifted(i + 3, moved)  # the later landings the adjustment starts from
        self.early_touch_downs += 1
        return True

    def _keep_clearance(self, ref: ReferenceState) -> ReferenceState:
        """The swing foot raised by what the measured lean lowers it (``swing_drop``; never lowered): a push
        towards the swing side rolls the robot onto it, and a swing foot planned 3 cm above the ground would
        land early and short."""
        i = self.reference.single_support_at(ref.t)
        swing = ref.swing_foot
        if i is None or swing is None:
            return ref
        drop = self.capture_error.swing_drop(self.reference.plan.footsteps[i + 1], swing.position[:2])
        if drop <= 0.0:
            return ref
        raised = swing.raised(drop)
        if ref.support is SupportPhase.LEFT:
            return ref.with_feet(right=raised)
        return ref.with_feet(left=raised)

    def _feed_forward(self, solution: IkSolution, ref: ReferenceState) -> np.ndarray:
        """Inverse dynamics of the IK motion (q̈ by differencing q̇ over the host cycle) with the planned support."""
        qvel = solution.qvel
        qacc = np.zeros_like(qvel) if self._last_qvel is None else (qvel - self._last_qvel) / self.cycle_s
        self._last_qvel = qvel
        left = ref.support in (SupportPhase.LEFT, SupportPhase.DOUBLE)
        right = ref.support in (SupportPhase.RIGHT, SupportPhase.DOUBLE)
        return self.dynamics.torques(solution.qpos, qvel, qacc, left, right)

    def _adapt(self, q: np.ndarray, ref: ReferenceState, state: RobotState) -> None:
        """Fig. 10 on every loaded support foot: ankle roll from the lateral, ankle pitch from the sagittal loop.

        The torque deviation is taken from the planned torque of the reference ZMP (single support; zero in
        double support, where the ZMP moves by the load share between the feet)."""
        # Python floats: the same IEEE arithmetic as on numpy scalars, without numpy's per-operation cost.
        roll, pitch = state.orientation.tolist()[:2]
        rate_x, rate_y = state.rate.tolist()[:2]
        support = ref.support
        for foot, phase, joints in _ANKLE_LOOPS:
            wrench = state.feet[foot]
            fz = wrench.fz
            if not (support in (phase, SupportPhase.DOUBLE) and wrench.loaded):  # a loaded support foot only
                for key, _ in joints:
                    self.ankles[key].reset()
                    self.adaptation[key] = 0.0
                continue
            planned = _planned_torque(ref, foot, fz) if support is phase else (0.0, 0.0)
            t_x, t_y = wrench.torque.tolist()[:2]
            for (key, joint), angle, rate, torque, reference in zip(
                joints, (roll, pitch), (rate_x, rate_y), (t_x, t_y), planned, strict=True
            ):
                delta = self.ankles[key].update(angle, rate, torque, fz, self.cycle_s, reference)
                self.adaptation[key] = delta
                q[joint] += delta

    def _hold_swing(self, q: np.ndarray, planned: np.ndarray, ref: ReferenceState, state: RobotState) -> None:
        """The swing foot kept on its reference path where the stance leg is not where the inverse kinematics put it.

        The stance leg's joints differ from the solution ``planned`` by the ankle adaptation of Fig. 10 and by what
        the joint loops do not follow under the stride's load; either turns the whole robot about the stance sole,
        and the swing foot with it. At 1.0 m/s the stance leg's errors (ankle 0.9°, knee 0.4°, hip 0.3° late in
        the single support) pitched the robot 1.5° forward: the swing foot, 0.45 m ahead and 1–2 cm above the
        ground, came 7 mm lower with its toe 1.7° down, struck the ground 0.1 s early and landed 12 cm short.
        So the swing leg's joints take the opposite turn of the measured one (encoders, 0.8 ms old;
        `InverseKinematics.hold_swing_sole`): the stance leg's deviation moves the body, not the landing."""
        if ref.support is SupportPhase.DOUBLE:
            return
        stance = 0 if ref.support is SupportPhase.LEFT else 1
        legs = slice(6 * stance, 6 * stance + 6)
        deviation = state.q[legs] - planned[legs]
        rotations = list(zip(range(6 * stance, 6 * stance + 6), deviation.tolist(), strict=True))
        swing = 1 - stance
        q[6 * swing : 6 * swing + 6] += self.ik.hold_swing_sole(stance, rotations)

    @staticmethod
    def gain_table(gains: dict[str, CascadeGains]) -> dict[str, dict[str, float]]:
        names = ("k1", "k2", "k4", "k5", "k6", "k7")
        return {axis: {k: float(getattr(g, k)) for k in names} for axis, g in gains.items()}


def _planned_torque(ref: ReferenceState, foot: str, normal_force: float) -> tuple[float, float]:
    """(T_x, T_y) about the sole centre in the sole frame [N·m] that put the foot's ZMP at the reference ZMP:
    T_x = r_y·F_z, T_y = −r_x·F_z for the ZMP offset r from the sole centre."""
    sole = ref.left_foot if foot == "l" else ref.right_foot
    offset = ref.zmp - sole.position[:2]
    c, s = np.cos(sole.yaw), np.sin(sole.yaw)
    r_x, r_y = c * offset[0] + s * offset[1], -s * offset[0] + c * offset[1]
    return float(r_y * normal_force), float(-r_x * normal_force)
