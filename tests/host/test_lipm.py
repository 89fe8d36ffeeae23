import math

import numpy as np
import pytest

from host_controller.lipm import (
    LipmSegment,
    frontal_periodic,
    lateral_sway_boundary,
    lateral_sway_segment,
    lipm_constant,
)

Z_COG = 0.8
A = lipm_constant(Z_COG)
G = 9.81


def _check_eq6(seg: LipmSegment) -> None:
    """Numerically differentiate the position twice and compare with eq. 6."""
    h = 1e-4
    for t in np.linspace(seg.t0 + 0.01, seg.t0 + seg.duration - 0.01, 15):
        y_m, y_0, y_p = (seg.evaluate(t + s)[0] for s in (-h, 0.0, h))
        zmp = seg.evaluate(t)[3]
        acc = (y_p - 2 * y_0 + y_m) / h**2
        assert acc == pytest.approx(G / Z_COG * (y_0 - zmp), abs=1e-4)


@pytest.mark.parametrize(("d", "t_ss", "t_ds"), [(0.09, 0.66, 0.165), (0.03, 0.8, 0.2), (0.09, 0.5, 0.0)])
def test_lateral_sway_satisfies_eq6_and_eq7_boundary_conditions(d: float, t_ss: float, t_ds: float) -> None:
    seg = lateral_sway_segment(2.0, d, A, t_ss, t_ds)
    _check_eq6(seg)
    y0, v0, _, _ = seg.evaluate(2.0)
    y1, v1, _, _ = seg.evaluate(2.0 + t_ss)
    assert y0 == pytest.approx(y1, abs=1e-12)
    assert v0 == pytest.approx(-v1, abs=1e-12)
    # Constant-velocity double support from +y_b to -y_b matches the single-support end velocity.
    y_b = lateral_sway_boundary(d, A, t_ss, t_ds)
    assert y0 == pytest.approx(y_b)
    if t_ds > 0:
        assert v1 == pytest.approx(-2 * y_b / t_ds)
    assert 0.0 <= y_b < d


def test_lateral_sway_stays_between_walking_line_and_zmp() -> None:
    seg = lateral_sway_segment(0.0, 0.09, A, 0.66, 0.165)
    ys = [seg.evaluate(t)[0] for t in np.linspace(0.0, 0.66, 50)]
    assert min(ys) > 0.0
    assert max(ys) < 0.09


def test_frontal_periodic_step_covers_step_length() -> None:
    L, e, t_ss, t_ds = 0.55, 0.1, 0.66, 0.165
    fp = frontal_periodic(L, e, A, t_ss, t_ds)
    seg = LipmSegment.through(0.0, t_ss, A, -fp.travel / 2, fp.travel / 2, -e, e)
    _check_eq6(seg)
    x0, v0, _, z0 = seg.evaluate(0.0)
    x1, v1, _, z1 = seg.evaluate(t_ss)
    assert (z0, z1) == (pytest.approx(-e), pytest.approx(e))
    assert v0 == pytest.approx(v1)
    assert v0 == pytest.approx(fp.double_support_speed)
    assert (x1 - x0) + fp.double_support_speed * t_ds == pytest.approx(L)
    # COG over the foot at mid-stance, velocity stays positive.
    assert seg.evaluate(t_ss / 2)[0] == pytest.approx(0.0, abs=1e-12)
    assert min(seg.evaluate(t)[1] for t in np.linspace(0, t_ss, 30)) > 0.0


def test_frontal_constant_velocity_when_zmp_keeps_up() -> None:
    t_ss, t_ds, v = 0.6, 0.2, 0.15
    L = v * (t_ss + t_ds)
    e = v * t_ss / 2
    fp = frontal_periodic(L, e, A, t_ss, t_ds)
    assert fp.b == pytest.approx(0.0, abs=1e-12)
    assert fp.double_support_speed == pytest.approx(v)


def test_through_meets_positions() -> None:
    seg = LipmSegment.through(1.0, 0.7, A, 0.02, 0.3, -0.1, 0.1)
    assert seg.evaluate(1.0)[0] == pytest.approx(0.02)
    assert seg.evaluate(1.7)[0] == pytest.approx(0.3)
    _check_eq6(seg)
    assert math.isfinite(seg.c2)


@pytest.mark.parametrize(("y_end", "v_end"), [(0.211, 0.777), (0.0172, -0.208), (-0.05, 0.1)])
def test_start_and_stop_segments_join_rest_and_the_periodic_state(y_end: float, v_end: float) -> None:
    t_ss = 0.66
    start = LipmSegment.from_rest(1.0, t_ss, A, y_end, v_end)
    _check_eq6(start)
    assert start.evaluate(1.0)[1] == pytest.approx(0.0, abs=1e-12)
    assert start.evaluate(1.0 + t_ss)[:2] == pytest.approx((y_end, v_end), abs=1e-12)
    stop = LipmSegment.to_rest(3.0, t_ss, A, -y_end, v_end)
    _check_eq6(stop)
    assert stop.evaluate(3.0)[:2] == pytest.approx((-y_end, v_end), abs=1e-12)
    assert stop.evaluate(3.0 + t_ss)[1] == pytest.approx(0.0, abs=1e-12)
    # Time reversal: stopping mirrors starting about the support foot.
    assert stop.zmp0 == pytest.approx(-start.zmp0, abs=1e-12)
    assert start.zmp_rate == stop.zmp_rate == 0.0
