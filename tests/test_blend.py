"""Corner blending: transitions within the tolerance, G3 at their ends, limits on every axis."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

import gcode
from planner.blend import Blend, _shape_at, blend_distance, line_blend
from planner.limits import Limits
from planner.samples import Samples
from planner.trajectory import plan, sample

LIMITS = Limits(feed=100.0, accel=1000.0, jerk=30000.0, snap=1.0e6, rapid=200.0)
PERIOD = 0.001
CASES = int(os.environ.get("JOUNCE_RANDOM_CASES", "10000"))


def rows_of(planned, period=PERIOD) -> Samples:
    return Samples.concat(list(sample(planned, period)))


def corner_program(angle_deg: float, tol: float | None = None, length: float = 10.0) -> str:
    a = math.radians(angle_deg)
    g64 = f"G64 P{tol}" if tol else "G64"
    return (f"G21 {g64} F6000\nG1 X{length}\n"
            f"G1 X{length + length * math.cos(a):.12f} Y{length * math.sin(a):.12f}\nM2\n")


def _distance_to_segment(a, b, points: np.ndarray) -> np.ndarray:
    d = b - a
    u = np.clip(((points - a) @ d) / (d @ d), 0.0, 1.0)
    return np.linalg.norm(points - (a + u[:, None] * d), axis=1)


def _distance_to_legs(blend: Blend, points: np.ndarray) -> np.ndarray:
    return np.minimum(_distance_to_segment(blend.start, blend.corner, points),
                      _distance_to_segment(blend.corner, blend.end, points))


def _middle_offset(blend: Blend) -> float:
    """Distance of the curve's middle from the corner (the farthest point of a two-line
    blend from it)."""
    return float(np.linalg.norm(blend._eval(np.array([0.5]))[0] - blend.corner))


def make_blend(angle_deg: float, d: float = 1.0) -> Blend:
    a = math.radians(angle_deg)
    return line_blend(np.zeros(3), np.array([1.0, 0, 0]),
                      np.array([math.cos(a), math.sin(a), 0.0]), d, 50.0, 1)


@pytest.mark.parametrize("angle", [1, 30, 90, 150, 179.9])
def test_the_blend_leaves_and_joins_the_lines_with_zero_curvature_and_zero_curvature_rate(angle):
    b = make_blend(angle)
    s = np.array([0.0, b.length])
    np.testing.assert_allclose(b.tangent(s)[0], [1, 0, 0], atol=1e-12)
    a = math.radians(angle)
    np.testing.assert_allclose(b.tangent(s)[1], [math.cos(a), math.sin(a), 0], atol=1e-12)
    kappa, rate = _shape_at(b._derivs, np.array([0.0, 1.0]))[:2]
    np.testing.assert_allclose(kappa, 0.0, atol=1e-12)
    np.testing.assert_allclose(rate, 0.0, atol=1e-9)
    np.testing.assert_array_equal(b.point(np.array([0.0]))[0], b.start)
    np.testing.assert_array_equal(b.point(np.array([b.length]))[0], b.end)


@pytest.mark.parametrize("angle", [1, 30, 90, 150, 179.9])
def test_the_blend_stays_within_the_tolerance_of_the_programmed_corner(angle):
    t_in = np.array([1.0, 0, 0])
    a = math.radians(angle)
    t_out = np.array([math.cos(a), math.sin(a), 0.0])
    d = blend_distance(t_in, t_out, 0.01, 100.0, 100.0)
    b = line_blend(np.zeros(3), t_in, t_out, d, 50.0, 1)
    s = np.linspace(0.0, b.length, 4001)
    points = b.point(s)
    # The middle is exactly the tolerance away from the corner, and no point of the
    # curve is farther than that from the programmed path (the two legs).
    assert _middle_offset(b) == pytest.approx(0.01, rel=1e-12)
    assert b.deviation() <= 0.01
    off = _distance_to_legs(b, points)
    assert np.max(off) <= 0.01 * (1 + 1e-9)
    assert np.argmax(off) == pytest.approx(2000, abs=1)


def test_arc_length_parameter_is_accurate_so_equal_steps_in_s_give_equal_chords():
    b = make_blend(90.0, d=0.5)
    s = np.linspace(0.0, b.length, 2001)
    chords = np.linalg.norm(np.diff(b.point(s), axis=0), axis=1)
    # On a curve the chord is shorter than the arc by ds^3 k^2 / 24 at most; the
    # arc-length table (cubic Hermite on 128 intervals) adds at most 1e-7 relative.
    ds = s[1] - s[0]
    assert np.all(chords <= ds * (1 + 1e-7))
    assert np.all(chords >= ds * (1 - ds**2 * b.max_curvature**2 / 24 - 1e-7))


def test_blend_distance_never_takes_more_than_half_of_either_line():
    t_in, t_out = np.array([1.0, 0, 0]), np.array([0.0, 1.0, 0])
    assert blend_distance(t_in, t_out, 1.0, 0.2, 0.5) == pytest.approx(0.1)
    assert blend_distance(t_in, -t_in, 1.0, 5.0, 5.0) == 0.0  # a reversal is not blended


def test_curve_caps_hold_the_resultant_acceleration_and_jerk_on_the_blend():
    """Chain rule on the Bezier parametrisation, independent of the Frenet bound."""
    for angle in (5.0, 45.0, 120.0):
        b = make_blend(angle, d=0.2)
        caps = b.caps(LIMITS)
        u = np.linspace(0.0, 1.0, 801)
        c1, c2, c3 = (b._eval(u, k) for k in (1, 2, 3))
        speed = np.linalg.norm(c1, axis=1)
        # Derivatives of position with respect to arc length from those in u.
        p1 = c1 / speed[:, None]
        dspeed_du = (c1 * c2).sum(axis=1) / speed
        p2 = (c2 - p1 * dspeed_du[:, None]) / speed[:, None] ** 2
        # p3 by differencing p2 along s (smooth: central differences are ample here).
        s = np.concatenate(([0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(u))))
        p3 = np.gradient(p2, s, axis=0)
        v = caps.feed
        for a in (caps.accel, -caps.accel):
            for j in (caps.jerk, -caps.jerk):
                acc = p2 * v**2 + p1 * a
                jerk = p3 * v**3 + 3 * p2 * v * a + p1 * j
                assert np.max(np.linalg.norm(acc, axis=1)) <= LIMITS.accel * (1 + 1e-9)
                assert np.max(np.linalg.norm(jerk, axis=1)) <= LIMITS.jerk * (1 + 1e-3)


@pytest.mark.parametrize("angle", [0, 1, 30, 90, 150, 179.9, 180])
@pytest.mark.parametrize("family", ["smooth", "scurve"])
def test_corners_of_every_angle_hold_axis_limits_and_end_exactly(angle, family):
    text = corner_program(angle)
    planned = plan(gcode.parse_text(text).segments, LIMITS, family)
    rows = rows_of(planned)
    p = rows.position
    # Per-axis acceleration and jerk from the sampled positions.
    acc = np.abs(np.diff(p, 2, axis=0)) / PERIOD**2
    jerk = np.abs(np.diff(p, 3, axis=0)) / PERIOD**3
    assert acc.max() <= LIMITS.accel * 1.01
    assert jerk.max() <= LIMITS.jerk * 1.02
    a = math.radians(angle)
    np.testing.assert_allclose(p[-1], [10 + 10 * math.cos(a), 10 * math.sin(a), 0], atol=1e-9)
    assert rows.feed[-1] == 0.0
    blends = [s for block in planned.blocks for s in block.segments if isinstance(s, Blend)]
    # Every row within the tolerance of the two programmed lines.
    corner = np.array([10.0, 0.0, 0.0])
    legs = (np.zeros(3), corner, p[-1])
    off = np.minimum(_distance_to_segment(legs[0], legs[1], p),
                     _distance_to_segment(legs[1], legs[2], p))
    assert off.max() <= 0.01 + 1e-6
    if angle in (0, 180):
        assert blends == []


def test_a_one_degree_corner_passes_near_full_feed_and_a_reversal_stops():
    gentle = plan(gcode.parse_text(corner_program(1.0)).segments, LIMITS, "smooth")
    assert any(isinstance(s, Blend) for b in gentle.blocks for s in b.segments)
    rows = rows_of(gentle)
    at_corner = np.argmin(np.linalg.norm(rows.position - [10.0, 0.0, 0.0], axis=1))
    # the blend's snap at constant feed (|d^4 p / ds^4| v^4 within half of S) holds it to
    # 73 mm/s with S = 1e6
    assert rows.feed[at_corner] > 0.7 * LIMITS.feed
    reverse = plan(gcode.parse_text(corner_program(180.0)).segments, LIMITS, "smooth")
    assert reverse.blocks[0].v1 < 0.01


def test_g61_and_exact_stop_do_not_blend():
    text = corner_program(10.0).replace("G64", "G61")
    planned = plan(gcode.parse_text(text).segments, LIMITS, "smooth")
    assert not any(isinstance(s, Blend) for b in planned.blocks for s in b.segments)
    assert planned.blocks[0].v1 == 0.0
    exact = plan(gcode.parse_text(corner_program(10.0)).segments, LIMITS, "smooth",
                 exact_stop=True)
    assert not any(isinstance(s, Blend) for b in exact.blocks for s in b.segments)


def test_g64_p_sets_the_tolerance_of_the_blends():
    # 50 mm lines: on 10 mm ones stopping at the 10 degree corner is as fast (the blend's
    # snap-bound cap), and the blend is declined.
    loose = plan(gcode.parse_text(corner_program(10.0, tol=0.1, length=50.0)).segments,
                 LIMITS, "smooth")
    tight = plan(gcode.parse_text(corner_program(10.0, tol=0.001, length=50.0)).segments,
                 LIMITS, "smooth")
    (b_loose,) = [s for b in loose.blocks for s in b.segments if isinstance(s, Blend)]
    tight_blends = [s for b in tight.blocks for s in b.segments if isinstance(s, Blend)]
    assert _middle_offset(b_loose) == pytest.approx(0.1, rel=1e-9)
    assert b_loose.deviation() <= 0.1
    assert all(b.deviation() <= 0.001 * (1 + 1e-9) for b in tight_blends)
    assert loose.duration <= tight.duration


def test_blended_programs_are_never_slower_than_exact_stop_on_random_polylines():
    rng = np.random.default_rng(5)
    for _ in range(max(CASES // 2000, 3)):
        n = 30
        lengths = 10 ** rng.uniform(-2, 1, n)
        turns = rng.choice([0.0, 0.5, 2.0, 20.0, 90.0, 170.0], n) * rng.choice([-1, 1], n)
        heading = np.cumsum(np.radians(turns))
        xy = np.cumsum(np.c_[lengths * np.cos(heading), lengths * np.sin(heading)], axis=0)
        tol = round(float(10 ** rng.uniform(-3, -1)), 6)
        text = f"G21 G64 P{tol:.6f} F{rng.uniform(600, 6000):.0f}\n" + "".join(
            f"G1 X{x:.6f} Y{y:.6f}\n" for x, y in xy) + "M2\n"
        segments = gcode.parse_text(text).segments
        planned = plan(segments, LIMITS, "smooth")
        stopped = plan(segments, LIMITS, "smooth", exact_stop=True)
        assert planned.duration <= stopped.duration * (1 + 1e-9)
        rows = rows_of(planned)
        p = rows.position
        np.testing.assert_array_equal(p[-1], segments[-1].end)
        acc = np.abs(np.diff(p, 2, axis=0)) / PERIOD**2
        jerk = np.abs(np.diff(p, 3, axis=0)) / PERIOD**3
        assert acc.max() <= LIMITS.accel * 1.01
        assert jerk.max() <= LIMITS.jerk * 1.02
        for b in (s for blk in planned.blocks for s in blk.segments if isinstance(s, Blend)):
            assert b.deviation() <= tol * (1 + 1e-9)


def test_axis_jerk_is_continuous_through_blends_halving_the_period_halves_its_steps():
    """A jump in jerk would show as the same step at any period; a continuous jerk's
    row-to-row change shrinks with the period."""
    text = corner_program(5.0, tol=0.05)
    steps = []
    for period in (1e-3, 5e-4):
        planned = plan(gcode.parse_text(text).segments, LIMITS, "smooth", period=period)
        p = rows_of(planned, period).position
        jerk = np.diff(p, 3, axis=0) / period**3
        steps.append(np.max(np.abs(np.diff(jerk, axis=0))))
    assert steps[1] < 0.75 * steps[0]


# Six lines (random, rounded): the 1.6 degree corner at line 4 cannot be blended within
# 0.00127 mm at a useful feed, and its junction feed is low; passed at it, the lines around
# it keep the snap reserve, and the program ran 1.0039 times its exact-stop time.
SLOW_KINK = """\
G21 G90 G64 P0.00127 F3600
G1 X2.5578 Y1.4101
G1 X0.3072 Y3.7551
G1 X-15.3926 Y12.2089
G1 X-21.7428 Y15.4057
G1 X-18.5451 Y93.7350
G1 X-20.7489 Y105.1948
M2
"""


def test_a_corner_passed_slower_than_stopping_is_stopped():
    segments = gcode.parse_text(SLOW_KINK).segments
    limits = Limits()
    planned = plan(segments, limits, "smooth")
    stopped = plan(segments, limits, "smooth", exact_stop=True)
    assert planned.duration <= stopped.duration
    assert planned.duration == pytest.approx(2.81556, abs=1e-5)
    kink = [b for b in planned.blocks if b.line == 4]
    assert len(kink) == 1 and kink[0].segment.exact_stop
    assert kink[0].profile.evaluate(kink[0].duration)[1] == 0.0
