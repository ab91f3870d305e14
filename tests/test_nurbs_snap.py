"""The snap bound on NURBS curves (``planner.nurbs``): the fourth differences of positions
sampled on any grid stay within the snap limit on every axis and for the resultant, the
bound's parts are what the derivation says, and the butterfly runs faster than with the
fixed shares (17.518 s).

The grids are shifted by fractions of a period against the plan, so that a jerk step at
a knot and the profile's own snap are seen at several offsets from the samples, not only
at the one ``jounce plan`` happens to use."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import gcode
from gcode.nurbs import Nurbs
from planner import plan_profile, trajectory
from planner.caps import arc_length_derivatives
from planner.limits import AxisLimits, Limits
from planner.nurbs import (KNOT_SNAP_SHARE, _shape_columns, _snap_split, _snap_terms,
                           split)
from test_nurbs_split import planned_arc_length

SAMPLES = Path(__file__).resolve().parent.parent / "samples"
PROGRAMS = Path("/work/shared/reference/nurbs/programs")
T = 0.001
REL = 1e-6
DEFAULT = Limits()
AXES = Limits(accel=1000.0, jerk=30000.0, snap=1.0e6,
              axes=(AxisLimits(200.0, 800.0, 20000.0, 6.0e5),
                    AxisLimits(200.0, 600.0, 25000.0, 4.0e5),
                    AxisLimits(100.0, 500.0, 10000.0, 3.0e5)))
PHASES = (0.0, 0.21, 0.5, 0.77)


def _curves(path: Path) -> list[Nurbs]:
    return [s for s in gcode.parse_file(path).segments if isinstance(s, Nurbs)]


def _worst_differences(seg: Nurbs, limits: Limits, phases=PHASES):
    """Largest |Delta^4 p| / T^4 over the limit, per axis (against min(axis, path)) and
    for the resultant, over grids shifted by ``phases`` periods; and the plan."""
    plan = trajectory.plan([seg], limits, "smooth", period=T)
    axis_ratio = resultant_ratio = 0.0
    axis_limits = np.array([min(limits.snap, a.snap) for a in limits.axes])
    for phase in phases:
        t = (np.arange(-4, int(plan.duration / T) + 6) + phase) * T
        p = seg.curve.points(seg.curve.solve(planned_arc_length(plan, t)))
        d4 = np.diff(p, 4, axis=0) / T ** 4
        axis_ratio = max(axis_ratio, float((np.abs(d4) / axis_limits).max()))
        resultant_ratio = max(resultant_ratio,
                              float(np.linalg.norm(d4, axis=1).max() / limits.snap))
    return axis_ratio, resultant_ratio, plan


def test_butterfly_fourth_differences_stay_within_the_snap_limit_on_shifted_grids():
    [seg] = _curves(SAMPLES / "butterfly_g06_2.nc")
    axis, resultant, plan = _worst_differences(seg, DEFAULT)
    assert axis <= 1 + REL and resultant <= 1 + REL
    # the bound is used, not only kept: 0.90 S measured (0.43 S with the fixed shares)
    assert resultant > 0.8


def test_butterfly_with_axis_snap_limits_keeps_every_axis_within_its_own():
    [seg] = _curves(SAMPLES / "butterfly_g06_2.nc")
    axis, resultant, _ = _worst_differences(seg, AXES, phases=(0.0, 0.5))
    assert axis <= 1 + REL and resultant <= 1 + REL


def test_butterfly_cycle_time_improves_on_the_fixed_shares():
    [seg] = _curves(SAMPLES / "butterfly_g06_2.nc")
    plan = trajectory.plan([seg], DEFAULT, "smooth", period=T)
    # 17.518 s with fixed shares of S from the pieces' maxima; 15.480 s measured
    assert plan.duration <= 15.50
    assert plan.duration >= 13.6  # no faster than with the snap unbounded (13.633 s)


@pytest.mark.parametrize("name", ["cnclite_trident.nc", "linuxcnc_g5_trident.nc",
                                  "lovalvo_scrool_m.nc", "cnclite_circle.nc"])
def test_reference_curves_keep_their_fourth_differences_within_the_snap_limit(name):
    path = PROGRAMS / name
    if not path.exists():
        pytest.skip("shared reference programs not available")
    for seg in _curves(path):
        axis, resultant, _ = _worst_differences(seg, DEFAULT, phases=(0.0, 0.5))
        assert axis <= 1 + REL and resultant <= 1 + REL


def test_tangential_and_normal_parts_of_the_snap_match_the_curve_derivatives():
    # p1.p3 = -k^2 and p1.p4 = -3 k k' on any arc-length parametrised curve: the
    # tangential part of the snap is then q - 6 k^2 v^2 a - 3 k k' v^4
    [seg] = _curves(SAMPLES / "butterfly_g06_2.nc")
    # the middle of every knot span, where k' is smooth (it steps at a C2 knot)
    breaks = seg.curve.breaks
    u = 0.5 * (breaks[1:] + breaks[:-1])
    d = seg.curve.derivatives(u, 4)
    p1, p2, p3, p4 = arc_length_derivatives(d[1], d[2], d[3], d[4])
    k = np.linalg.norm(p2, axis=1)
    # k' from a central difference of k in arc length
    h = 1e-4
    s = seg.curve.arc_length(u)
    kk = [np.linalg.norm(arc_length_derivatives(*seg.curve.derivatives(
        seg.curve.solve(s + e), 4)[1:])[1], axis=1) for e in (-h, h)]
    kp = (kk[1] - kk[0]) / (2 * h)
    assert np.allclose((p1 * p3).sum(axis=1), -k ** 2, rtol=1e-7, atol=1e-12)
    assert np.allclose((p1 * p4).sum(axis=1), -3 * k * kp, rtol=1e-4, atol=1e-8)


def test_the_split_bound_holds_for_random_profiles_on_every_row():
    # the caps _snap_split returns, checked against the exact snap of profiles planned
    # within them, on rows taken from the butterfly's samples
    [seg] = _curves(SAMPLES / "butterfly_g06_2.nc")
    pieces = split(seg, DEFAULT, T)
    rng = np.random.default_rng(7)
    R = 0.8e6
    for piece in rng.choice(pieces, 12, replace=False):
        caps = piece.caps(DEFAULT)
        v = caps.feed
        A, J, Q = _snap_split(piece.shape, v, 1000.0, 30000.0, R)
        assert 0 < A <= 1000.0 and 0 < J <= 30000.0 and 0 < Q <= R
        profile = plan_profile("smooth", piece.length, 0.0, 0.0, v, A, J, Q)
        tau = np.linspace(0.0, profile.duration, 4001)
        _, vv, aa, jj, qq = profile.evaluate(tau)
        c_ta, t_0, c_nj, c_na2, c_na, n_0 = (x[0, 0] for x in _snap_terms(piece.shape, v))
        # the bound at every instant, with the profile's own v <= cap (the terms grow with
        # v, so the coefficients at the cap bound them), on every row
        tangential = np.abs(qq)[:, None] + c_ta * np.abs(aa)[:, None] + t_0
        normal = c_nj * np.abs(jj)[:, None] + (c_na2 * np.abs(aa)[:, None] + c_na) \
            * np.abs(aa)[:, None] + n_0
        assert np.sqrt(tangential ** 2 + normal ** 2).max() <= R * (1 + 1e-9)


def test_a_profile_within_a_snap_cap_keeps_the_acceleration_below_its_cap_less_j2_over_2q():
    # |a| <= A - j^2 / (2 Q) at every instant of a profile that starts and ends with zero
    # acceleration and jerk (``planner.nurbs._snap_split``), on random smooth profiles
    rng = np.random.default_rng(3)
    for _ in range(200):
        A, J, Q = rng.uniform(50, 2000), rng.uniform(1e3, 5e4), rng.uniform(1e4, 2e6)
        v0, v1 = rng.uniform(0, 100, 2)
        vmax = max(v0, v1) + rng.uniform(0, 100)
        length = rng.uniform(0.01, 50)
        try:
            profile = plan_profile("smooth", length, float(v0), float(v1), float(vmax),
                                   float(A), float(J), float(Q))
        except Exception:
            continue  # boundary feeds the length cannot join
        _, _, a, j, _ = profile.evaluate(np.linspace(0.0, profile.duration, 3001))
        assert np.max(np.abs(a) + j * j / (2 * Q)) <= A * (1 + 1e-9)


def test_pieces_keep_the_snap_reserves_their_knots_and_junctions_need():
    from planner.junction import jump_of_third
    from planner.nurbs import END_SNAP_SHARE, _near_end_snap

    [seg] = _curves(SAMPLES / "butterfly_g06_2.nc")
    pieces = split(seg, DEFAULT, T)
    S = DEFAULT.snap
    assert pieces[0].end_share >= 0.1 and pieces[-1].end_share >= 0.1
    free = 0
    for i, piece in enumerate(pieces):
        assert 0.0 <= piece.knot_reserve <= KNOT_SNAP_SHARE
        assert 0.0 <= piece.end_share <= END_SNAP_SHARE
        if piece.knot_jump == 0.0:
            assert piece.knot_reserve == 0.0  # nothing kept on the piece's length
            free += 1
        # a junction's share and the snap near the piece's ends fit within S together
        caps = piece.caps(DEFAULT)
        near = _near_end_snap(piece.shape, caps.feed, caps.snap, T)
        assert piece.snap_reserve * S + near <= S * (1 + 1e-12)
        # the tangential snap offer leaves the end share free there
        assert near <= (1.0 - piece.end_share) * S * (1 + 1e-12)
        if 0 < i < len(pieces) - 1:
            jumps = np.linalg.norm(jump_of_third(pieces[i - 1], piece)) + \
                np.linalg.norm(jump_of_third(piece, pieces[i + 1]))
            if jumps > 1e-6:
                assert piece.end_share > 1e-6
    assert free > 20


def test_shape_columns_are_the_normal_parts_of_p3_and_p4():
    from planner.nurbs import _Points

    [seg] = _curves(SAMPLES / "butterfly_g06_2.nc")
    u = np.linspace(0.1, 0.9, 50) * seg.curve.knots[-1]
    d = seg.curve.derivatives(u, 4)
    p1, p2, p3, p4 = arc_length_derivatives(d[1], d[2], d[3], d[4])
    k = np.linalg.norm(p2, axis=1)
    n3 = np.linalg.norm(p3 - (p1 * p3).sum(axis=1)[:, None] * p1, axis=1)
    n4 = np.linalg.norm(p4 - (p1 * p4).sum(axis=1)[:, None] * p1, axis=1)
    t4 = np.abs((p1 * p4).sum(axis=1))
    kp = t4 / (3 * k)
    pts = _Points(u, np.zeros(u.size, bool), k, kp, np.zeros_like(k), np.zeros_like(k),
                  np.linalg.norm(p3, axis=1), np.linalg.norm(p4, axis=1))
    shape = _shape_columns(pts)
    assert np.allclose(shape[:, 0], k) and np.allclose(shape[:, 1], t4)
    assert np.allclose(shape[:, 2], n3, rtol=1e-6, atol=1e-9)
    assert np.allclose(shape[:, 3], n4, rtol=1e-6, atol=1e-9)


def test_caps_under_other_limits_than_the_split_keep_only_the_knot_reserve_for_junctions():
    [seg] = _curves(SAMPLES / "butterfly_g06_2.nc")
    pieces = split(seg, DEFAULT, T)
    fitted = [p.snap_reserve for p in pieces]
    assert max(f - p.knot_reserve for f, p in zip(fitted, pieces)) > 0.1
    for piece in pieces:
        piece.caps(AXES)
        # the junction share was fitted to the caps under DEFAULT: under AXES only what
        # the whole piece keeps free is known to be free near its ends
        assert piece.snap_reserve <= piece.knot_reserve
