"""The planner's shortcuts give the very floats of the plain code they replace.

* ``junction._norm``: ``float(np.linalg.norm(v))`` of a 3-vector, bit for bit (and
  ``Line.length`` the same way).
* ``caps._varying``: the room with its constant products hoisted, against the inline
  formula it replaced (kept here as the reference).
* ``blend._duration``: ``plan_profile(...).duration``, looked up when repeated; a signed
  zero feed is never looked up (``-0.0 == 0.0`` as a dict key).
* ``junction_feed`` / ``run_kicks_fit`` given ``turned`` agree with computing it, with
  and without axis limits; the cached ``limited`` / ``has_axis_limits`` follow the fields;
  ``junction_feed`` of two plain lines (one budget, taken directly) is the general code's;
  ``turn_and_bend`` of lines and line blends (no curvature on either side: no bend).
* ``profile_duration``: ``plan_profile(...).duration`` without the profile, bit for bit.
* ``Run.length`` (summed in order) is ``float(ends[-1])`` (``np.cumsum``); a trimmed
  line's ends are ``Line.point``'s.
* the stored line-shape table is the computed one; ``rotary_budgets`` of moves that turn
  no rotary axis is empty without looking at their rates.
* ``build_profile``'s buffer (five slices through ``fromiter``) is the one of the list it
  sliced before; the rest-to-rest snap's ``Caps`` is ``dataclasses.replace``'s.
* ``end_tangent`` of an arc (scalars) is ``Arc.tangent`` at its ends (numpy), bit for bit.
* ``Limits``' kept hash is the dataclass's hash of its fields.
* lines, arcs and corner candidates come out of their compact pickles as themselves.
"""

from __future__ import annotations

import dataclasses
import math
import random

import numpy as np
import pytest

import gcode
from planner import blend, caps, junction, plan_profile, reach
from planner.caps import Caps
from planner.limits import AxisLimits, Limits

INF = math.inf


def test_norm_is_numpy_norm_bit_for_bit():
    rng = np.random.default_rng(3)
    vectors = [np.zeros(3), np.array([1e-300, 0.0, 0.0]), np.array([1e150, -1e150, 3.0])]
    vectors += list(rng.normal(size=(2000, 3)) * 10.0 ** rng.integers(-12, 6, size=(2000, 1)))
    for v in vectors:
        want = float(np.linalg.norm(v))
        assert junction._norm(v) == want
        # and a line's length, worked out the same way
        start = rng.uniform(-500.0, 500.0, 3)
        line = gcode.segments.Line(start, start + v, 100.0, 1)
        assert line.length == float(np.linalg.norm(line.end - line.start))


def _plain_room(k, k_s, A, J, share_j, v):
    kv2 = k * v * v
    a_t = math.sqrt(A * A - kv2 * kv2) if A * A > kv2 * kv2 else -1.0
    if not math.isfinite(J):
        return a_t, INF
    reserved = share_j * J + k * k * v ** 3
    if reserved >= J:
        return -1.0, -1.0
    normal = math.sqrt(J * J - reserved * reserved) - k_s * v ** 3
    if normal < 0.0:
        return -1.0, -1.0
    if k * v > 0.0:
        a_t = min(a_t, normal / (3.0 * k * v))
    coupling = 3.0 * k * v * max(a_t, 0.0) + k_s * v ** 3
    return a_t, math.sqrt(max(J * J - coupling * coupling, 0.0)) - k * k * v ** 3


def test_varying_room_is_the_inline_formula():
    rnd = random.Random(5)
    checked = 0
    for _ in range(300):
        k = 10.0 ** rnd.uniform(-4, 2)
        k_s = 10.0 ** rnd.uniform(-6, 3)
        A = 10.0 ** rnd.uniform(2, 4)
        J = rnd.choice([INF, 10.0 ** rnd.uniform(3, 6)])
        share_a, share_j = rnd.uniform(0.1, 0.9), rnd.uniform(0.1, 0.9)
        room, need_a, need_j = caps._varying(k, k_s, A, J, share_a, share_j)
        assert need_a == share_a * A and need_j == share_j * J * (1.0 - 1e-9)
        for v in [0.0] + [10.0 ** rnd.uniform(-2, 3) for _ in range(30)]:
            assert room(v) == _plain_room(k, k_s, A, J, share_j, v)
            checked += 1
    assert checked == 300 * 31


