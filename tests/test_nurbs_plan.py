"""The butterfly read from its G06.2 sample and planned in every profile family: the feed
never drops to rest inside the curve, never exceeds the limit curve, and the cycle time
is what the closing note reports.

Before the lookahead braked monotonically on NURBS runs (and before the pieces of a curve
met with bit-identical tangents and curvature vectors where the curve is C2), the same
plans (F = 6000 mm/min, A = 1000, J = 30000, S = 1e6, 1 ms, chord 0.001 mm) took 14.644 s
(smooth, 19 stops inside the curve), 20.050 s (scurve, 146 stops) and 15.236 s
(trapezoid, 146 stops); then 13.633 s, 12.439 s and 11.192 s with none. Bounding the snap
(the normal parts of the fourth derivative with the curve's p3 and p4, and the jerk steps
at the knots, ``planner.nurbs``) with fixed shares of S and the pieces' maxima made the
smooth family's 17.518 s; from the pieces' samples, with the tangential and normal parts
apart and the knot and junction reserves each piece needs, 15.480 s. The scurve and the trapezoid do
not limit the snap and keep theirs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import gcode
from gcode.nurbs import Nurbs, NurbsCurve
from planner import reach, trajectory
from planner.junction import turn_and_bend
from planner.lookahead import _Queue, lookahead
from planner.limits import Limits
from planner.nurbs import split
from planner.samples import Samples
from test_nurbs_split import dense_profile_check, fluctuation

SAMPLE = Path(__file__).resolve().parent.parent / "samples" / "butterfly_g06_2.nc"
LIMITS = Limits(feed=10000 / 60, accel=1000.0, jerk=30000.0, snap=1e6)
PERIOD, CHORD = 0.001, 0.001
# cycle times measured when this was written (s); a change that loses more than 1 ms fails
CYCLE = {"smooth": 15.4799, "scurve": 12.4389, "trapezoid": 11.1922}


@pytest.fixture(scope="module")
def butterfly() -> Nurbs:
    [seg] = [s for s in gcode.parse_file(SAMPLE).segments if isinstance(s, Nurbs)]
    return seg


def test_pieces_meet_with_identical_tangent_and_curvature_where_the_curve_is_c2(butterfly):
    pieces = split(butterfly, LIMITS, PERIOD, CHORD)
    knots, mult = butterfly.curve.breaks, butterfly.curve.multiplicities
    joints = 0
    for a, b in zip(pieces[:-1], pieces[1:]):
        i = np.searchsorted(knots, a.u1)
        low_continuity = i < len(knots) and knots[i] == a.u1 and mult[i] > 1
        if not low_continuity:  # the butterfly's cubic is C2 at simple knots
            turn, bend = turn_and_bend(a, b)
            assert not turn.any() and not bend.any()
            joints += 1
    assert joints == len(pieces) - 1


@pytest.mark.parametrize("family", ["smooth", "scurve", "trapezoid"])
def test_butterfly_never_stops_inside_the_curve_nor_exceeds_its_limit_curve(butterfly, family):
    pieces = split(butterfly, LIMITS, PERIOD, CHORD, snap=family == "smooth")
    plan = trajectory.plan([butterfly], LIMITS, family, period=PERIOD, chord_tol=CHORD)
    assert len(plan.blocks) == len(pieces)
    interior = np.array([b.v1 for b in plan.blocks[:-1]])
    # the feed goes as low as the limit curve goes (0.23 mm/s where the curvature peaks at
    # 43 1/mm), never lower: no stop between two pieces
    lowest_limit = min(p.min_limit for p in pieces)
    assert interior.min() >= lowest_limit * (1 - 1e-9) and lowest_limit > 0.2
    excess, acc, jerk = dense_profile_check(butterfly, plan, LIMITS)
    assert excess <= 0.0 and acc <= 1 + 1e-6
    if family != "trapezoid":
        assert jerk <= 1 + 1e-6
    assert plan.duration <= CYCLE[family] + 1e-3


def test_butterfly_feed_fluctuation_is_far_below_a_hundredth_of_a_percent(butterfly):
    plan = trajectory.plan([butterfly], LIMITS, "smooth", period=PERIOD, chord_tol=CHORD)
    samples = Samples.concat(list(trajectory.sample(plan, PERIOD)))
    by_chord, _ = fluctuation(butterfly, plan, samples)
    # chord / T against the planned feed: the chord of a curved period falls short of the
    # arc by about k^2 ds^2 / 24, which is what remains
    assert np.sqrt(np.mean(by_chord ** 2)) <= 1e-4
    assert np.max(np.abs(by_chord)) <= 1e-5


def test_exact_stop_stops_at_the_end_of_the_curve_not_between_its_pieces(butterfly):
    free = trajectory.plan([butterfly], LIMITS, "smooth", period=PERIOD, chord_tol=CHORD)
    c = butterfly.curve
    # the same curve again, moved to start where the first ends
    again = Nurbs(NurbsCurve(c.degree, c.control_points + (butterfly.end - butterfly.start),
                             c.weights, c.knots), butterfly.feed, butterfly.line + 60)
    stop = trajectory.plan([butterfly, again], LIMITS, "smooth", period=PERIOD,
                           chord_tol=CHORD, exact_stop=True)
    ends = [b for b in stop.blocks if b.path.last.s1 == b.path.last.segment.length]
    assert len(ends) == 2 and ends[0].v1 == 0.0
    interior = [b.v1 for b in stop.blocks if b.path.last.s1 < b.path.last.segment.length]
    assert min(interior) > 0.2
    # a stop between two equal curves: twice the single plan
    assert stop.duration == pytest.approx(2 * free.duration, rel=1e-9)


@pytest.mark.parametrize("family", ["smooth", "scurve", "trapezoid"])
def test_streamed_feeds_equal_a_whole_program_pass_over_two_curves(butterfly, family,
                                                                  monkeypatch):
    c = butterfly.curve
    again = Nurbs(NurbsCurve(c.degree, c.control_points + (butterfly.end - butterfly.start),
                             c.weights, c.knots), butterfly.feed, butterfly.line + 60)
    for exact in (False, True):
        streamed = list(lookahead([butterfly, again], LIMITS, family, PERIOD,
                                  exact_stop=exact))
        with monkeypatch.context() as m:
            m.setattr(_Queue, "BATCH", 10 ** 9)  # one backward pass over everything
            whole = list(lookahead([butterfly, again], LIMITS, family, PERIOD,
                                   exact_stop=exact))
        assert [(v0, v1) for _, v0, v1 in streamed] == [(v0, v1) for _, v0, v1 in whole]


def test_curve_runs_take_the_lowest_reach_above_the_next_feed(butterfly):
    units = [u for u, _, _ in lookahead([butterfly], LIMITS, "smooth", PERIOD)]
    after = 0.0
    for u in reversed(units):
        c = u.caps
        # min over w in [after, cap] of reach(w), densely (an independent search)
        ws = np.linspace(after, c.feed, 400)
        lowest = min(reach("smooth", u.length, float(w), c.feed, c.accel, c.jerk, c.snap)
                     for w in ws)
        assert u.on_curve
        # the golden-section minimum is at most every sampled value, and close to the
        # lowest of them (the samples are 1/400 of the cap apart)
        assert u.back <= min(u.junction, lowest) * (1 + 1e-12)
        assert u.back >= min(u.junction, lowest) * (1 - 1e-4)
        # and a feed from which braking to exactly the next run's feed fits
        r_after = reach("smooth", u.length, after, c.feed, c.accel, c.jerk, c.snap)
        assert u.back <= r_after * (1 + 1e-12) and u.back >= min(u.junction, after)
        after = u.back
