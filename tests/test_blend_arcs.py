"""Blends next to arcs and helices, CAM noise, and random line/arc chains.

Finite-difference tolerances: per-axis acceleration and jerk are second and third forward
differences of the sampled positions over the period (an average of the derivative, so
never above its largest value); they may exceed the limits by 1 % and 2 % for rounding,
as in tests/test_blend.py. Deviations are distances of the sampled positions from the
programmed lines and arcs computed here (exact for lines and planar arcs), within the
tolerance + 1e-6 mm.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

import gcode
from gcode.segments import Arc, Line
from planner.blend import Blend, blend_corners
from planner.junction import curvature_vector, end_tangent
from planner.limits import Limits
from planner.samples import Samples
from planner.trajectory import plan, sample

LIMITS = Limits(feed=100.0, accel=1000.0, jerk=30000.0, snap=1.0e6, rapid=200.0)
# The same machine with a stiffer snap limit. With S = 1e6 the snap a blend needs at
# constant feed (|d^4 p / ds^4| v^4, its curvature ramp's second derivative at speed) holds
# the tight blends of these 0.01 mm corners to 10-20 mm/s, and most are stopped instead
# (``_worth_blending``); the tests of the blends' geometry and of CAM-noise merging use this
# machine so that the corners are blended at all.
STIFF = Limits(feed=100.0, accel=1000.0, jerk=30000.0, snap=1.0e8, rapid=200.0)
PERIOD = 0.001
CASES = int(os.environ.get("JOUNCE_RANDOM_CASES", "10000"))
ANGLES = [0, 1, 30, 90, 150, 179.9, 180]


def rows_of(planned, period=PERIOD) -> Samples:
    return Samples.concat(list(sample(planned, period)))


def distance_to_program(points: np.ndarray, segments) -> np.ndarray:
    """Distance of each point from the programmed lines and planar arcs."""
    best = np.full(len(points), np.inf)
    for seg in segments:
        if isinstance(seg, Line):
            d = seg.end - seg.start
            u = np.clip(((points - seg.start) @ d) / (d @ d), 0.0, 1.0)
            dist = np.linalg.norm(points - (seg.start + u[:, None] * d), axis=1)
        elif isinstance(seg, Arc):
            assert seg.rise == 0.0
            p, q, n = seg.axes
            x, y = points[:, p] - seg.center[p], points[:, q] - seg.center[q]
            a0 = math.atan2(seg.start[q] - seg.center[q], seg.start[p] - seg.center[p])
            along = np.mod((np.arctan2(y, x) - a0) * np.sign(seg.sweep), 2 * math.pi)
            inside = along <= abs(seg.sweep)
            radial = np.hypot(np.hypot(x, y) - seg.radius, points[:, n] - seg.start[n])
            ends = np.minimum(np.linalg.norm(points - seg.start, axis=1),
                              np.linalg.norm(points - seg.end, axis=1))
            dist = np.where(inside, np.minimum(radial, ends), ends)
        else:
            continue
        best = np.minimum(best, dist)
    return best


def axis_fd(p: np.ndarray, period=PERIOD):
    acc = np.abs(np.diff(p, 2, axis=0)).max() / period**2
    jerk = np.abs(np.diff(p, 3, axis=0)).max() / period**3
    return acc, jerk


def _arc_words(start, heading, radius, sweep_deg, ccw=True):
    """G2/G3 words for an arc leaving ``start`` along ``heading`` (radians)."""
    side = 1.0 if ccw else -1.0
    cx = start[0] - side * radius * math.sin(heading)
    cy = start[1] + side * radius * math.cos(heading)
    a0 = math.atan2(start[1] - cy, start[0] - cx)
    a1 = a0 + side * math.radians(sweep_deg)
    end = (cx + radius * math.cos(a1), cy + radius * math.sin(a1))
    word = "G3" if ccw else "G2"
    return (f"{word} X{end[0]:.12f} Y{end[1]:.12f} I{cx - start[0]:.12f} "
            f"J{cy - start[1]:.12f}\n"), end


def line_arc_program(angle_deg: float, tol: float = 0.01) -> str:
    """A 10 mm line along +X into an arc (radius 5, 60 degrees) turning by ``angle_deg``."""
    words, _ = _arc_words((10.0, 0.0), math.radians(angle_deg), 5.0, 60.0)
    return f"G21 G64 P{tol} F6000\nG1 X10\n{words}M2\n"


def arc_arc_program(angle_deg: float, tol: float = 0.01) -> str:
    """A CW arc ending at the origin heading +X, then a CCW arc turning by ``angle_deg``."""
    # The first arc: centre (0, -5), from 60 degrees before the top to the top (0, 0).
    a0 = math.radians(150.0)
    start = (5.0 * math.cos(a0), -5.0 + 5.0 * math.sin(a0))
    first = (f"G0 X{start[0]:.12f} Y{start[1]:.12f}\n"
             f"G2 X0 Y0 I{-start[0]:.12f} J{-5.0 - start[1]:.12f}\n")
    words, _ = _arc_words((0.0, 0.0), math.radians(angle_deg), 4.0, 60.0)
    return f"G21 G64 P{tol} F6000\n{first}{words}M2\n"


def _blends(planned):
    return [s for b in planned.blocks for s in b.segments if isinstance(s, Blend)]


def _check(text, tol=0.01, family="smooth", limits=LIMITS):
    segments = gcode.parse_text(text).segments
    planned = plan(segments, limits, family)
    rows = rows_of(planned)
    p = rows.position
    acc, jerk = axis_fd(p)
    assert acc <= LIMITS.accel * 1.01
    assert jerk <= LIMITS.jerk * 1.02
    assert np.max(distance_to_program(p, segments)) <= tol + 1e-6
    np.testing.assert_array_equal(p[-1], segments[-1].end)
    assert rows.feed[-1] == 0.0
    return planned, segments


@pytest.mark.parametrize("angle", ANGLES)
@pytest.mark.parametrize("kind", ["line-arc", "arc-arc"])
def test_corners_next_to_arcs_stay_within_tolerance_and_limits(kind, angle):
    text = (line_arc_program if kind == "line-arc" else arc_arc_program)(angle)
    planned, segments = _check(text)
    blends = _blends(planned)
    for b in blends:
        assert b.deviation() <= 0.01
    unblended = plan(segments, LIMITS, "smooth", blend=False)
    assert planned.duration <= unblended.duration * (1 + 1e-9)
    if angle == 180:
        assert not blends  # a reversal stops
    if angle in (0, 1):
        # A tangent curvature jump and a gentle kink are blended and pass faster (on the
        # stiffer machine; with S = 1e6 the blend's snap makes the near-stop faster).
        stiff, _ = _check(text, limits=STIFF)
        assert _blends(stiff)
        assert stiff.duration < plan(segments, STIFF, "smooth", blend=False).duration


def test_the_trimmed_arc_keeps_the_programmed_circle():
    segments = gcode.parse_text(line_arc_program(1.0)).segments
    arc = segments[1]
    out = list(blend_corners(segments, STIFF, PERIOD))
    (trimmed,) = [s for s in out if isinstance(s, Arc)]
    np.testing.assert_array_equal(trimmed.center[:2], arc.center[:2])
    assert trimmed.start_radius == pytest.approx(arc.radius, rel=1e-12)
    assert trimmed.end_radius == pytest.approx(arc.radius, rel=1e-12)
    np.testing.assert_array_equal(trimmed.end, arc.end)
    assert trimmed.length < arc.length


def _third_derivative_steps(first, second, h):
    """Estimates of d^3p/ds^3 just before and just after the junction of two segments
    (s measured along ``first`` then ``second``), from positions only."""
    def path(s):
        s = np.asarray(s, dtype=float)
        out = np.empty(s.shape + (3,))
        a = s <= first.length
        out[a] = first.point(s[a])
        out[~a] = second.point(s[~a] - first.length)
        return out

    def third(centre):
        p = path(centre + h * np.array([-2.0, -1.0, 1.0, 2.0]))
        return (p[3] - 2 * p[2] + 2 * p[1] - p[0]) / (2 * h**3)

    s0 = first.length
    return third(s0 - 3 * h), third(s0 + 3 * h)


@pytest.mark.parametrize("text", [
    line_arc_program(0.0), line_arc_program(1.0), arc_arc_program(1.0),
    "G21 G64 P0.01 F6000\nG1 X10\nG3 X20 Y10 Z2 I0 J10\nG1 X20 Y20 Z5\nM2\n",
], ids=["tangent-line-arc", "line-arc", "arc-arc", "line-helix-line"])
def test_blends_meet_their_neighbours_to_the_third_derivative(text):
    """G3 by finite differences of positions along the path: the normal part of d^3p/ds^3
    estimated just before and just after every blend end differs by O(h) (halving h
    halves the difference), where a jump would stay (an unblended line-arc junction jumps
    in d^2p/ds^2 and its estimates would grow like 1/h)."""
    out = [s for s in blend_corners(gcode.parse_text(text).segments, STIFF, PERIOD)]
    assert sum(isinstance(s, Blend) for s in out) == (2 if "Z" in text else 1)
    for a, b in zip(out, out[1:]):
        if not (isinstance(a, Blend) or isinstance(b, Blend)):
            continue
        np.testing.assert_allclose(a.point(np.array([a.length]))[0], b.start, atol=1e-12)
        # The normal part k' N + k tau B (the tangential part, -k^2, follows from the
        # curvature, compared below; it also carries the arc-length table's rounding).
        t = b.tangent(np.array([0.0]))[0]
        steps = []
        for h in (4e-3, 2e-3):
            jump = np.subtract(*_third_derivative_steps(a, b, h))
            steps.append(np.linalg.norm(jump - (jump @ t) * t))
        assert steps[1] <= 0.6 * steps[0] + 1e-4
        # First and second derivatives agree too (tangent and curvature vector).
        h = 1e-4
        pa = a.point(a.length - h * np.array([2.0, 1.0, 0.0]))
        pb = b.point(h * np.array([0.0, 1.0, 2.0]))
        np.testing.assert_allclose((pa[2] - pa[1]) / h, (pb[1] - pb[0]) / h, atol=1e-3)
        np.testing.assert_allclose((pa[2] - 2 * pa[1] + pa[0]) / h**2,
                                   (pb[2] - 2 * pb[1] + pb[0]) / h**2, atol=5e-3)


def test_tangent_line_arc_blend_beats_the_curvature_jump_limit():
    # The unblended junction is held to sqrt(S T^2 r) = 2.2 mm/s (tests/test_lookahead).
    text = "G21 G17 G64 P0.01 F6000\nG1 X10\nG3 X15 Y5 I0 J5\nM2\n"
    segments = gcode.parse_text(text).segments
    planned = plan(segments, STIFF, "smooth")
    assert _blends(planned)
    assert max(b.profile.peak_feed for b in planned.blocks if b.profile) > 30.0
    assert planned.duration < plan(segments, STIFF, "smooth", blend=False).duration
    # with S = 1e6 the blend would be slower: the corner is left to the junction limit
    soft = plan(segments, LIMITS, "smooth")
    assert soft.duration <= plan(segments, LIMITS, "smooth", blend=False).duration


def test_axis_jerk_is_continuous_through_arc_blends():
    """A jump in jerk shows as the same row-to-row step at any period; a continuous
    jerk's step shrinks with the period."""
    text = line_arc_program(20.0, tol=0.05)
    steps = []
    for period in (1e-3, 5e-4):
        planned = plan(gcode.parse_text(text).segments, LIMITS, "smooth", period=period)
        p = rows_of(planned, period).position
        steps.append(np.max(np.abs(np.diff(np.diff(p, 3, axis=0) / period**3, axis=0))))
    assert steps[1] < 0.75 * steps[0]


