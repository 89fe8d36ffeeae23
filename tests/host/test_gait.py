import dataclasses
import itertools
import math

import numpy as np
import pytest
from scipy.spatial import Delaunay

from host_controller import reference_trajectory
from host_controller.footstep_plan import Footstep, plan_footsteps
from host_controller.gait_parameters import GaitParameters
from host_controller.reference_trajectory import ReferenceGenerator, SupportPhase

DT = 0.002


def _corners(step: Footstep, lx: float, ly: float) -> np.ndarray:
    h, lat = step.heading_axis(), step.lateral_axis()
    c = step.position[:2]
    return np.array([c + sx * lx / 2 * h + sy * ly / 2 * lat for sx in (-1, 1) for sy in (-1, 1)])


def _walk(gait: GaitParameters, **kw) -> tuple[ReferenceGenerator, list]:
    gen = ReferenceGenerator(gait, plan_footsteps(gait, **kw) if kw else None)
    return gen, [gen.sample(t) for t in np.arange(0.0, gen.end_time + 0.1, DT)]


def test_footstep_plan_walks_a_90_degree_curve() -> None:
    gait = GaitParameters(n_steps=6, turn_per_step=math.pi / 12, step_length=0.3, speed=0.3)
    plan = plan_footsteps(gait)
    yaws = [s.yaw for s in plan.footsteps]
    assert yaws[-1] == pytest.approx(math.pi / 2)
    assert np.all(np.diff(yaws) >= 0)
    sides = [s.side for s in plan.footsteps]
    assert all(a != b for a, b in itertools.pairwise(sides))
    # Feet stay step_width apart across the walking line, inner (left) steps are shorter than outer ones.
    last_two = plan.footsteps[-2:]
    assert np.linalg.norm(last_two[0].position - last_two[1].position) == pytest.approx(gait.step_width)
    left = [s.position[:2] for s in plan.footsteps[2:-1] if s.side == "left"]
    right = [s.position[:2] for s in plan.footsteps[2:-1] if s.side == "right"]
    assert np.mean(np.linalg.norm(np.diff(left, axis=0), axis=1)) < np.mean(
        np.linalg.norm(np.diff(right, axis=0), axis=1)
    )


def test_footstep_plan_ground_heights_and_swing_clearance() -> None:
    heights = (0.0, 0.03, 0.03, 0.06, 0.02)
    gait = GaitParameters(n_steps=5, ground_heights=heights, speed=0.4, step_length=0.3)
    gen, states = _walk(gait)
    z = [s.position[2] for s in gen.plan.footsteps]
    assert z[:2] == [0.0, 0.0]
    assert z[2:] == [*heights, heights[-1]]
    for st in states:
        swing = st.swing_foot
        if st.support is not SupportPhase.DOUBLE:
            stance = st.left_foot if st.support is SupportPhase.LEFT else st.right_foot
            assert st.cog_position[2] == pytest.approx(stance.position[2] + gait.z_cog)
        if swing is not None and 0.4 < st.phase_time / st.phase_duration < 0.6:
            assert swing.position[2] >= min(z[2:]) + 0.5 * gait.foot_lift


@pytest.mark.parametrize(
    "gait",
    [
        GaitParameters(n_steps=6),
        GaitParameters(n_steps=6, lateral_zmp="inner_edge"),
        GaitParameters(n_steps=8, turn_per_step=math.pi / 16, speed=0.4, step_length=0.3),
    ],
    ids=["paper-fast", "inner-edge", "curve"],
)
def test_reference_is_continuous_and_zmp_inside_support(gait: GaitParameters) -> None:
    gen, states = _walk(gait)
    foot = gait.foot
    pos = np.array([s.cog_position for s in states])
    vel = np.array([s.cog_velocity for s in states])
    assert np.max(np.linalg.norm(np.diff(pos, axis=0), axis=1)) < 1.1 * DT * np.max(np.linalg.norm(vel, axis=1))
    assert np.max(np.linalg.norm(np.diff(vel, axis=0), axis=1)) < 0.02
    for side in ("left_foot", "right_foot"):
        p = np.array([getattr(s, side).position for s in states])
        assert np.max(np.linalg.norm(np.diff(p, axis=0), axis=1)) < 0.01
    fs = gen.plan.footsteps
    hulls: dict[tuple, Delaunay] = {}  # both feet stand still through a double support: one hull each
    for st in states:
        lf, rf = st.left_foot, st.right_foot
        if st.support is SupportPhase.DOUBLE:
            key = (*lf.position, lf.yaw, *rf.position, rf.yaw)
            if key not in hulls:
                hulls[key] = Delaunay(np.vstack([_corners(_as_step(lf), foot.length_x, foot.width_y),
                                                 _corners(_as_step(rf), foot.length_x, foot.width_y)]))  # fmt: skip
            assert hulls[key].find_simplex(st.zmp, tol=1e-9) >= 0, st.t
        else:
            stance = _as_step(lf if st.support is SupportPhase.LEFT else rf)
            rel = st.zmp - stance.position[:2]
            assert abs(rel @ stance.heading_axis()) <= foot.length_x / 2 - gait.zmp_margin + 1e-9
            assert abs(rel @ stance.lateral_axis()) <= foot.width_y / 2 + 1e-9
    # Ends at rest, in the middle of the last two footsteps.
    assert np.linalg.norm(states[-1].cog_velocity) < 1e-9
    np.testing.assert_allclose(states[-1].cog_position[:2], 0.5 * (fs[-1].position + fs[-2].position)[:2])


