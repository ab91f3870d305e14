"""Per-axis limits: projected on each block's direction, and held by every sampled axis.

The sampled check uses forward differences of the positions: the n-th forward difference
divided by h^n is an average of the n-th derivative over n periods (weighted by a
B-spline, which is non-negative), so it can never exceed the largest value of that
derivative. Whatever it shows above a limit is a real violation, up to the float
rounding of the positions (``_noise``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import gcode
from gcode.segments import Arc, Line
from planner.caps import KINK_SNAP_SHARE, segment_caps
from planner.limits import AxisLimits, Limits
from planner.samples import Samples
from planner.trajectory import plan, sample

# Tight, different axes under loose path limits, so that the axes decide.
AXES = (AxisLimits(50, 400, 8000, 4e5), AxisLimits(80, 600, 20000, 1e6),
        AxisLimits(20, 200, 5000, 2e5, rapid=30))
LIMITS = Limits(feed=200, accel=5000, jerk=2e5, snap=1e7, rapid=300, axes=AXES)
KEEP = 1.0 - KINK_SNAP_SHARE  # of every snap limit, for the profiles

# Oblique lines, a rapid, arcs in all three planes, a helix of two turns.
PROGRAM = """G21 G90 G17
G0 X5 Y3 Z2
G1 X25 Y13 Z-1 F3000
G2 X45 Y13 I10 J0 F2400
G3 X25 Y13 Z-6 I-10 J0
G18 G2 X35 Z-6 I5 K0
G19 G3 Y23 Z-6 J5 K0
G17 G2 X35 Y23 Z-12 I0 J5 P2
G1 X0 Y0 Z0
M2
"""
PERIOD = 1e-3


def _noise(position: np.ndarray, order: int) -> float:
    # each position is a few ulps off (a polynomial in time, then the segment's map); the
    # n-th difference sums 2^n of those errors
    return 2.0 ** order * 4 * np.finfo(float).eps * float(np.abs(position).max()) / PERIOD ** order


def _samples(family: str) -> Samples:
    segments = gcode.parse_text(PROGRAM).segments
    planned = plan(segments, LIMITS, family, period=PERIOD, exact_stop=True)
    return Samples.concat(list(sample(planned, PERIOD)))


def test_a_line_gets_the_tightest_axis_limit_divided_by_its_direction_component():
    # direction (3, 4, 0) / 5: x allows 50 / 0.6 = 83.3 mm/s, y 80 / 0.8 = 100 mm/s
    line = Line(np.zeros(3), np.array([30.0, 40.0, 0.0]), 150.0, 1)
    caps = segment_caps(line, LIMITS)
    assert caps.feed == pytest.approx(50 / 0.6, rel=1e-15)
    assert caps.accel == pytest.approx(min(400 / 0.6, 600 / 0.8), rel=1e-15)
    assert caps.jerk == pytest.approx(min(8000 / 0.6, 20000 / 0.8), rel=1e-15)
    # the snap less the share kept for junctions (planner.caps.KINK_SNAP_SHARE)
    assert caps.snap == pytest.approx(KEEP * min(4e5 / 0.6, 1e6 / 0.8), rel=1e-15)


def test_a_rapid_uses_the_axes_rapid_velocities():
    # straight down Z: rapid_velocity 30 of z, not its max_velocity 20 nor the path's 300
    down = Line(np.zeros(3), np.array([0.0, 0.0, -10.0]), None, 1, rapid=True)
    assert segment_caps(down, LIMITS).feed == 30.0
    assert segment_caps(Line(np.zeros(3), np.array([0.0, 0.0, -10.0]), 100.0, 1), LIMITS).feed == 20.0


def test_a_move_along_one_axis_gets_exactly_that_axis_limits_capped_by_the_path():
    along_y = Line(np.zeros(3), np.array([0.0, 7.0, 0.0]), 1000.0, 1)
    caps = segment_caps(along_y, LIMITS)
    assert (caps.feed, caps.accel, caps.jerk) == (80, 600, 20000)
    assert caps.snap == pytest.approx(KEEP * 1e6, rel=1e-15)


def test_without_axis_limits_the_caps_are_the_path_caps():
    line = Line(np.zeros(3), np.array([30.0, 40.0, 0.0]), 150.0, 1)
    caps = segment_caps(line, Limits(feed=200, accel=5000, jerk=2e5, snap=1e7))
    assert (caps.feed, caps.accel, caps.jerk) == (150, 5000, 2e5)
    assert caps.snap == pytest.approx(KEEP * 1e7, rel=1e-15)


def test_a_circle_keeps_both_in_plane_axes_within_their_limits_at_every_angle():
    # full circle r = 10 in XY at the capped feed: the worst angle of each axis
    arc = Arc(np.array([10.0, 0, 0]), np.array([10.0, 0, 0]), np.zeros(3), 17, 2 * math.pi, 200.0, 1)
    caps = segment_caps(arc, LIMITS)
    k, v, a, j = 0.1, caps.feed, caps.accel, caps.jerk
    theta = np.linspace(0, 2 * math.pi, 20001)
    for axis, (c, s) in zip(AXES[:2], [(np.cos(theta), np.sin(theta)), (np.sin(theta), -np.cos(theta))]):
        assert v <= axis.velocity
        # axis acceleration and jerk on a circle (w = 1/r, rho = 1), worst signs of a and j
        acc = np.abs(k * v * v * c) + np.abs(a * s)
        jerk = np.abs((j + v**3 / 100) * s) + np.abs(3 * k * v * a * c)
        assert acc.max() <= axis.acceleration * (1 + 1e-12)
        assert jerk.max() <= axis.jerk * (1 + 1e-12)
    # x's velocity decides the feed (rho = 1); its acceleration room is what the centripetal
    # k v^2 = 250 leaves, sqrt(400^2 - 250^2) = 312.2, or the share of jerk that the coupling
    # term 3 k v a may take, 0.5 * 8000 / (3 k v) = 266.7, whichever is smaller
    assert caps.feed == 50.0
    assert caps.accel == pytest.approx(min(math.sqrt(400**2 - 250**2), 0.5 * 8000 / 15), rel=1e-12)


@pytest.mark.parametrize("family", ["smooth", "scurve", "trapezoid"])
def test_every_sampled_axis_stays_within_its_own_limits_by_finite_differences(family):
    samples = _samples(family)
    position = samples.position
    # the trapezoid family does not limit jerk
    orders = [(1, "velocity"), (2, "acceleration")] + ([] if family == "trapezoid" else [(3, "jerk")])
    reached = 0.0
    for order, name in orders:
        measured = np.abs(np.diff(position, n=order, axis=0)).max(axis=0) / PERIOD ** order
        limit = np.array([getattr(a, name) for a in AXES])
        assert np.all(measured <= limit * (1 + 1e-9) + _noise(position, order)), (name, measured / limit)
        reached = max(reached, float((measured / limit).max()))
    # the axes limit the motion: at least one of them runs at its limit
    assert reached > 0.99


def test_the_path_limits_still_bound_the_resultant_when_they_are_tighter_than_the_axes():
    limits = Limits(feed=40, accel=150, jerk=3000, snap=2e5, rapid=60, axes=AXES)
    segments = gcode.parse_text(PROGRAM).segments
    samples = Samples.concat(list(sample(plan(segments, limits, "smooth", period=PERIOD,
                                              exact_stop=True), PERIOD)))
    p = samples.position
    for order, limit in [(1, 60), (2, 150), (3, 3000)]:
        resultant = np.linalg.norm(np.diff(p, n=order, axis=0), axis=1).max() / PERIOD ** order
        assert resultant <= limit * (1 + 1e-9) + _noise(p, order)


def test_a_right_angle_corner_is_limited_by_the_axis_that_turns_hardest():
    # +x into +y: the tangent changes by (-1, 1, 0). The velocity step v |dt_i| shows in
    # the fourth differences as 2 v |dt_i| / T^3, kept within KINK_SNAP_SHARE S_i
    # (planner.junction): at T = 1 ms x allows 0.1 * 4e5 * 1e-9 / 2 = 2e-5 mm/s, y 5e-5,
    # the path 0.1 * 1e7 * 1e-9 / (2 sqrt(2)) = 3.5e-4 (the jerk kicks allow 4e-3 and more)
    from planner.junction import N3_SLOPE, junction_feed

    along_x = Line(np.zeros(3), np.array([10.0, 0, 0]), 50.0, 1)
    along_y = Line(np.array([10.0, 0, 0]), np.array([10.0, 10.0, 0]), 50.0, 2)
    assert junction_feed(along_x, along_y, LIMITS, 1e-3) == pytest.approx(
        KINK_SNAP_SHARE * 4e5 * 1e-9 / 2, rel=1e-12)
    # a line into a tangent arc of radius 10 about (10, 10): the curvature vector jumps by
    # 0.1 in y, an acceleration step of 0.1 v^2 that shows as (2/3) 0.1 v^2 / T^2 in y's
    # fourth differences: v <= sqrt(0.1 * 1e6 * 1e-6 / (2/3 * 0.1)) = 1.22 mm/s (y's jerk
    # allows 10, x's snap with p3's jump of 0.01 in x 18, the path 3.8)
    arc = Arc(np.array([10.0, 0, 0]), np.array([20.0, 10.0, 0]), np.array([10.0, 10.0, 0]),
              17, math.pi / 2, 50.0, 2)
    assert junction_feed(along_x, arc, LIMITS, 1e-3) == pytest.approx(
        math.sqrt(KINK_SNAP_SHARE * 1e6 * 1e-6 / (N3_SLOPE * 0.1)), rel=1e-12)
    unlimited = Limits(feed=200, accel=5000, jerk=2e5, snap=1e7, rapid=300)
    assert junction_feed(along_x, along_y, unlimited, 1e-3) == pytest.approx(
        KINK_SNAP_SHARE * 1e7 * 1e-9 / (2 * math.sqrt(2)), rel=1e-12)
