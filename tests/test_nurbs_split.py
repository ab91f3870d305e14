"""planner.nurbs: the limit curve, the split into pieces, their caps, and the butterfly planned
end to end through planner.trajectory, all checked by an independent computation of the
tool's acceleration and jerk (chain rule on the curve's u-derivatives).

Run as a script for the figures of the issue's closing note::

    python tests/test_nurbs_split.py
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from gcode.nurbs import Nurbs, NurbsCurve
from planner import trajectory
from planner.limits import AxisLimits, Limits
from planner.nurbs import NurbsPiece, chord_feed, feed_limit, nurbs_caps, split
from planner.samples import Samples

CURVES = Path(__file__).resolve().parents[2] / "shared" / "reference" / "nurbs" / "curves"
CURVE_FILES = sorted(CURVES.glob("*.json"))
pytestmark = pytest.mark.skipif(not CURVE_FILES, reason=f"no reference curves in {CURVES}")

PERIOD = 0.001
CHORD = 0.001
# the figures: F = 6000 mm/min, A = 1000, J = 30000, S = 1e6
LIMITS = Limits(feed=200.0, accel=1000.0, jerk=30000.0, snap=1e6)
FEED = 100.0
TOL = 1e-6  # relative slack on A and J for rounding


def load(path: Path) -> NurbsCurve:
    data = json.loads(path.read_text())
    points = np.array(data["control_points"], dtype=float)
    if points.shape[1] == 2:
        points = np.column_stack([points, np.zeros(len(points))])
    return NurbsCurve(data["degree"], points, data["weights"], data["knots"])


_PIECES: dict = {}


def pieces_of(name: str, limits: Limits = LIMITS) -> tuple[Nurbs, list[NurbsPiece]]:
    key = (name, limits)
    if key not in _PIECES:
        seg = Nurbs(load(CURVES / f"{name}.json"), FEED, 3)
        _PIECES[key] = (seg, split(seg, limits, PERIOD, CHORD))
    return _PIECES[key]


def arc_derivatives(curve: NurbsCurve, u: np.ndarray, left=False):
    """dC/ds, d2C/ds2, d3C/ds3 from the u-derivatives by the chain rule (independent of
    gcode.nurbs.geometry): with sigma = |C'|, u_s = 1 / sigma, u_ss = -sigma_u / sigma^3,
    u_sss = (3 sigma_u^2 / sigma^4 - sigma_uu / sigma^3) / sigma."""
    _, c1, c2, c3 = curve.derivatives(u, 3, left=left)
    sigma = np.linalg.norm(c1, axis=1)
    sigma_u = np.sum(c1 * c2, axis=1) / sigma
    sigma_uu = (np.sum(c2 * c2, axis=1) + np.sum(c1 * c3, axis=1) - sigma_u ** 2) / sigma
    us = 1.0 / sigma
    uss = -sigma_u / sigma ** 3
    usss = (3.0 * sigma_u ** 2 / sigma ** 4 - sigma_uu / sigma ** 3) / sigma
    r1 = c1 * us[:, None]
    r2 = c2 * (us ** 2)[:, None] + c1 * uss[:, None]
    r3 = c3 * (us ** 3)[:, None] + 3.0 * c2 * (us * uss)[:, None] + c1 * usss[:, None]
    return r1, r2, r3, sigma


def resultant(r1, r2, r3, v, a, j):
    """|acceleration| and |jerk| of the tool for path feed v, acceleration a, jerk j."""
    v, a, j = (np.broadcast_to(x, r1.shape[:1])[:, None] for x in (v, a, j))
    acc = r2 * v ** 2 + r1 * a
    jerk = r3 * v ** 3 + 3.0 * r2 * v * a + r1 * j
    return np.linalg.norm(acc, axis=1), np.linalg.norm(jerk, axis=1)


# ------------------------------------------------------------------ limit curve and caps

def test_chord_feed_is_the_sagitta_formula():
    k, T, d = 0.5, 0.001, 0.001
    v = float(chord_feed(np.array(k), T, d))
    step, r = v * T, 1 / k
    assert r - np.sqrt(r * r - (step / 2) ** 2) == pytest.approx(d, rel=1e-9)
    assert float(chord_feed(np.array(0.0), T, d)) == np.inf
    assert float(chord_feed(np.array(2000.0), T, d)) == pytest.approx(2 / (2000 * T))


def test_circle_is_one_piece_per_quarter_at_the_programmed_feed():
    seg, pieces = pieces_of("cnclite_circle")
    assert len(pieces) == 4  # degree 2, double knots: four sections
    caps = [p.caps(LIMITS) for p in pieces]
    # k = 0.02: centripetal limit sqrt(0.866 A / k) = 208 mm/s and more for the others
    assert all(c.feed == pytest.approx(FEED * (1 - 1e-9)) for c in caps)
    for p in pieces:
        assert p.max_curvature == pytest.approx(0.02, rel=1e-12)
        assert p.max_curvature_rate < 1e-12


@pytest.mark.parametrize("path", CURVE_FILES, ids=lambda p: p.stem)
def test_every_curve_splits_into_contiguous_pieces(path):
    seg, pieces = pieces_of(path.stem)
    curve = seg.curve
    assert 1 <= len(pieces) <= 1500
    assert np.array_equal(pieces[0].start, curve.control_points[0])
    assert np.array_equal(pieces[-1].end, curve.control_points[-1])
    assert np.array_equal(pieces[0].point(np.array([0.0]))[0], curve.control_points[0])
    assert np.array_equal(pieces[-1].point(np.array([pieces[-1].length]))[0],
                          curve.control_points[-1])
    assert pieces[0].s0 == 0.0 and pieces[-1].s1 == curve.length
    for a, b in zip(pieces[:-1], pieces[1:]):
        assert b.start is a.end and b.s0 == a.s1 and b.u0 == a.u1
        assert np.linalg.norm(a.point(np.array([a.length]))[0] - b.point(np.array([0.0]))[0]) \
            < 1e-9
    for p in pieces:
        c = p.caps(LIMITS)
        assert p.length > 0 and c.feed > 0 and c.accel > 0 and c.jerk > 0
        assert p.kind == "nurbs" and not p.rapid and p.line == 3
        assert c.feed <= p.min_limit
        assert p.torsion * p.max_curvature == pytest.approx(p.max_curvature_torsion)


def _dense_piece_check(name: str, limits: Limits, n: int = 400) -> float:
    """For every piece, at n points: caps.feed <= v_lim, and the caps' worst case (v at
    and below the feed cap, a = +-accel, j = +-jerk) within A and J by the chain rule.
    Returns the largest caps.feed / v_lim seen."""
    seg, pieces = pieces_of(name, limits)
    curve = seg.curve
    worst = 0.0
    typical = float(np.median(curve.speed(np.linspace(*curve.domain, 1001))))
    for p in pieces:
        c = nurbs_caps(p, limits)
        if min(curve.speed(np.array([p.u0]))[0],
               curve.speed(np.array([p.u1]), left=True)[0]) < 1e-9 * typical:
            # dC/du = 0 at an end: the limit curve is not enforced within a sample spacing
            # of that point (planner.nurbs docstring); such a piece is that short
            assert p.length < 0.01
            continue
        s = np.linspace(0.0, p.length, n)
        u = curve.solve(p.s0 + s)
        u = np.clip(u, p.u0, p.u1)
        r1, r2, r3, sigma = arc_derivatives(curve, u, left=s >= p.length)
        fine = sigma > 0.0
        vl = p.feed_limit(s, limits)
        assert np.allclose(vl[1:-1], feed_limit(seg, p.s0 + s[1:-1], limits, PERIOD, CHORD))
        worst = max(worst, float(np.max(c.feed / vl[fine])))
        for scale in (1.0, 0.7, 0.3):
            for a in (c.accel, -c.accel):
                for j in (c.jerk, -c.jerk):
                    acc, jerk = resultant(r1[fine], r2[fine], r3[fine], c.feed * scale, a, j)
                    assert acc.max() <= limits.accel * (1 + TOL), (p.u0, acc.max())
                    assert jerk.max() <= limits.jerk * (1 + TOL), (p.u0, jerk.max())
    return worst


@pytest.mark.parametrize("name", ["butterfly", "cnclite_helix", "lovalvo_delfino_dolphin",
                                  "cnclite_infinity", "linuxcnc_g5_trident", "cnclite_star"])
def test_caps_keep_the_limit_curve_and_the_resultant_densely(name):
    assert _dense_piece_check(name, LIMITS) <= 1.0


def test_caps_with_axis_limits_keep_the_resultant_within_the_axis_limits_too():
    axis = AxisLimits(velocity=80.0, acceleration=600.0, jerk=20000.0, snap=5e5)
    limits = Limits(feed=200.0, accel=1000.0, jerk=30000.0, snap=1e6, axes=(axis,) * 3)
    seg, pieces = pieces_of("butterfly", limits)
    for p in pieces:
        c = p.caps(limits)
        assert c.feed <= 80.0 and c.snap <= 5e5
    tighter = Limits(feed=200.0, accel=600.0, jerk=20000.0, snap=5e5)
    # the resultant within the tightest axis limits bounds every axis component
    for p in pieces[::7]:
        c = p.caps(limits)
        s = np.linspace(0.0, p.length, 200)
        u = np.clip(seg.curve.solve(p.s0 + s), p.u0, p.u1)
        r1, r2, r3, _ = arc_derivatives(seg.curve, u, left=s >= p.length)
        acc, jerk = resultant(r1, r2, r3, c.feed, c.accel, c.jerk)
        assert acc.max() <= tighter.accel * (1 + TOL) and jerk.max() <= tighter.jerk * (1 + TOL)


def test_butterfly_splits_into_a_reasonable_number_of_pieces():
    _, pieces = pieces_of("butterfly")
    assert 30 <= len(pieces) <= 400
    assert max(p.max_curvature for p in pieces) == pytest.approx(43.2513, abs=1e-4)


def test_only_the_last_piece_carries_exact_stop():
    seg = Nurbs(load(CURVES / "cnclite_star.json"), FEED, 1, exact_stop=True)
    pieces = split(seg, LIMITS, PERIOD, CHORD)
    assert [p.exact_stop for p in pieces] == [False] * (len(pieces) - 1) + [True]


def test_junctions_inside_a_smooth_curve_are_tangent_and_curvature_continuous():
    from planner.junction import junction_feed, turn_and_bend
    from planner.nurbs import END_SNAP_SHARE

    _, pieces = pieces_of("butterfly")
    at_knots = binding = 0
    for a, b in zip(pieces[:-1], pieces[1:]):
        turn, bend = turn_and_bend(a, b)
        assert not turn.any() and not bend.any()
        # only the third derivative may jump (a cubic is C2 at a simple knot): the jerk
        # steps by v^3 |jump|, which shows as (2/3) v^3 |jump| / T in the fourth
        # differences, kept within the smaller snap reserve of the two pieces (what the
        # snap near their ends leaves, at least the end share each keeps free for the
        # jump at its own feed cap, up to END_SNAP_SHARE)
        jump = float(np.linalg.norm(b.third_vector(False) - a.third_vector(True)))
        v = junction_feed(a, b, LIMITS, PERIOD)
        caps = min(a.caps(LIMITS).feed, b.caps(LIMITS).feed)
        share = min(a.snap_reserve, b.snap_reserve)
        if jump < 1e-9:
            assert v >= caps * (1 - 1e-9)
            continue
        at_knots += 1
        kick = 2.0 / 3.0 * v ** 3 * jump / PERIOD
        assert kick <= share * LIMITS.snap * (1 + 1e-9)
        assert share >= min(a.end_share, b.end_share) * (1 - 1e-6)
        if v < caps:  # the junction binds: only where the end shares could not cover it
            binding += 1
            assert min(a.end_share, b.end_share) == END_SNAP_SHARE
            assert kick == pytest.approx(share * LIMITS.snap, rel=1e-9)
    assert at_knots > 10 and binding > 5


def test_a_corner_knot_is_a_junction_the_lookahead_slows_for():
    from planner.junction import junction_feed

    # degree 2, double knot at 0.5: the curve passes through (2, 0) turning by 90 degrees
    points = np.array([[0, 0, 0], [1, 1, 0], [2, 0, 0], [3, 1, 0], [4, 0, 0]], dtype=float)
    curve = NurbsCurve(2, points, np.ones(5), [0, 0, 0, 0.5, 0.5, 1, 1, 1])
    pieces = split(Nurbs(curve, FEED, 1), LIMITS, PERIOD, CHORD)
    at_corner = [(a, b) for a, b in zip(pieces[:-1], pieces[1:]) if a.u1 == 0.5]
    assert len(at_corner) == 1
    a, b = at_corner[0]
    assert np.array_equal(a.end, points[2])
    assert np.dot(a.end_tangent(True), b.end_tangent(False)) == pytest.approx(0.0, abs=1e-12)
    assert junction_feed(a, b, LIMITS, PERIOD) < 1.0
    plan = trajectory.plan(pieces, LIMITS, "smooth", period=PERIOD)
    stop = [blk for blk in plan.blocks if blk.path.last is a][0]
    assert stop.v1 < 1.0


# ------------------------------------------------------------------ end to end

def plan_curve(name: str, family: str, limits: Limits = LIMITS):
    """Split, plan and sample one curve; returns what the checks and the report need."""
    t0 = time.perf_counter()
    seg = Nurbs(load(CURVES / f"{name}.json"), FEED, 3)
    pieces = split(seg, limits, PERIOD, CHORD)
    t1 = time.perf_counter()
    plan = trajectory.plan(pieces, limits, family, period=PERIOD)
    t2 = time.perf_counter()
    samples = Samples.concat(list(trajectory.sample(plan, PERIOD)))
    t3 = time.perf_counter()
    return seg, pieces, plan, samples, (t1 - t0, t2 - t1, t3 - t2)


def planned_arc_length(plan, t: np.ndarray) -> np.ndarray:
    """Arc length along the whole curve that the plan puts at times ``t``."""
    starts = np.array([b.start for b in plan.blocks])
    index = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(plan.blocks) - 1)
    out = np.empty(t.shape)
    for i in np.unique(index):
        block, mask = plan.blocks[i], index == i
        tau = np.clip(t[mask] - block.start, 0.0, block.duration)
        s = np.clip(block.profile.evaluate(tau)[0], 0.0, block.path.length)
        out[mask] = block.path.first.s0 + s
    return out


def fluctuation(seg, plan, samples):
    """(chord / T - planned feed) / planned feed per sample step, the planned feed being the
    planned arc-length step over the period; steps shorter than 1e-6 mm (at rest) left out.
    Also the same with the arc between the sampled points instead of the chord (the
    interpolator's own error, without the chord's geometric shortfall)."""
    t = samples.t
    s = planned_arc_length(plan, t)
    s[-1] = seg.length  # the final row at rest
    ds = np.diff(s)
    chord = np.linalg.norm(np.diff(samples.position, axis=0), axis=1)
    moving = ds > 1e-6
    by_chord = (chord[moving] - ds[moving]) / ds[moving]
    u = seg.curve.solve(s)
    arcs = np.diff(seg.curve.arc_length(u))
    by_arc = (arcs[moving] - ds[moving]) / ds[moving]
    return by_chord, by_arc


def dense_profile_check(seg, plan, limits, per_block: int = 300):
    """Feed over the limit curve (mm/s, largest) and the largest |acceleration| / A and
    |jerk| / J inside every block, by the chain rule on the curve's derivatives."""
    excess, acc_ratio, jerk_ratio = -np.inf, 0.0, 0.0
    curve = seg.curve
    for block in plan.blocks:
        if block.duration <= 0.0:
            continue
        tau = np.linspace(0.0, block.duration, per_block + 2)[1:-1]
        s, v, a, j, _ = block.profile.evaluate(tau)
        s_glob = block.path.first.s0 + np.clip(s, 0.0, block.path.length)
        u = curve.solve(s_glob)
        r1, r2, r3, sigma = arc_derivatives(curve, u)
        fine = sigma > 1e-9 * np.median(sigma)
        vl = feed_limit(seg, s_glob, limits, PERIOD, CHORD, snap=block.path.first.snap_limited)
        excess = max(excess, float(np.max(v - vl)))
        acc, jerk = resultant(r1[fine], r2[fine], r3[fine], v[fine], a[fine], j[fine])
        if acc.size:
            acc_ratio = max(acc_ratio, float(acc.max() / limits.accel))
            jerk_ratio = max(jerk_ratio, float(jerk.max() / limits.jerk))
    return excess, acc_ratio, jerk_ratio