# Blended against exact stop on random chains. Profiles keep 0.1 S free for the junctions
# they pass at speed (``planner.caps.reserved``) and a straight line from rest to rest gets
# it back; a corner passed at a few mm/s or less is therefore weighed against stopping
# there (``blend._stop_is_faster``), and so is a blend next to an arc. Before that the
# worst measured (seeds 1-20, 55) was 1.0018 (``SHORT_ARC_CHAIN``); now none is slower
# (to the rounding of the durations' sums).
NEVER_SLOWER = 1.0 + 1e-12


def random_chain(rng, n: int) -> tuple[str, float]:
    """Random lines and arcs (random turns at each junction, lengths from 0.01 mm)."""
    x = y = heading = 0.0
    words = []
    for _ in range(n):
        turn = math.radians(rng.choice([0.0, 1.0, 30.0, 90.0, 150.0, 179.9,
                                        float(rng.uniform(0, 180))]))
        heading += turn * rng.choice([-1.0, 1.0])
        if rng.random() < 0.5:
            length = 10 ** rng.uniform(-2, 1)
            x, y = x + length * math.cos(heading), y + length * math.sin(heading)
            words.append(f"G1 X{x:.12f} Y{y:.12f}\n")
        else:
            r = 10 ** rng.uniform(-1, 1)
            ccw = bool(rng.random() < 0.5)
            sweep = float(rng.uniform(1, 170))
            text, (x, y) = _arc_words((x, y), heading, r, sweep, ccw)
            words.append(text)
            heading += math.radians(sweep) * (1.0 if ccw else -1.0)
    tol = round(float(10 ** rng.uniform(-3, -1)), 6)
    return f"G21 G64 P{tol:.6f} F{rng.uniform(600, 6000):.0f}\n" + "".join(words) + "M2\n", tol