def test_duration_lookup_is_plan_profile():
    c = Caps(100.0, 1000.0, 30000.0, 1e6)
    blend._DURATIONS.clear()
    cases = [(2.5, 0.0, 0.0), (2.5, 0.0, 0.0), (0.7, 12.0, 3.0), (0.7, 12.0, 3.0), (5.0, 40.0, 0.0)]
    for length, v0, v1 in cases:
        want = plan_profile("smooth", length, v0, v1, c.feed, c.accel, c.jerk, c.snap).duration
        assert blend._duration("smooth", length, v0, v1, c) == want
    assert len(blend._DURATIONS) == 3
    # a signed zero is planned (its result may differ in sign-sensitive paths), not stored
    blend._duration("smooth", 3.0, -0.0, 0.0, c)
    assert ("smooth", 3.0, 0.0, 0.0, c.feed, c.accel, c.jerk, c.snap) not in blend._DURATIONS
    assert len(blend._DURATIONS) == 3


def test_limited_caches_follow_the_fields():
    free = AxisLimits()
    slow = AxisLimits(acceleration=500.0)
    assert not free.limited and slow.limited
    assert dataclasses.replace(free, jerk=1e4).limited
    limits = Limits()
    assert not limits.has_axis_limits
    assert dataclasses.replace(limits, axes=(free, slow, free)).has_axis_limits
    assert dataclasses.replace(limits, axes=(free, slow, free)) == \
        Limits(axes=(AxisLimits(), AxisLimits(acceleration=500.0), AxisLimits()))


def test_junction_feed_with_turned_is_the_same():
    text = "G21 G90 G1 F3000 X10 Y0\nX10 Y10\nX20 Y12 Z1\nG2 X30 Y12 I5 J0\nG1 X30 Y0\nX29 Y-0.1\n"
    segments = gcode.parse_text(text).segments
    axes = (AxisLimits(velocity=80.0, acceleration=400.0), AxisLimits(jerk=8000.0), AxisLimits())
    pairs = list(zip(segments, segments[1:]))
    assert len(pairs) >= 5
    for limits in (Limits(), Limits(axes=axes)):
        for a, b in pairs:
            turned = junction.turn_and_bend(a, b)
            for family in ("smooth", "scurve", "trapezoid"):
                want = junction.junction_feed(a, b, limits, 1e-3, family)
                assert junction.junction_feed(a, b, limits, 1e-3, family, turned) == want
            for feed in (1.0, 50.0):
                assert junction.run_kicks_fit(a, b, feed, limits, 1e-3, 0.05, turned) == \
                    junction.run_kicks_fit(a, b, feed, limits, 1e-3, 0.05)


def test_junction_feed_of_plain_lines_is_the_general_codes(monkeypatch):
    # lines moving X, Y, Z alone without axis limits: one budget, taken directly
    rng = np.random.default_rng(9)
    limits, checked = Limits(), 0
    # the acceleration's, the jerk's and the snap's budget each the binding one
    binding = [limits, Limits(accel=1e5, jerk=1e5, snap=1e12),
               Limits(accel=1e5, jerk=1e9, snap=1e6)]
    for trial in range(600):
        a = gcode.segments.Line(rng.uniform(-50.0, 50.0, 3), rng.uniform(-50.0, 50.0, 3),
                                float(rng.uniform(5.0, 200.0)), 1)
        step = rng.normal(size=3) * 10.0 ** rng.uniform(-3.0, 1.0)
        if trial % 10 == 0:
            step = (a.end - a.start) * 0.5  # straight on: no turn
        if trial % 10 == 1:
            step = (a.end - a.start) * 0.5 + 1e-13  # a turn of rounding size
        b = gcode.segments.Line(a.end, a.end + step, a.feed, 2)
        for family in ("smooth", "scurve", "trapezoid"):
            for period in (1e-3, 2.5e-4, 7e-4):  # 7e-4: T ** 3 is not T * T * T
                lims = binding[trial % 3]
                fast = junction.junction_feed(a, b, lims, period, family)
                with monkeypatch.context() as m:
                    m.setattr(junction, "_plain_lines", lambda *args: False)
                    general = junction.junction_feed(a, b, lims, period, family)
                assert fast == general or (math.isnan(fast) and math.isnan(general))
                checked += math.isfinite(fast) and fast > 0.0
    assert checked > 1000
    # what is not a plain line pair takes the general code
    rotary = gcode.segments.Line(np.zeros(3), np.ones(3), 10.0, 1, rotary=np.zeros((2, 3)))
    line = gcode.segments.Line(np.ones(3), np.array([2.0, 1.0, 1.0]), 10.0, 2)
    assert not junction._plain_lines(rotary, line, limits)
    assert not junction._plain_lines(line, line, Limits(axes=(AxisLimits(velocity=5.0),
                                                              AxisLimits(), AxisLimits())))
    assert junction._plain_lines(line, line, limits)