def _as_step(f) -> Footstep:
    return Footstep("left", f.position, f.yaw)


def test_reference_cog_follows_eq6_in_single_support() -> None:
    gait = GaitParameters(n_steps=4)
    _, states = _walk(gait)
    g_over_z = 9.81 / gait.z_cog
    for st in states:
        if st.support is not SupportPhase.DOUBLE:
            np.testing.assert_allclose(st.cog_acceleration[:2], g_over_z * (st.cog_position[:2] - st.zmp), atol=1e-9)


def test_steady_state_speed_matches_command() -> None:
    gait = GaitParameters(n_steps=20)
    gen, _ = _walk(gait)
    t_a, t_b = gen.single_support_start(5), gen.single_support_start(15)
    dx = gen.sample(t_b).cog_position[0] - gen.sample(t_a).cog_position[0]
    assert dx / (t_b - t_a) == pytest.approx(gait.speed, rel=1e-9)


def test_shift_remaining_keeps_current_phase_and_moves_the_rest() -> None:
    gait = GaitParameters(n_steps=8)
    gen = ReferenceGenerator(gait)
    t = gen.single_support_start(3) + 0.1
    before = [gen.sample(t + k * DT) for k in range(int(0.5 / DT))]
    old_last = gen.plan.footsteps[-1].position.copy()
    first = gen.shift_remaining(t, (0.0, 0.05))
    after = [gen.sample(s.t) for s in before]
    end_of_phase = before[0].t - before[0].phase_time + before[0].phase_duration
    for b, a in zip(before, after, strict=True):
        if b.t <= end_of_phase:
            np.testing.assert_allclose(a.cog_position, b.cog_position, atol=1e-12)
            np.testing.assert_allclose(a.left_foot.position, b.left_foot.position, atol=1e-12)
    np.testing.assert_allclose(gen.plan.footsteps[-1].position, old_last + np.array([0, 0.05, 0]))
    assert first == 3 + 3


@pytest.mark.parametrize(
    "gait",
    [GaitParameters(n_steps=6), GaitParameters(n_steps=8, turn_per_step=math.pi / 16, speed=0.4, step_length=0.3)],
    ids=["straight", "curve"],
)
def test_double_supports_between_steps_run_at_constant_acceleration(gait: GaitParameters) -> None:
    """The paper's constant-velocity double support, also right after the first and right before the last
    single support (start and stop reach the periodic state); on curves a constant acceleration."""
    gen, states = _walk(gait)
    kinds = gen._kinds
    inner = [s for s in states if kinds[s.phase_index] == "double"]
    assert {s.phase_index for s in inner} >= {2, len(kinds) - 3}
    for phase in {s.phase_index for s in inner}:
        acc = np.array([s.cog_acceleration for s in inner if s.phase_index == phase])
        np.testing.assert_allclose(acc, np.broadcast_to(acc[0], acc.shape), atol=1e-6)
        if gait.turn_per_step == 0.0:
            np.testing.assert_allclose(acc, 0.0, atol=1e-9)


@pytest.mark.parametrize("moved", [False, True], ids=["planned", "moved-landing"])
def test_each_inner_single_support_starts_where_the_double_support_before_it_arrives(moved: bool) -> None:
    """The condition `_single` solves for the COG at the start of single support i: the double support from
    single support i − 1 runs at the constant acceleration that joins the two velocities, so it arrives at
    p(t0) = p_end + T_d·(v_end + v(t0))/2; on a curve, also after a moved landing."""
    gait = GaitParameters(n_steps=8, turn_per_step=math.pi / 16, speed=0.4, step_length=0.3)
    gen = ReferenceGenerator(gait)
    if moved:
        t = gen.single_support_start(3) + 0.1
        gen.move_landing(t, gen.plan.footsteps[5].position[:2] + np.array([-0.04, 0.06]))
    td = gait.double_support_time
    n_single = len(gen.plan) - 2
    for i in range(1, n_single - 1):
        end = gen.sample(gen.single_support_end(i - 1))
        start = gen.sample(gen.single_support_start(i))
        arrival = end.cog_position[:2] + 0.5 * td * (end.cog_velocity[:2] + start.cog_velocity[:2])
        np.testing.assert_allclose(start.cog_position[:2], arrival, rtol=0, atol=1e-12, err_msg=f"single {i}")


def test_a_reference_with_other_feet_equals_dataclasses_replace_and_leaves_the_original() -> None:
    ref = ReferenceGenerator(GaitParameters(n_steps=2)).sample(1.5)
    raised = ref.left_foot.raised(0.01)
    assert raised.position.tolist() == [*ref.left_foot.position[:2], ref.left_foot.position[2] + 0.01]
    assert raised.velocity is ref.left_foot.velocity and raised.yaw == ref.left_foot.yaw
    changed = ref.with_feet(left=raised)
    expected = dataclasses.replace(ref, left_foot=raised)
    for name in (f.name for f in dataclasses.fields(ref)):
        assert getattr(changed, name) is getattr(expected, name), name
    assert ref.left_foot is not raised and changed.right_foot is ref.right_foot
    both = ref.with_feet(raised, raised)
    assert both.left_foot is raised and both.right_foot is raised and both.swing_foot is raised
    assert ref.with_feet().left_foot is ref.left_foot and ref.with_feet().right_foot is ref.right_foot
    with pytest.raises(TypeError, match="no field"):
        reference_trajectory._changed(ref, left_fot=raised)
