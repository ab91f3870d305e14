"""Lookahead: feeds carried through junctions, equal to a whole-program pass."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

import gcode
from gcode.segments import Line
from planner import InfeasibleProfile, plan_profile, reach
from planner.caps import KINK_SNAP_SHARE
from planner.junction import N3_PEAK, N3_SLOPE, junction_feed
from planner.limits import Limits
from planner.lookahead import PRACTICAL_STOP, lookahead
from planner.samples import Samples
from planner.trajectory import plan, sample

LIMITS = Limits(feed=100.0, accel=1000.0, jerk=30000.0, snap=1.0e6, rapid=200.0)
PERIOD = 0.001
FAMILIES = ("smooth", "scurve", "trapezoid")
CASES = int(os.environ.get("JOUNCE_RANDOM_CASES", "10000"))


def rows_of(planned) -> Samples:
    return Samples.concat(list(sample(planned, PERIOD)))


def chain(points, feed_mm_min=6000.0) -> str:
    body = "".join(f"G1 X{x:.6f} Y{y:.6f}\n" for x, y in points)
    return f"G21 G64 F{feed_mm_min:g}\n{body}M2\n"


@pytest.mark.parametrize("family", FAMILIES)
def test_a_chain_of_collinear_segments_runs_as_fast_as_one_move(family):
    one = plan(gcode.parse_text("G1 X20 F6000\nM2\n").segments, LIMITS, family)
    many = plan(gcode.parse_text(chain([(0.01 * i, 0) for i in range(1, 2001)])).segments,
                LIMITS, family)
    assert len(many.blocks) == 1 and len(many.blocks[0].segments) == 2000
    assert many.duration == pytest.approx(one.duration, abs=PERIOD)
    assert many.peak_feed == pytest.approx(100.0, rel=1e-12)


def test_a_chain_of_0_002_mm_segments_reaches_full_feed():
    text = chain([(0.002 * i, 0.001 * i) for i in range(1, 20001)])
    planned = plan(gcode.parse_text(text).segments, LIMITS, "smooth")
    assert planned.peak_feed == pytest.approx(100.0, rel=1e-12)
    rows = rows_of(planned)
    np.testing.assert_array_equal(rows.position[-1], [40.0, 20.0, 0.0])


def test_exact_stop_stops_at_every_segment_end_and_takes_longer():
    text = chain([(1.0 * i, 0) for i in range(1, 11)])
    flowing = plan(gcode.parse_text(text).segments, LIMITS, "smooth")
    stopping = plan(gcode.parse_text(text).segments, LIMITS, "smooth", exact_stop=True)
    assert len(stopping.blocks) == 10
    assert all(b.v0 == 0.0 and b.v1 == 0.0 for b in stopping.blocks)
    assert stopping.duration > 1.5 * flowing.duration


def test_g61_stops_where_it_is_in_force_and_g64_flows_again():
    text = "G21 F6000\nG61\nG1 X1\nG1 X2\nG64\nG1 X3\nG1 X4\nM2\n"
    planned = plan(gcode.parse_text(text).segments, LIMITS, "smooth")
    lines = [(b.line, b.v0, b.v1) for b in planned.blocks]
    # X1 and X2 stop at their ends; X3 and X4 (G64) form one run.
    assert [line for line, _, _ in lines] == [3, 4, 6]
    assert lines[0][2] == 0.0 and lines[1][2] == 0.0 and lines[2][1] == 0.0


def test_a_new_feed_rate_never_lets_a_block_exceed_its_own_f():
    text = "G21\nG1 X40 F3000\nG1 X80 F6000\nG1 X120 F1200\nM2\n"
    planned = plan(gcode.parse_text(text).segments, LIMITS, "smooth")
    feeds = [50.0, 100.0, 20.0]
    rows = rows_of(planned)
    for block, feed in zip(planned.blocks, feeds):
        assert block.profile.peak_feed <= feed * (1 + 1e-12)
        inside = (rows.t >= block.start) & (rows.t < block.start + block.duration)
        assert rows.feed[inside].max() <= feed * (1 + 1e-9)
    # The faster block reaches its F: 40 mm is enough to go 50 -> 100 -> 20 mm/s
    # (about 9 mm up and 9 mm down).
    assert planned.blocks[1].profile.peak_feed == pytest.approx(100.0, rel=1e-12)
    assert planned.blocks[0].v1 == pytest.approx(50.0, rel=1e-12)
    assert planned.blocks[1].v1 == pytest.approx(20.0, rel=1e-12)


def test_a_line_into_a_tangent_arc_limits_the_junction_by_the_curvature_jump():
    # Line along +X into a CCW quarter arc of radius 5 tangent to it.
    text = "G21 G17 F6000\nG1 X10\nG3 X15 Y5 I0 J5\nM2\n"
    # Unblended (G64 blends this junction: tests/test_blend_arcs.py).
    planned = plan(gcode.parse_text(text).segments, LIMITS, "smooth", blend=False)
    first, second = planned.blocks
    # The acceleration steps by k v^2 (k = 0.2) and the jerk by |p3| v^3 = k^2 v^3 (the
    # arc's p3 against the line's 0): the fourth differences show up to
    # (2/3) (k v^2 / T^2 + k^2 v^3 / T), kept within KINK_SNAP_SHARE S (planner.junction)
    v = first.v1
    k, T = 0.2, 1e-3
    assert N3_SLOPE * k * v * v / T ** 2 + N3_PEAK * k * k * v ** 3 / T == pytest.approx(
        KINK_SNAP_SHARE * 1.0e6, rel=1e-9)
    assert 0.86 < v < 0.87
    assert second.v0 == first.v1


def test_consecutive_helix_turns_form_one_run():
    text = "G21 G17 F1200\nG1 X5\n" + "".join(f"G2 X5 Y0 Z-{k} I-5 J0\n" for k in (1, 2, 3))
    text += "M2\n"
    planned = plan(gcode.parse_text(text).segments, LIMITS, "smooth")
    assert [len(b.segments) for b in planned.blocks] == [1, 3]


def test_an_unblended_right_angle_corner_is_practically_a_stop():
    text = "G21 F6000\nG1 X10\nG1 Y10\nM2\n"
    segments = gcode.parse_text(text).segments
    planned = plan(segments, LIMITS, "smooth", blend=False)
    # |t2 - t1| = sqrt(2), the velocity step v sqrt(2) shows in the fourth differences as
    # 2 v sqrt(2) / T^3, within KINK_SNAP_SHARE S: v = 0.1 S T^3 / (2 sqrt(2)) = 3.5e-5 mm/s,
    # below PRACTICAL_STOP: the tool stops there, and both lines run with the full snap.
    limit = junction_feed(segments[0], segments[1], LIMITS, PERIOD, "smooth")
    assert limit == pytest.approx(KINK_SNAP_SHARE * 1.0e6 * 1e-9 / (2 * math.sqrt(2)),
                                  rel=1e-12)
    assert limit < PRACTICAL_STOP
    assert planned.blocks[0].v1 == 0.0
    assert [b.caps.snap for b in planned.blocks] == [LIMITS.snap, LIMITS.snap]


def test_an_s_curve_stops_at_a_kink_a_smooth_profile_passes_slowly():
    # An S-curve's jerk steps to its limit as it leaves a junction, so the velocity step
    # of a kink has no jerk to spare; a smooth profile's jerk starts from zero.
    text = "G21 F6000\nG1 X10\nG1 X20 Y0.01\nM2\n"
    segments = gcode.parse_text(text).segments
    smooth = plan(segments, LIMITS, "smooth", blend=False)
    scurve = plan(segments, LIMITS, "scurve", blend=False)
    # the smooth profile: 2 v |dt| / T^3 within KINK_SNAP_SHARE S, |dt| = 0.001 (nearly)
    dt = np.linalg.norm(np.array([10.0, 0.01, 0.0]) / math.hypot(10.0, 0.01) - [1.0, 0, 0])
    assert smooth.blocks[0].v1 == pytest.approx(KINK_SNAP_SHARE * 1e6 * 1e-9 / (2 * dt),
                                                rel=1e-12)
    assert scurve.blocks[0].v1 == 0.0
    for planned in (smooth, scurve):
        p = rows_of(planned).position
        assert np.max(np.abs(np.diff(p, 3, axis=0))) / PERIOD**3 <= LIMITS.jerk * (1 + 1e-6)


def _whole_program_feeds(units, family):
    """Backward and forward passes over all runs at once (reference for the streaming queue)."""
    n = len(units)
    back = [0.0] * (n + 1)
    for i in range(n - 1, -1, -1):
        u = units[i]
        if u.dwell is not None:
            back[i] = 0.0
            continue
        c = u.caps

        def r(w):
            return reach(family, u.length, w, c.feed, c.accel, c.jerk, c.snap)

        # Highest entry feed that can brake to some w in [0, back[i + 1]]: reach(w) is
        # checked densely over that interval here, not only at its ends.
        ws = np.linspace(0.0, back[i + 1], 41)
        back[i] = min(u.junction, max(r(float(w)) for w in ws))
    v = 0.0
    out = []
    for i, u in enumerate(units):
        if u.dwell is not None:
            out.append((0.0, 0.0))
            v = 0.0
            continue
        c = u.caps

        def fits(w):
            try:
                plan_profile(family, u.length, v, w, c.feed, c.accel, c.jerk, c.snap)
            except InfeasibleProfile:
                return False
            return True

        v1 = min(back[i + 1], reach(family, u.length, v, c.feed, c.accel, c.jerk, c.snap))
        if not fits(v1):
            # Braking to back[i + 1] does not fit but braking to rest does: the highest
            # feasible end feed below it, by bisection on the planner's own verdict.
            lo, hi = 0.0, v1
            assert fits(lo)
            while hi - lo > 1e-13 * v1:
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if fits(mid) else (lo, mid)
            v1 = lo
        out.append((v, v1))
        v = v1
    return out


def _random_program(rng, blocks: int) -> str:
    lines = ["G21 G17 G64"]
    x = y = z = 0.0
    heading = 0.0
    for _ in range(blocks):
        kind = rng.choice(["line", "line", "tangent", "arc", "dwell", "feed"])
        length = 10 ** rng.uniform(-3, 1.3)
        if kind == "feed":
            lines.append(f"F{rng.uniform(300, 9000):.1f}")
            continue
        if kind == "dwell":
            lines.append("G4 P0.01")
            continue
        if kind in ("line", "tangent"):
            if kind == "line":
                heading += rng.choice([0.0, 1e-4, rng.uniform(-math.pi, math.pi)])
            x += length * math.cos(heading)
            y += length * math.sin(heading)
            z += rng.choice([0.0, 0.0, rng.uniform(-1, 1)]) * length * 0.1
            lines.append(f"G1 X{x:.9f} Y{y:.9f} Z{z:.9f}")
        else:
            r = 10 ** rng.uniform(-0.5, 1.2)
            cw = rng.random() < 0.5
            sweep = rng.uniform(0.1, 3.0)
            # Centre to the left (CCW) or right (CW) of the current heading: tangent entry.
            side = -1.0 if cw else 1.0
            cx = x - side * r * math.sin(heading)
            cy = y + side * r * math.cos(heading)
            start_angle = math.atan2(y - cy, x - cx)
            end_angle = start_angle + side * sweep
            ex, ey = cx + r * math.cos(end_angle), cy + r * math.sin(end_angle)
            lines.append(f"{'G2' if cw else 'G3'} X{ex:.9f} Y{ey:.9f} I{cx - x:.9f} J{cy - y:.9f}")
            x, y = float(f"{ex:.9f}"), float(f"{ey:.9f}")
            heading = end_angle + (-math.pi / 2 if cw else math.pi / 2)
    lines.append("M2")
    return "F3000\n" + "\n".join(lines) + "\n"


@pytest.mark.parametrize("family", FAMILIES)
def test_streaming_lookahead_equals_a_whole_program_pass(family):
    rng = np.random.default_rng(7)
    for _ in range(max(CASES // 1000, 3)):
        program = gcode.parse_text(_random_program(rng, 60))
        streamed = list(lookahead(program.segments, LIMITS, family, PERIOD))
        units = [u for u, _, _ in streamed]
        reference = _whole_program_feeds(units, family)
        got = [(v0, v1) for _, v0, v1 in streamed]
        assert len(got) == len(reference)
        for mine, theirs in zip(got, reference):
            assert mine == pytest.approx(theirs, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("family", FAMILIES)
def test_random_programs_hold_limits_continuity_and_time_bounds(family):
    rng = np.random.default_rng(11)
    for _ in range(max(CASES // 2000, 3)):
        program = gcode.parse_text(_random_program(rng, 40))
        planned = plan(program.segments, LIMITS, family)
        stopped = plan(program.segments, LIMITS, family, exact_stop=True)
        assert planned.duration <= stopped.duration * (1 + 1e-12)
        # Independent lower bound: every run at its cap all the way, dwells as given.
        bound = sum(b.duration if b.profile is None else b.path.length / b.caps.feed
                    for b in planned.blocks)
        assert planned.duration >= bound * (1 - 1e-12)
        rows = rows_of(planned)
        for prev, nxt in zip(planned.blocks, planned.blocks[1:]):
            assert prev.v1 == nxt.v0
            if prev.profile is not None:
                assert prev.profile.evaluate(np.array([prev.duration]))[1][0] == pytest.approx(
                    prev.v1, abs=1e-9 * LIMITS.feed)
            if nxt.profile is not None:
                s, v, a, j, _ = nxt.profile.evaluate(np.array([0.0]))
                assert v[0] == pytest.approx(nxt.v0, abs=1e-9 * LIMITS.feed)
                # Profiles start from zero acceleration (and jerk, for smooth); where a
                # family steps a derivative at a phase start, evaluate gives the new value.
                if family != "trapezoid":
                    assert a[0] == 0.0
                if family == "smooth":
                    assert j[0] == 0.0
        for block in planned.blocks:
            if block.profile is None:
                continue
            inside = (rows.t >= block.start) & (rows.t < block.start + block.duration)
            c = block.caps
            assert np.all(rows.feed[inside] <= c.feed * (1 + 1e-9))
            assert np.all(np.abs(rows.accel[inside]) <= c.accel * (1 + 1e-9))
            if family != "trapezoid":
                assert np.all(np.abs(rows.jerk[inside]) <= c.jerk * (1 + 1e-9))
        np.testing.assert_array_equal(rows.position[-1], planned.final_position)
        assert rows.feed[-1] == 0.0
        # Feed and acceleration continuous row to row; jerk too for smooth.
        assert np.max(np.abs(np.diff(rows.feed))) <= LIMITS.accel * PERIOD * (1 + 1e-9)
        if family != "trapezoid":
            assert np.max(np.abs(np.diff(rows.accel))) <= LIMITS.jerk * PERIOD * (1 + 1e-9)
        if family == "smooth":
            assert np.max(np.abs(np.diff(rows.jerk))) <= LIMITS.snap * PERIOD * (1 + 1e-9)


def test_junction_feed_of_collinear_lines_is_unlimited_and_of_a_reversal_tiny():
    a = Line(np.zeros(3), np.array([1.0, 0, 0]), 10.0, 1)
    b = Line(np.array([1.0, 0, 0]), np.array([2.0, 0, 0]), 10.0, 2)
    back = Line(np.array([1.0, 0, 0]), np.zeros(3), 10.0, 2)
    assert junction_feed(a, b, LIMITS, 1e-3) == math.inf
    assert junction_feed(a, back, LIMITS, 1e-3) == pytest.approx(
        KINK_SNAP_SHARE * 1.0e6 * 1e-9 / (2 * 2))


def test_a_nurbs_segment_is_split_and_planned_on_the_curve_by_the_lookahead():
    import json
    from pathlib import Path

    from gcode.nurbs import Nurbs, NurbsCurve
    from planner.nurbs import NurbsPiece, split

    path = (Path(__file__).resolve().parents[2] / "shared" / "reference" / "nurbs" / "curves"
            / "butterfly.json")
    if not path.exists():
        pytest.skip(f"reference curve {path} not present")
    data = json.loads(path.read_text())
    points = np.array(data["control_points"], dtype=float)
    points = np.column_stack([points, np.zeros(len(points))])  # the butterfly is planar
    curve = NurbsCurve(data["degree"], points, data["weights"], data["knots"])
    seg = Nurbs(curve, 100.0, 1)
    planned = plan([seg], LIMITS, "smooth")
    pieces = [s for b in planned.blocks for s in b.segments]
    assert all(isinstance(p, NurbsPiece) for p in pieces)
    assert len(pieces) == len(split(seg, LIMITS, PERIOD, 0.001))
    rows = rows_of(planned)
    np.testing.assert_array_equal(rows.position[-1], seg.end)
    assert sum(p.length for p in pieces) == pytest.approx(382.859558, abs=1e-6)
    # Every row is on the curve: its distance to a dense sampling of the curve is tiny.
    dense = seg.point(np.linspace(0.0, seg.length, 200001))
    sample_rows = rows.position[:: max(len(rows.position) // 150, 1)]
    gaps = [np.min(np.linalg.norm(dense - p, axis=1)) for p in sample_rows]
    assert max(gaps) < 1e-3  # dense spacing 1.9e-3 mm: the nearest sample is within half


def test_an_unblended_corner_steps_the_axis_jerk_by_no_more_than_snap_times_period():
    """The jerk a kink adds within one period stays within S T, what the profile's own
    jerk may change by in a period: the sampled axis jerk steps by at most 2 S T."""
    text = "G21 F6000\nG1 X10\nG1 Y10\nG1 X20 Y10.2\nM2\n"
    planned = plan(gcode.parse_text(text).segments, LIMITS, "smooth", blend=False)
    p = rows_of(planned).position
    jerk = np.diff(p, 3, axis=0) / PERIOD**3
    assert np.abs(np.diff(jerk, axis=0)).max() <= 2 * LIMITS.snap * PERIOD * 1.001


def test_a_curvature_jump_of_rounding_size_is_none_and_a_real_one_stays():
    from gcode.segments import Arc
    from planner import junction as Jn
    from planner.blend import blend_corners

    def arc(start, centre, sweep, feed=50.0):
        r = math.hypot(start[0] - centre[0], start[1] - centre[1])
        angle = math.atan2(start[1] - centre[1], start[0] - centre[0]) + sweep
        end = np.array([centre[0] + r * math.cos(angle), centre[1] + r * math.sin(angle),
                        start[2]])
        return Arc(np.asarray(start, float), end, np.asarray(centre, float), 17, sweep, feed,
                   1)

    # one circle in two arcs: the same curvature vector, to rounding
    first = arc([5.3, 0.7, 0.0], [0.1, 0.2, 0.0], 0.9)
    second = arc(first.end, [0.1, 0.2, 0.0], 0.8)
    turn, bend = Jn.turn_and_bend(first, second)
    assert bend is Jn._ZERO and not turn.any()
    # radius 5 into radius 5.0001, tangent: a jump of |1/5 - 1/5.0001| = 4.0e-6 /mm
    centre = first.end + (np.array([0.1, 0.2, 0.0]) - first.end) * (5.0001 / first.radius)
    bigger = arc(first.end, centre, 0.5)
    _, bend = Jn.turn_and_bend(first, bigger)
    jump = abs(1.0 / first.radius - 1.0 / bigger.radius)
    assert float(np.linalg.norm(bend)) == pytest.approx(jump, rel=1e-6)
    # a blend and an arc it meets share the curvature at their junction, worked out apart:
    # in inch.ngc one such pair differs by rounding, which must read as no jump
    from pathlib import Path

    program = Path(__file__).resolve().parent.parent / "samples" / "inch.ngc"
    pieces = list(blend_corners(list(gcode.parse_file(program).segments), Limits(), 0.001))
    meets = [(a, b) for a, b in zip(pieces, pieces[1:])
             if {type(a).__name__, type(b).__name__} & {"Blend"} and
             (isinstance(a, Arc) or isinstance(b, Arc))]
    rounding = 0
    for a, b in meets:
        raw = float(np.linalg.norm(Jn.curvature_vector(b, False) - Jn.curvature_vector(a, True)))
        if raw < 1e-12:
            rounding += raw > 0.0
            assert Jn.turn_and_bend(a, b)[1] is Jn._ZERO
    assert rounding >= 1