def test_a_line_corners_candidate_from_the_kernel_is_the_python_codes(monkeypatch):
    # kernel.line_candidate (junction feed, turn, blend distance, shape) against the Python
    # code of _candidate, field for field, bit for bit: straight on, turns of rounding
    # size and within the tangent chord, sharp ones up to reversals, short and long lines,
    # tight and loose tolerances, the three budgets binding and periods whose cube is not
    # T * T * T
    from planner.kernel import kernel
    if kernel is None:
        pytest.skip("the compiled kernel is not built here")
    rng = np.random.default_rng(2200)
    binding = [Limits(), Limits(accel=1e5, jerk=1e5, snap=1e12),
               Limits(accel=1e5, jerk=1e9, snap=1e6)]
    made = asked = 0
    for trial in range(3000):
        a = gcode.segments.Line(rng.uniform(-50.0, 50.0, 3), rng.uniform(-50.0, 50.0, 3),
                                float(rng.uniform(5.0, 200.0)), 1)
        a = gcode.segments.Line(a.start, a.start + (a.end - a.start) *
                                10.0 ** rng.uniform(-4.0, 0.0), a.feed, 1)
        along = a.end - a.start
        step = rng.normal(size=3) * 10.0 ** rng.uniform(-3.0, 1.0)
        kind = trial % 8
        if kind == 0:
            step = along * 0.5  # straight on
        elif kind == 1:
            step = along * 0.5 + 1e-13  # a turn of rounding size
        elif kind == 2:
            step = along * 0.5 + np.cross(along, rng.normal(size=3)) * 1e-7  # tangent-ish
        elif kind == 3:
            step = -along * rng.uniform(0.1, 2.0) + rng.normal(size=3) * 1e-6  # reversal
        elif kind >= 5:  # CAM: a turn of a few degrees at most
            side = np.cross(along, rng.normal(size=3))
            side *= np.linalg.norm(along) / np.linalg.norm(side)
            step = (along + side * 10.0 ** rng.uniform(-3.0, -0.7)) * rng.uniform(0.2, 5.0)
        b = gcode.segments.Line(a.end, a.end + step, float(rng.uniform(5.0, 200.0)), 2)
        tol = float(10.0 ** rng.uniform(-4.0, 0.0))
        period = (1e-3, 2.5e-4, 7e-4)[trial % 3]
        lims = binding[trial // 3 % 3]
        fast = blend._candidate(a, b, tol, lims, period, "smooth")
        with monkeypatch.context() as m:
            m.setattr(blend, "_line_geometry", lambda *args: None)
            plain = blend._candidate(a, b, tol, lims, period, "smooth")
        assert (fast is None) == (plain is None), trial
        if fast is not None:
            for name in ("kink", "d", "length", "lo_feed"):
                assert getattr(fast, name).hex() == getattr(plain, name).hex(), (trial, name)
            assert [x.hex() for x in fast.shape] == [x.hex() for x in plain.shape], trial
            assert fast.cap == plain.cap and fast.lines and fast.control is None
            made += 1
        geometry = blend._line_geometry(a, b, tol, lims, period, "smooth")
        assert geometry is not None
        kink = junction.junction_feed(a, b, lims, period, "smooth")
        assert geometry[0] == kink or (math.isnan(kink) and math.isnan(geometry[0]))
        asked += 1
    assert made > 1000 and asked == 3000
    # lines the kernel does not take: the Python code answers
    rotary = gcode.segments.Line(np.zeros(3), np.ones(3), 10.0, 1, rotary=np.zeros((2, 3)))
    line = gcode.segments.Line(np.ones(3), np.array([2.0, 1.0, 1.0]), 10.0, 2)
    assert blend._line_geometry(rotary, line, 0.01, Limits(), 1e-3, "smooth") is None
    assert blend._line_geometry(line, line, 0.01, Limits(), 1e-3, "scurve") is None
    ints = gcode.segments.Line(np.array([0, 0, 0]), np.array([1, 0, 0]), 10.0, 1)
    assert kernel.line_candidate(ints, line, 0.01, 1.0, 1.0, 1.0, 1e-3, 0.5, 0.5, 0.5) is None


def _plain_turn_and_bend(before, after):
    """``junction.turn_and_bend`` as it was, with a line's curvature vector a new zeros(3)."""
    def kappa(seg, at_end):
        return np.zeros(3) if isinstance(seg, gcode.segments.Line) else \
            junction.curvature_vector(seg, at_end)

    turn = junction.end_tangent(after, False) - junction.end_tangent(before, True)
    if junction._norm(turn) <= junction._TANGENT_CHORD:
        turn = junction._ZERO
    if isinstance(before, gcode.segments.Line) and isinstance(after, gcode.segments.Line):
        return turn, junction._ZERO
    k_after, k_before = kappa(after, False), kappa(before, True)
    bend = k_after - k_before
    if junction._norm(bend) <= junction.SAME_CURVATURE * max(junction._norm(k_after),
                                                             junction._norm(k_before)):
        bend = junction._ZERO
    return turn, bend


def test_turn_and_bend_of_lines_and_line_blends_is_the_plain_codes():
    rng = np.random.default_rng(12)
    kinds = set()
    for trial in range(400):
        corner = rng.uniform(-20.0, 20.0, 3)
        t_in, t_out = (v / np.linalg.norm(v) for v in rng.normal(size=(2, 3)))
        d = float(10.0 ** rng.uniform(-3.0, 0.0))
        line_in = gcode.segments.Line(corner - 3.0 * d * t_in, corner - d * t_in, 50.0, 1)
        line_out = gcode.segments.Line(corner + d * t_out, corner + 4.0 * d * t_out, 50.0, 2)
        made = blend.line_blend(corner, t_in, t_out, d, 50.0, 2)
        arc = gcode.segments.Arc(line_out.end, line_out.end + np.r_[1.0, 1.0, 0.0],
                                 line_out.end + np.r_[1.0, 0.0, 0.0], 17, -math.pi / 2,
                                 50.0, 3)
        # tangent and kinked junctions of a line and a line blend, lines, and arcs
        for before, after in ((line_in, made), (made, line_out), (line_out, made),
                              (made, line_in), (line_in, line_out), (line_out, arc),
                              (made, arc)):
            got, want = junction.turn_and_bend(before, after), _plain_turn_and_bend(before,
                                                                                    after)
            assert all(np.array_equal(g, w) for g, w in zip(got, want)), trial
            kinds.add((got[0] is junction._ZERO, got[1] is junction._ZERO))
    assert {(True, True), (False, True), (False, False)} <= kinds  # (turn, bend) zero
    zero = junction.curvature_vector(gcode.segments.Line(np.zeros(3), np.ones(3), 1.0, 1),
                                     True)
    assert zero is junction._ZERO and not zero.flags.writeable


def _random_block(rnd: random.Random) -> tuple:
    """(family, length, v0, v1, feed, A, J, S) of a random block whose boundary feeds it
    can meet: rest, or at most what it reaches from the other."""
    family = rnd.choice(["smooth", "scurve", "trapezoid"])
    feed = 10.0 ** rnd.uniform(0, 3)
    A, J, S = 10.0 ** rnd.uniform(2, 4), 10.0 ** rnd.uniform(3, 6), 10.0 ** rnd.uniform(5, 8)
    length = 10.0 ** rnd.uniform(-4, 2)
    v0 = rnd.choice([0.0, rnd.uniform(0.0, feed)])
    top = reach(family, length, v0, feed, A, J, S)
    v1 = rnd.choice([0.0, top, rnd.uniform(0.0, top)])
    if v1 < v0 and reach(family, length, v1, feed, A, J, S) < v0:
        v1 = v0
    return family, length, v0, v1, feed, A, J, S


def test_profile_duration_is_plan_profiles_duration_bit_for_bit():
    from planner import profile_duration

    rnd = random.Random(11)
    checked = 0
    for _ in range(3000):
        family, length, v0, v1, feed, A, J, S = _random_block(rnd)
        want = plan_profile(family, length, v0, v1, feed, A, J, S).duration
        assert profile_duration(family, length, v0, v1, feed, A, J, S) == want
        checked += 1
    assert checked == 3000
    with pytest.raises(ValueError, match="needs jmax"):
        profile_duration("smooth", 1.0, 0.0, 0.0, 10.0, 100.0)


def test_run_length_is_the_last_of_its_ends():
    from planner.path import Run

    rng = np.random.default_rng(8)
    for count in (1, 2, 3, 7, 40):
        for _ in range(50):
            points = np.cumsum(rng.normal(size=(count + 1, 3)) * 10.0 ** rng.uniform(-3, 1),
                               axis=0)
            run = Run([gcode.segments.Line(a, b, 10.0, 1) for a, b in zip(points, points[1:])])
            assert run.length == float(run.ends[-1])
            assert run.ends.tolist() == np.cumsum([s.length for s in run.segments]).tolist()


def test_stored_line_shape_table_is_the_computed_one():
    # Equal to rounding: another BLAS may sum the matrix products in another order, and
    # the table's bounds carry a 1 % margin (``blend._shape``) far above that.
    stored = np.load(blend.LINE_SHAPE_FILE, allow_pickle=False)
    computed = blend._compute_line_shape_table()
    assert stored.shape == computed.shape == (6, 1024)
    np.testing.assert_allclose(stored, computed, rtol=1e-12, atol=1e-15)
    assert [row for row in blend._line_shape_table()] == stored.tolist()


def test_rotary_budgets_of_segments_without_rotary_axes_are_empty():
    from planner.rotary import rotary_budgets

    text = "G21 G90 G1 F600 X10\nX10 Y10\nG2 X20 Y10 I5 J0\nG1 X20 Y0 A30\nX30 Y0 A30\n"
    segments = gcode.parse_text(text).segments
    limited = Limits(rotary=(AxisLimits(acceleration=50.0),) * 3)
    a, b, c, d, e = segments
    for limits in (Limits(), limited):
        assert rotary_budgets(a, b, limits) == [] and rotary_budgets(b, c, limits) == []
    # a segment that turns A still gets its budget
    assert rotary_budgets(c, d, limited)


def test_trimmed_lines_are_line_point_bit_for_bit():
    rng = np.random.default_rng(21)
    for _ in range(500):
        start, end = rng.normal(size=(2, 3)) * 10.0 ** rng.uniform(-2, 2)
        line = gcode.segments.Line(start, end, 10.0, 3, blend_tol=0.02)
        L = line.length
        cuts = [0.0, rng.uniform(0.0, 0.4) * L, 0.5 * L * rng.uniform(0.0, 1.0)]
        for a in cuts:
            for b in cuts:
                got = blend._trimmed(line, a, b)
                assert blend._trimmed(line, a, b) is got  # kept: the very object
                if a <= 0.0 and b <= 0.0:
                    assert got is line
                    continue
                if L - a - b <= 1e-12 * max(L, 1.0):
                    assert got is None
                    continue
                want = line.point(np.array([a, L - b]))
                assert np.array_equal(got.start, line.start if a <= 0.0 else want[0])
                assert np.array_equal(got.end, line.end if b <= 0.0 else want[1])
                assert (got.feed, got.line, got.blend_tol) == (10.0, 3, 0.02)


def test_built_profiles_hold_the_buffer_of_the_sliced_list():
    from planner import profile as P

    # ``build_profile`` as it was: one list of (t, s, v, a, j) rows sliced into np.array,
    # the end stored as the target (length, v1, 0, 0)
    rnd = random.Random(9)
    for _ in range(3000):
        p = plan_profile(*_random_block(rnd))
        durations, derivative = p.durations.tolist(), p.derivative.tolist()
        out = P._integrate(p.order, float(p.v[0]), durations, derivative, (p.v.max() + 1.0,
                                                                          1e9, 1e12, 1e15))
        vs = out[2::5]
        out[-4:] = (p.length, float(p.v[-1]), 0.0, 0.0)
        vs[-1] = float(p.v[-1])
        want = np.array(out[0::5] + out[1::5] + vs + out[3::5] + out[4::5] + durations
                        + derivative + [0.0])
        assert p.data.tobytes() == want.tobytes() and not p.data.flags.writeable
        assert p.duration == float(p.t[-1])


def test_the_rest_to_rest_snap_caps_are_dataclasses_replace():
    rnd = random.Random(2)
    for _ in range(200):
        c = Caps(*(10.0 ** rnd.uniform(-1, 7) for _ in range(4)))
        snap = rnd.choice([0.0, -0.0, 10.0 ** rnd.uniform(3, 8)])
        assert repr(Caps(c.feed, c.accel, c.jerk, snap)) == repr(dataclasses.replace(c, snap=snap))


def test_arc_end_tangents_are_arc_tangent_bit_for_bit():
    from gcode.segments import PLANES, Arc

    rng = np.random.default_rng(12)
    kinds = set()
    for k in range(3000):
        plane = (17, 18, 19)[k % 3]
        p, q, n = PLANES[plane]
        centre = rng.uniform(-300.0, 300.0, 3)
        r, a0 = 10.0 ** rng.uniform(-2.0, 3.0), rng.uniform(-4.0, 4.0)
        sweep = rng.uniform(-7.0, 7.0) if rng.random() > 0.1 else 0.0
        start, end = centre.copy(), centre.copy()
        start[p] += r * math.cos(a0)
        start[q] += r * math.sin(a0)
        grow = 1.0 + 1e-3 * (rng.random() < 0.25)  # a spiral now and then
        end[p] += r * grow * math.cos(a0 + sweep)
        end[q] += r * grow * math.sin(a0 + sweep)
        end[n] += rng.uniform(-1.0, 1.0) * (rng.random() < 0.5)  # and helices
        arc = Arc(start, end, centre, plane, sweep, 100.0, 1)
        for at_end in (False, True):
            want = arc.tangent(np.array([arc.length if at_end else 0.0]))[0]
            assert junction.end_tangent(arc, at_end).tobytes() == want.tobytes()
        kinds.add((sweep == 0.0, grow > 1.0, end[n] != start[n]))
    assert len(kinds) == 8


def test_limits_keep_the_dataclass_hash_of_their_fields():
    from planner.limits import AxisLimits, Limits

    a = Limits(accel=2000.0, axes=(AxisLimits(velocity=50.0),) * 3)
    b = Limits(accel=2000.0, axes=(AxisLimits(velocity=50.0),) * 3)
    assert a is not b and a == b and hash(a) == hash(b)
    assert hash(a) == hash(tuple(getattr(a, f.name) for f in dataclasses.fields(a)))
    c = dataclasses.replace(a, snap=2.0e6)
    assert c != a and hash(c) != hash(a)
    assert {a: 1}[b] == 1


def _same(a, b) -> bool:
    """The very values, recursively: arrays by dtype, shape and bytes, objects by fields."""
    if type(a) is not type(b):
        return False
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if hasattr(a, "__dict__") or hasattr(a, "__slots__"):
        own = (lambda o: dict(vars(o))) if hasattr(a, "__dict__") else \
            (lambda o: {k: getattr(o, k) for k in o.__slots__})
        da, db = own(a), own(b)
        return da.keys() == db.keys() and all(_same(da[k], db[k]) for k in da)
    return a == b or (a != a and b != b)


def test_segments_and_candidates_cross_a_pickle_as_themselves():
    # the reading process sends them (``cli.stages``): the end points as floats, a
    # candidate flat; the same fields and what each keeps (lengths, radii, caps)
    import pickle

    from gcode.segments import Arc, Line
    from planner import blend as B
    from planner.arcfit import ArcFit
    from planner.limits import DEFAULT_LIMITS

    line = Line(np.array([0.0, 0.1, 0.2]), np.array([1.0, 2.0, 3.0]), 50.0, 7,
                blend_tol=0.01, extrude=np.array([0.0, 0.5]))
    line.length  # kept
    rapid = Line(np.zeros(3), np.ones(3), None, 8, rapid=True, exact_stop=True,
                 rotary=np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]]))
    arc = Arc(np.array([10.0, 0.0, 0.0]), np.array([0.0, 10.0, 0.5]), np.zeros(3), 17,
              math.pi / 2, 100.0, 3)
    arc.length, arc.radius  # kept
    fitted = ArcFit(arc.start, arc.end, arc.center, 17, arc.sweep, 100.0, 4,
                    fit_deviation=1e-4)
    fitted.caps(DEFAULT_LIMITS)  # kept with its limits
    piece = B._trimmed(arc, 0.1, 0.2)
    corner = Line(np.array([1.0, 0.0, 0.0]), np.array([2.0, 0.1, 0.0]), 20.0, 5)
    arc_candidate = B._candidate(Line(np.array([9.9, -5.0, 0.0]), arc.start, 100.0, 2), arc,
                                 0.01, DEFAULT_LIMITS, 0.001, "smooth")
    line_candidate = B._candidate(Line(np.zeros(3), np.array([1.0, 0.0, 0.0]), 20.0, 4),
                                  corner, 0.01, DEFAULT_LIMITS, 0.001, "smooth")
    assert arc_candidate.control is not None and line_candidate.control is None
    for item in (line, rapid, arc, fitted, piece, arc_candidate, line_candidate):
        back = pickle.loads(pickle.dumps(item, -1))
        assert back is not item and _same(item, back), item
    back = pickle.loads(pickle.dumps(arc_candidate, -1))
    assert not back.control.flags.writeable
    assert pickle.loads(pickle.dumps(rapid))._length is None  # asked for later