def blended_and_stopped(text: str):
    """The program's segments and its blended plan, checked against exact stop."""
    segments = gcode.parse_text(text).segments
    planned = plan(segments, LIMITS, "smooth")
    stopped = plan(segments, LIMITS, "smooth", exact_stop=True)
    assert planned.duration <= stopped.duration * NEVER_SLOWER
    return segments, planned


def test_random_line_arc_chains_hold_tolerance_limits_and_end_exactly():
    rng = np.random.default_rng(55)
    for _ in range(max(CASES // 2000, 3)):
        text, tol = random_chain(rng, 12)
        segments, planned = blended_and_stopped(text)
        rows = rows_of(planned)
        p = rows.position
        np.testing.assert_array_equal(p[-1], segments[-1].end)
        acc, jerk = axis_fd(p)
        assert acc <= LIMITS.accel * (1 + 1e-6)
        assert jerk <= LIMITS.jerk * (1 + 1e-6)
        assert np.max(distance_to_program(p, segments)) <= tol + 1e-6


# A chain where an arc of radius 0.244 mm (0.708 mm long, cap 2.45 mm/s) between a longer
# arc and a line was once blended at both ends: each blend alone ran faster from rest to
# rest, the two together 1.7 % slower than exact stop.
SHORT_ARC_CHAIN = """\
G21 G64 P0.005730 F2491
G1 X-0.063561950774 Y0.027778156299
G1 X-0.069059984421 Y0.015197560949
G1 X0.206072198870 Y0.217994128880
G3 X-0.443822897630 Y-3.363076100717 I7.237521419110 J-3.162977201720
G2 X0.837238965521 Y-2.091616528147 I2.568463540768 J-1.306762915524
G3 X0.926305139882 Y-1.614156206669 I0.014792409456 J0.244278031983
G1 X0.019883724060 Y-1.307916465325
G1 X0.153378719720 Y-0.912792297441
G1 X-0.562209342334 Y-0.312302727955
G3 X0.450815620161 Y-1.864163190199 I0.741701846075 J-0.622403091743
G1 X-0.952999292600 Y-1.521258140069
G2 X-1.113797832830 Y-1.614048072175 I-0.124757033317 J0.030473972298
M2
"""


def test_a_short_arc_is_not_blended_at_both_ends_where_stopping_is_faster():
    segments = gcode.parse_text(SHORT_ARC_CHAIN).segments
    planned = plan(segments, LIMITS, "smooth")
    stopped = plan(segments, LIMITS, "smooth", exact_stop=True)
    assert planned.duration <= stopped.duration * NEVER_SLOWER
    out = list(blend_corners(segments, LIMITS, PERIOD))
    arcs = [i for i, s in enumerate(out) if isinstance(s, Arc)
            and abs(s.radius - 0.2448) < 1e-3]
    assert len(arcs) == 1  # the short arc, whole or trimmed
    i = arcs[0]
    assert not (isinstance(out[i - 1], Blend) and isinstance(out[i + 1], Blend))
    # Since a stop gives the lines the full snap back (``lookahead.PRACTICAL_STOP``), no
    # corner of this chain pays for its blend: every one is declined.
    assert not any(isinstance(s, Blend) for s in out)


@pytest.mark.parametrize("seed", range(1, 21))
def test_random_line_arc_chains_are_never_slower_than_exact_stop(seed):
    rng = np.random.default_rng(seed)
    for _ in range(max(CASES // 1000, 3)):
        text, _ = random_chain(rng, 12)
        blended_and_stopped(text)


def noisy_program(noise: float, radius: float, n: int = 1000, step: float = 0.05,
                  seed: int = 3) -> str:
    """A straight (radius 0) or circular path, a point every ``step`` mm, each moved
    sideways by up to +-``noise`` mm; tolerance 0.01 mm."""
    rng = np.random.default_rng(seed)
    s = np.arange(1, n + 1) * step
    off = rng.uniform(-noise, noise, n)
    if radius:
        x, y = (radius + off) * np.sin(s / radius), radius - (radius + off) * np.cos(s / radius)
    else:
        x, y = s, off
    return "G21 G64 P0.01 F6000\n" + "".join(f"G1 X{a:.6f} Y{b:.6f}\n" for a, b in zip(x, y)) \
        + "M2\n"


def feed_minima(planned) -> int:
    """Local minima of the sampled feed, the final stop excluded."""
    f = rows_of(planned).feed
    inner = f[1:-1]
    minima = (inner < f[:-2]) & (inner <= f[2:]) & (inner > 0)
    return int(np.sum(minima))


def test_cam_noise_on_a_straight_path_does_not_make_the_feed_oscillate():
    """+-0.002 mm of lateral noise every 0.05 mm, tolerance 0.01: merged within half the
    tolerance, the path runs at the programmed feed nearly all the way, with at most two
    feed minima (the clean path has none) and within 25 % of the clean cycle time."""
    clean = plan(gcode.parse_text(noisy_program(0.0, 0.0)).segments, STIFF, "smooth")
    segments = gcode.parse_text(noisy_program(0.002, 0.0)).segments
    noisy = plan(segments, STIFF, "smooth")
    unmerged = plan(segments, STIFF, "smooth", blend=False)
    assert feed_minima(clean) == 0
    assert feed_minima(noisy) <= 2
    assert noisy.duration <= 1.25 * clean.duration
    assert noisy.duration < 0.5 * unmerged.duration
    p = rows_of(noisy).position
    assert np.max(distance_to_program(p, segments)) <= 0.01 + 1e-6


def test_cam_noise_on_a_gentle_arc_costs_little_and_does_not_oscillate():
    """The same noise on an arc of radius 200 mm: at most three feed minima and within
    75 % of the clean arc's time (the merged chords are shorter there than on a line)."""
    clean = plan(gcode.parse_text(noisy_program(0.0, 200.0)).segments, STIFF, "smooth")
    noisy = plan(gcode.parse_text(noisy_program(0.002, 200.0)).segments, STIFF, "smooth")
    assert feed_minima(noisy) <= 3
    assert noisy.duration <= 1.75 * clean.duration


def _axis_snap(p: np.ndarray, period=PERIOD) -> float:
    return float(np.abs(np.diff(p, 4, axis=0)).max()) / period**4


@pytest.mark.parametrize("angle, tol", [(2, 0.01), (2, 0.1), (5, 0.1), (10, 0.1), (10, 0.5),
                                        (20, 0.5), (30, 0.5), (45, 0.5)])
def test_axis_snap_through_a_blended_corner_stays_within_the_snap_limit(angle, tol):
    """Line, blend, line from rest to rest: every junction is G3, so the fourth differences
    of the positions (a B-spline average of the snap over 4 periods, never above its
    largest value) show the blend's snap. 1 % covers the arc-length table's interpolation
    (~1e-9 of the blend's length, times 16 / h^4) and float rounding."""
    a = math.radians(angle)
    text = (f"G21 G90 G64 P{tol} G1 X10 F3000\n"
            f"X{10 + 10 * math.cos(a):.6f} Y{10 * math.sin(a):.6f}\n")
    planned = plan(gcode.parse_text(text).segments, LIMITS, "smooth")
    assert _blends(planned)
    assert _axis_snap(rows_of(planned).position) <= LIMITS.snap * 1.01


def test_arc_length_derivatives_of_a_blend_match_finite_differences():
    from planner.caps import arc_length_derivatives
    """p3 and p4 (arc-length derivatives from the Bezier's u-derivatives) against central
    differences of p2 and p3 in s (s(u) by the trapezoid rule on 20001 points) on a blend
    next to a helix (curvature, its rate and torsion all vary)."""
    text = "G21 G64 P0.01 F6000\nG1 X10\nG3 X20 Y10 Z2 I0 J10\nG1 X20 Y20 Z5\nM2\n"
    blend = next(s for s in blend_corners(gcode.parse_text(text).segments, STIFF, PERIOD)
                 if isinstance(s, Blend))
    u = np.linspace(0.05, 0.95, 7)
    d = [blend._eval(u, n) for n in range(1, 5)]
    p1, p2, p3, p4 = arc_length_derivatives(*d)
    h = 1e-3 * blend.length
    # s at each u by quadrature of |B'|, then p3 by central differences of p2 in s
    grid = np.linspace(0.0, 1.0, 20001)
    speed = np.linalg.norm(blend._eval(grid, 1), axis=1)
    s_grid = np.concatenate(([0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(grid))))
    s_u = np.interp(u, grid, s_grid)
    for n, (lower, upper) in enumerate(((p2, p3), (p3, p4))):
        def at(s):
            uu = np.interp(s, s_grid, grid)
            return arc_length_derivatives(*[blend._eval(uu, m) for m in range(1, 5)])[n + 1]
        fd = (at(s_u + h) - at(s_u - h)) / (2 * h)
        scale = np.linalg.norm(upper, axis=1).max()
        assert np.abs(fd - upper).max() <= 1e-4 * scale
    assert np.allclose(np.linalg.norm(p1, axis=1), 1.0)
    assert np.abs((p1 * p2).sum(axis=1)).max() <= 1e-9 * np.linalg.norm(p2, axis=1).max()


def _kinked_rows(planned, n_rows: int, period=PERIOD, reach: int = 3) -> np.ndarray:
    """Rows within ``reach`` periods of a block boundary where the path turns or its
    curvature vector jumps (a corner or a line-arc junction left to the junction limit)."""
    mask = np.zeros(n_rows, dtype=bool)
    blocks = [b for b in planned.blocks if b.profile is not None]
    for a, b in zip(blocks, blocks[1:]):
        t_a = end_tangent(a.segments[-1], True)
        t_b = end_tangent(b.segments[0], False)
        bend = curvature_vector(b.segments[0], False) - curvature_vector(a.segments[-1], True)
        if np.linalg.norm(t_b - t_a) > 1e-9 or np.linalg.norm(bend) > 1e-9:
            i = int(round(b.start / period))
            mask[max(i - reach, 0):i + reach + 1] = True
    return mask


def test_random_line_arc_chains_keep_the_axis_snap_on_curves_within_the_limit():
    """Fourth differences of the sampled positions (a B-spline average of the snap over 4
    periods, never above its largest value) within S + 1 % (the arc-length table's
    interpolation and rounding), away from unblended junctions: a kink is passed at a
    practical stop whose velocity step (up to S T^3, ``planner.junction``) shows as up
    to 2 S in a fourth difference, a curvature jump at a few mm/s steps the acceleration
    by up to S T^2 (measured: up to 1.05 S); the curve caps do not cover those."""
    rng = np.random.default_rng(7)
    curved = 0
    for _ in range(max(CASES // 2000, 3)):
        text, _ = random_chain(rng, 12)
        planned = plan(gcode.parse_text(text).segments, LIMITS, "smooth")
        p = rows_of(planned).position
        snap = np.abs(np.diff(p, 4, axis=0)).max(axis=1) / PERIOD**4
        keep = ~_kinked_rows(planned, len(p))[2:-2]
        assert snap[keep].max() <= LIMITS.snap * 1.01
        curved += sum(isinstance(s, (Arc, Blend)) for b in planned.blocks for s in b.segments)
    assert curved > 0