@pytest.mark.parametrize("family", ["smooth", "scurve", "trapezoid"])
def test_butterfly_end_to_end(family):
    seg, pieces, plan, samples, _ = plan_curve("butterfly", family)
    assert np.array_equal(samples.position[-1], seg.end)
    assert np.array_equal(plan.final_position, seg.end)
    assert samples.feed.max() <= FEED
    by_chord, by_arc = fluctuation(seg, plan, samples)
    assert np.sqrt(np.mean(by_chord ** 2)) <= 1e-4  # the 0.01 % RMS
    # the interpolator itself: about 1e-11 mm along the curve, on steps down to 2e-4 mm
    assert np.max(np.abs(by_arc)) <= 1e-7
    excess, acc, jerk = dense_profile_check(seg, plan, LIMITS)
    assert excess <= 0.0
    assert acc <= 1 + TOL
    if family != "trapezoid":  # a trapezoid's jerk is unbounded by design
        assert jerk <= 1 + TOL


@pytest.mark.parametrize("path", CURVE_FILES, ids=lambda p: p.stem)
def test_every_curve_plans_on_the_curve_within_the_limits(path):
    seg, pieces, plan, samples, _ = plan_curve(path.stem, "smooth")
    assert np.array_equal(samples.position[-1], seg.end)
    # samples on the curve: each sampled point is the curve's point at the planned s
    s = planned_arc_length(plan, samples.t[:-1])
    check = seg.curve.points(seg.curve.solve(s))
    assert np.max(np.linalg.norm(check - samples.position[:-1], axis=1)) < 1e-9
    excess, acc, jerk = dense_profile_check(seg, plan, LIMITS, per_block=60)
    assert excess <= 0.0 and acc <= 1 + TOL and jerk <= 1 + TOL


def report() -> None:
    """The figures of the issue's closing note for the butterfly."""
    print("butterfly, F = 6000 mm/min, A = 1000, J = 30000, S = 1e6, T = 1 ms, chord 0.001 mm")
    for family in ("smooth", "scurve", "trapezoid"):
        seg, pieces, plan, samples, (t_split, t_plan, t_sample) = plan_curve("butterfly", family)
        by_chord, by_arc = fluctuation(seg, plan, samples)
        excess, acc, jerk = dense_profile_check(seg, plan, LIMITS)
        print(f"{family:9s} cycle {plan.duration:.4f} s, {len(pieces)} pieces, {len(plan.blocks)} "
              f"blocks; fluctuation (chord) max {np.max(np.abs(by_chord)):.2e} rms "
              f"{np.sqrt(np.mean(by_chord ** 2)):.2e}, (arc) max {np.max(np.abs(by_arc)):.1e}; "
              f"feed - limit max {excess:.2e} mm/s; |a|/A {acc:.4f} |j|/J {jerk:.4f}; "
              f"split {t_split:.3f} s plan {t_plan:.3f} s sample {t_sample:.3f} s")


if __name__ == "__main__":
    report()