def _numpy_arc_ends(arc, at_end: bool) -> list[float]:
    """An arc's end tangent (``Arc.tangent``), curvature vector and d^3 p / ds^3 (the
    formulas on numpy arrays, as ``planner.junction`` computed them before its scalars)."""
    L = arc.length
    tangent = arc.tangent(np.array([L if at_end else 0.0]))[0]
    point = arc.end if at_end else arc.start
    p, q, _ = arc.axes
    inward = np.zeros(3)
    inward[p], inward[q] = arc.center[p] - point[p], arc.center[q] - point[q]
    norm = math.hypot(inward[p], inward[q])
    bend = inward * (arc.max_curvature / norm) if norm > 0 else inward
    dx, dy = point[p] - arc.center[p], point[q] - arc.center[q]
    third = np.zeros(3)
    if math.hypot(dx, dy) > 0.0 and L > 0.0:
        w = arc.sweep / L
        third[p], third[q] = w ** 3 * dy, -(w ** 3) * dx
    return [tangent.tolist(), bend.tolist(), third.tolist()]


def test_arc_ends_are_the_end_functions_floats():
    # bit for bit (the signs of zeros too), on arcs, helices and spirals in the three
    # planes, and degenerate ones: a start at the centre (at -0.0 too), no sweep, no
    # length; against the end functions and against the formulas on numpy arrays
    from gcode.segments import Arc
    from planner import blend as B
    from planner.junction import (_arc_ends_floats, arc_ends, curvature_vector, end_tangent,
                                  third_vector)
    from planner.kernel import kernel

    rng = np.random.default_rng(1500)
    for trial in range(3000):
        plane = int(rng.choice([17, 18, 19]))
        centre, start, end = (rng.normal(size=3) * 10.0 for _ in range(3))
        if trial % 7 == 0:
            start = centre.copy()
        if trial % 19 == 0:
            centre[:] = -0.0
            start[:2] = 0.0
        if trial % 11 == 0:
            end[:2] = centre[:2]
        if trial % 17 == 0:
            end = start.copy()
        sweep = 0.0 if trial % 13 == 0 else float(rng.uniform(-7.0, 7.0))
        arc = Arc(start, end, centre, plane, sweep, 100.0, 1)
        plain = [x for f in (end_tangent, curvature_vector, third_vector)
                 for at_end in (False, True) for x in f(arc, at_end).tolist()]
        assert [x.hex() for x in arc_ends(arc)] == [x.hex() for x in plain], trial
        assert [x.hex() for x in _arc_ends_floats(arc)] == [x.hex() for x in plain], trial
        if kernel is not None:  # the compiled one answered (None: left to the scalars)
            assert kernel.arc_ends(arc) is not None
        if trial % 5 == 0 and arc.length > 1e-6:  # a corner's piece of it (ArcPiece)
            piece = B._trim(arc, 0.25 * arc.length, 0.125 * arc.length)
            scalars = [x.hex() for x in _arc_ends_floats(piece)]
            assert [x.hex() for x in arc_ends(piece)] == scalars, trial
            assert [x.hex() for f in (end_tangent, curvature_vector, third_vector)
                    for at_end in (False, True) for x in f(piece, at_end).tolist()] == scalars
        ends = [_numpy_arc_ends(arc, at_end) for at_end in (False, True)]
        reference = [x for k in range(3) for at_end in (0, 1) for x in ends[at_end][k]]
        assert [x.hex() for x in plain] == [x.hex() for x in reference], trial


def test_a_lines_trial_piece_takes_end_tangents_direction():
    from gcode.segments import Line
    from planner.junction import end_tangent
    from planner.limits import DEFAULT_LIMITS
    from planner.lookahead import _trial_piece

    rng = np.random.default_rng(1900)
    for trial in range(2000):
        start = rng.normal(size=3) * 10.0 ** rng.uniform(-2.0, 3.0)
        end = start + rng.normal(size=3) * 10.0 ** rng.uniform(-5.0, 1.0)
        line = Line(start, end, 100.0, 1)
        piece = _trial_piece(line, DEFAULT_LIMITS)
        direction = [x.hex() for x in end_tangent(line, True).tolist()]
        assert [x.hex() for x in piece[8:11]] == direction == \
            [x.hex() for x in piece[11:14]], trial
        # the formula on numpy arrays, as end_tangent computed it before its scalars
        assert [x.hex() for x in ((end - start) / line.length).tolist()] == direction, trial
        assert piece[0] == line.length and piece[6:8] == (0.0, 1.0)


def test_an_arcs_point_at_is_its_point_bit_for_bit():
    # arcs, helices and spirals in the three planes, at their ends, inside and next to the
    # end (where ``point`` gives ``end`` itself)
    from gcode.segments import Arc

    rng = np.random.default_rng(2000)
    for trial in range(3000):
        centre, start, end = (rng.normal(size=3) * 10.0 for _ in range(3))
        arc = Arc(start, end, centre, int(rng.choice([17, 18, 19])),
                  float(rng.uniform(-7.0, 7.0)), 100.0, 1)
        L = arc.length
        for s in (0.0, float(rng.uniform(0.0, L)), L * (1.0 - 1e-16), L):
            assert arc.point_at(s).tobytes() == arc.point(np.array([s]))[0].tobytes(), trial
            # and the compiled kernel's, which corner blending's cuts take
            assert blend._arc_point_at(arc, s).tobytes() == arc.point_at(s).tobytes(), trial
    from planner.kernel import kernel
    if kernel is not None:  # it answers for float64 points, leaves others to point_at
        assert kernel.arc_point_at(arc, 0.5 * L) is not None
        ints = Arc(np.array([1, 0, 0]), np.array([0, 1, 0]), np.zeros(3), 17, 1.5, 10.0, 1)
        assert kernel.arc_point_at(ints, 0.1) is None
        assert blend._arc_point_at(ints, 0.1).tobytes() == ints.point_at(0.1).tobytes()
