"""The fast paths give the same numbers as the plain ones they replace.

* Parsing: ``parser._CAM_LINE`` / ``_cam_block`` read the common CAM line straight from
  one regular expression. For every such line of the corpus (and of random CAM-like
  lines) the block must equal the one the general path makes, and every corpus program
  must give the same segments, warnings and errors with the fast path switched off.

* Sampling: ``sample_blocks`` evaluates the blocks of a chunk together
  (``trajectory._sample_pieces``). Its rows must be bit-identical to sampling each block on
  its own through ``Profile.evaluate`` and the path's ``point`` / ``lines``, the per-block
  sampler it replaced, kept here as the reference.

* Planning: the decision, lookahead and caps shortcuts (``profile_duration`` and
  ``lookahead.rest_to_rest`` for ``blend._local_time``, a unit's known reach from rest,
  line caps kept per feed, trimmed lines from floats, ``rotary_budgets``' early return,
  ``curve_caps``' inline rooms, lines' directions kept, zero junction budgets skipped,
  caps models kept by caps, a plain line's rest-to-rest snap, trial runs pushed at once,
  ``build_profile``'s buffer, repeated profiles kept, arcs' caps kept) give the very plans of the plain code they replace, kept
  here: sha256 over every block's profile parameters, with and without them.

The programs: the samples/ directory and real corpus programs (skipped where the corpus is
absent), each family, with corner blends, arcs, dwells, rapids and runs of several lines.
"""

from __future__ import annotations

import io
import math
import os
import random
import struct
from pathlib import Path

import numpy as np
import pytest

import gcode
from planner import api
from planner.limits import Limits
from planner.samples import Samples
from planner.trajectory import _at_rest, _grid_index, plan_blocks, sample_blocks

SAMPLES = Path(__file__).resolve().parent.parent / "samples"
CORPUS = Path(os.environ.get("JOUNCE_CORPUS", "/work/shared/corpus"))
TP = "LinuxCNC_linuxcnc/tests/trajectory-planner/circular-arcs/nc_files/"
CORPUS_PROGRAMS = [
    "CauldronDevelopmentLLC_CAMotics/examples/tiger/tiger.nc",
    "LinuxCNC_linuxcnc/nc_files/3D_Chips.ngc",
    TP + "performance/circle_small_segments_ncd.ngc",
    TP + "performance/trochoidal.ngc",
    TP + "quick-tests/tangent_helix.ngc",
]
MAX_SEGMENTS = 1500
PERIOD = 0.001


def _reference_block(block, k: np.ndarray, period: float) -> Samples:
    """One block's rows ``k``, evaluated on their own (the sampler before chunk stacking)."""
    t = k * period
    if block.profile is None:
        return _at_rest(k, period, block.segment.position, block.line)
    k0 = int(k[0])
    offset = k0 * period - block.start
    tau = np.clip((k - k0) * period + offset, 0.0, block.duration)
    s, v, a, j, snap = block.profile.evaluate(tau)
    s = np.clip(s, 0.0, block.path.length)
    return Samples(t, block.path.point(s), v, a, j, snap, block.path.lines(s))


def _reference(blocks, period: float, chunk_rows: int) -> Samples:
    """Every block's rows, block by block, in pieces of at most ``chunk_rows`` rows (each
    piece counts its time from its own first row, as the sampler does)."""
    parts = []
    for block in blocks:
        k0 = _grid_index(block.start, period)
        k1 = _grid_index(block.start + block.duration, period)
        for lo in range(k0, k1, chunk_rows):
            parts.append(_reference_block(block, np.arange(lo, min(k1, lo + chunk_rows)),
                                          period))
    return Samples.concat(parts)


def _columns(samples: Samples) -> np.ndarray:
    return np.column_stack([samples.t, samples.position, samples.feed, samples.accel,
                            samples.jerk, samples.snap, samples.line.astype(float)])


def _programs():
    programs = sorted(SAMPLES.glob("*.ngc"))
    programs += [CORPUS / p for p in CORPUS_PROGRAMS if (CORPUS / p).is_file()]
    return programs


def _segments(path: Path) -> list:
    segments = []
    for seg in gcode.open_program(path).segments():
        segments.append(seg)
        if len(segments) >= MAX_SEGMENTS:
            break
    return segments


@pytest.mark.parametrize("family", ["smooth", "scurve", "trapezoid"])
@pytest.mark.parametrize("path", _programs(), ids=lambda p: p.name)
def test_stacked_sampler_rows_are_bit_identical_to_per_block_sampling(path, family):
    machine = api.machine()
    blocks = list(plan_blocks(_segments(path), machine.limits, family,
                              **machine.planning()))
    assert blocks
    chunks = list(sample_blocks(blocks, PERIOD, chunk_rows=3000))
    got = Samples.concat(chunks)
    want = _reference(blocks, PERIOD, 3000)
    # the stacked sampler adds one final row at rest after the last block
    assert len(got) == len(want) + 1
    assert np.array_equal(_columns(got)[:-1], _columns(want))
    last = blocks[-1]
    end = last.segment.position if last.profile is None else last.path.end
    assert np.array_equal(got.position[-1], end)
    assert got.feed[-1] == 0.0 and got.t[-1] >= last.start + last.duration - 1e-9 * PERIOD
    # chunks of about chunk_rows rows (a block's rows are split at chunk_rows)
    assert all(len(c) <= 2 * 3000 for c in chunks)


def test_stacked_sampler_mixes_dwells_rapids_and_multi_line_runs_exactly():
    text = "\n".join([
        "G21 G90 G64 P0.01 F600",
        "G0 X10 Y0 Z1",
        "G1 Z0",
        # collinear lines: one run of several segments
        "G1 X11", "G1 X12", "G1 X13.5",
        "G4 P0.05",
        "G1 X14 Y1",
        "G2 X16 Y1 I1 J0",
        "G1 X20 Y5", "G1 X20 Y9", "G1 X15 Y12",
        "G4 P0.0101",
        "G0 Z5",
        "M2",
    ])
    segments = gcode.parse_text(text).segments
    limits = Limits(feed=100.0, accel=1000.0, jerk=30000.0, snap=1.0e6, rapid=200.0)
    blocks = list(plan_blocks(segments, limits, "smooth"))
    assert any(b.profile is None for b in blocks)
    assert any(b.path is not None and len(b.path.segments) > 1 for b in blocks)
    for rows in (1, 7, 50, 100_000):
        got = Samples.concat(list(sample_blocks(blocks, PERIOD, chunk_rows=rows)))
        want = _reference(blocks, PERIOD, rows)
        assert np.array_equal(_columns(got)[:-1], _columns(want))


# -- planning: the plain code the planner's shortcuts replace ---------------------------

def _plain_local_time(segments, limits, period, family):
    """``blend._local_time`` as it was: the streaming lookahead and a profile per run."""
    from planner import lookahead as L, plan_profile

    total = 0.0
    for unit, v0, v1 in L.lookahead(segments, limits, family, period, blend=False):
        c = unit.caps
        total += plan_profile(family, unit.length, v0, v1, c.feed, c.accel, c.jerk,
                              c.snap).duration
    return total


def _plain_queue_model(self, unit):
    from planner import reach
    from planner import transition

    if unit.model is None:
        c = unit.caps
        reach(self.family, unit.length, 0.0, c.feed, c.accel, c.jerk, c.snap)
        unit.model = transition.feed_change(self.order, c.accel, c.jerk, c.snap)
    return unit.model


def _plain_queue_reach(self, unit, v):
    from planner import transition

    return transition.reach(_plain_queue_model(self, unit), unit.length, v, unit.caps.feed)


def _plain_queue_back(self, unit, after):
    if unit.on_curve:
        return min(unit.junction, self._reach(unit, max(after, self._lowest(unit))))
    if unit.reach0 < 0.0:
        unit.reach0 = self._reach(unit, 0.0)
    return min(unit.junction, max(unit.reach0, self._reach(unit, after)))


def _plain_segment_limits(seg, limits):
    from planner.caps import segment_caps

    own = getattr(seg, "caps", None)
    return own(limits) if own is not None else segment_caps(seg, limits)


def _plain_trimmed(seg, start_cut, end_cut):
    from gcode.segments import Line

    if start_cut <= 0.0 and end_cut <= 0.0:
        return seg
    if isinstance(seg, Line):
        L = seg.length
        if L - start_cut - end_cut <= 1e-12 * max(L, 1.0):
            return None
        start, end = seg.point(np.array([start_cut, L - end_cut]))
        return Line(seg.start if start_cut <= 0.0 else start,
                    seg.end if end_cut <= 0.0 else end, seg.feed, seg.line,
                    rapid=seg.rapid, exact_stop=seg.exact_stop, blend_tol=seg.blend_tol)
    return _PLAIN["trimmed"](seg, start_cut, end_cut)


_PLAIN: dict = {}


def _plain_curve_caps(feed, k, k_s, limits, share_a, share_j, m3=None, m4=0.0,
                      share_s=(0.5, 0.25)):
    """``caps.curve_caps`` as it was: the closures of ``_varying`` and ``_snap_room``
    through ``_every_resultant``'s bisection."""
    import math

    from planner import caps as C

    if m3 is None:
        m3 = math.hypot(k * k, k_s)
    return C._every_resultant(feed, C.reserved(limits),
                              lambda A, J: C._varying(k, k_s, A, J, share_a, share_j),
                              (k, m3, m4), share_s)


def _plain_end_tangent(seg, at_end):
    """``junction.end_tangent`` without keeping lines' directions."""
    from gcode.segments import Arc, Line

    if isinstance(seg, Line):
        if seg.pure_rotary:
            return np.zeros(3)
        return (seg.end - seg.start) / seg.length
    if not isinstance(seg, Arc) and hasattr(seg, "end_tangent"):
        return seg.end_tangent(at_end)
    return seg.tangent(np.array([seg.length if at_end else 0.0]))[0]


def _plain_turn_and_bend(before, after):
    from gcode.segments import Line
    from planner import junction as Jn

    turn = _plain_end_tangent(after, False) - _plain_end_tangent(before, True)
    if float(np.linalg.norm(turn)) <= Jn._TANGENT_CHORD:
        turn = np.zeros(3)
    if isinstance(before, Line) and isinstance(after, Line):
        return turn, np.zeros(3)
    k_after, k_before = Jn.curvature_vector(after, False), Jn.curvature_vector(before, True)
    bend = k_after - k_before
    if float(np.linalg.norm(bend)) <= Jn.SAME_CURVATURE * max(
            float(np.linalg.norm(k_after)), float(np.linalg.norm(k_before))):
        bend = np.zeros(3)
    return turn, bend


def _plain_jump_of_third(before, after):
    from gcode.segments import Line
    from planner import junction as Jn

    if isinstance(before, Line) and isinstance(after, Line):
        return Jn._ZERO
    return Jn.third_vector(after, False) - Jn.third_vector(before, True)


def _plain_junction_feed(before, after, limits, period, family="smooth", turned=None):
    """``junction.junction_feed`` without skipping the zero budgets."""
    from planner import junction as Jn

    T = period
    share_a, share_j = Jn.SHARES[family]
    share_s = Jn._snap_share(family, before, after)
    feed = np.inf
    if turned is None:
        turned = Jn.turn_and_bend(before, after)
    jump = Jn.jump_of_third(before, after)
    for turn, bend, third, A, J, S in Jn._budgets(*turned, jump, limits) + \
            Jn._rotary(before, after, limits, False):
        if turn == 0.0 and bend == 0.0 and third == 0.0:
            continue
        feed = min(feed, Jn._highest_feed(bend, turn / T, share_a * A),
                   Jn._highest_feed(bend / T, turn / (T * T), share_j * J),
                   Jn._highest_feed(Jn.N3_SLOPE * bend / (T * T), Jn.N3_CURVE * turn / T ** 3,
                                    share_s * S, Jn.N3_PEAK * third / T))
    return feed


def _plain_rest_to_rest(segments, limits, family, period):
    from planner import lookahead as L

    queue = L._Queue(family)
    out = []
    for unit in L._units(segments, limits, family, period, False):
        out.extend(queue.push(unit))
    out.extend(queue.finish())
    return out


def _plain_build_profile(family, order, case, length, v0, v1, peak_feed, durations,
                         derivative, limits):
    """``profile.build_profile`` as it was (one list sliced after the checks,
    ``np.array``), with the same checks."""
    from planner import profile as P

    out = P._integrate(order, v0, durations, derivative, limits)
    vs = out[2::5]
    built = P.build_profile(family, order, case, length, v0, v1, peak_feed, durations,
                            derivative, limits)  # the checks (and their errors)
    out[-4:] = (length, v1, 0.0, 0.0)
    vs[-1] = v1
    data = np.array(out[0::5] + out[1::5] + vs + out[3::5] + out[4::5] + durations
                    + derivative + [0.0])
    data.flags.writeable = False
    assert data.tobytes() == built.data.tobytes()
    return P.Profile(family, order, case, length, peak_feed, data)


def _plan_digest(segments, limits, family, **planning) -> tuple[str, int]:
    """sha256 over every block's profile parameters (its whole phase table), boundary
    feeds, caps, start, duration and segment count."""
    import hashlib

    h = hashlib.sha256()
    count = 0
    for b in plan_blocks(segments, limits, family, **planning):
        count += 1
        h.update(repr((b.start, b.duration, b.v0, b.v1, len(b.segments), b.caps)).encode())
        if b.profile is not None:
            h.update(b.profile.case.encode())
            h.update(b.profile.data.tobytes())
    return h.hexdigest(), count


PLAN_PROGRAMS = CORPUS_PROGRAMS + [
    "LinuxCNC_linuxcnc/nc_files/daisy.ngc",
]


def _plan_programs():
    programs = sorted(SAMPLES.glob("*.ngc")) + sorted(SAMPLES.glob("*.nc"))
    programs += [CORPUS / p for p in PLAN_PROGRAMS if (CORPUS / p).is_file()]
    return programs


def _use_plain_planner(monkeypatch) -> None:
    """Put the plain code back in place of every planning shortcut."""
    from planner import blend as B
    from planner import junction as Jn
    from planner import lookahead as L
    from planner import rotary as R

    def plain_budgets(before, after, limits, kick_room=True):
        # without the early return for moves that turn no rotary axis
        r1, r2 = R._rate(before), R._rate(after)
        out = []
        d1 = r1 if getattr(before, "pure_rotary", False) else R._ZERO3
        d2 = r2 if getattr(after, "pure_rotary", False) else R._ZERO3
        turn = float(np.linalg.norm(d2 - d1))
        if turn > 0.0:
            out.append((turn, 0.0, limits.accel, limits.jerk, limits.snap))
        scale = R._SAME_RATE * max(float(np.abs(r1).max()), float(np.abs(r2).max()))
        for jump, axis in zip(np.abs(r2 - r1), limits.rotary):
            if axis.limited and jump > scale:
                out.append((float(jump), 0.0, axis.acceleration, axis.jerk, axis.snap)
                           if kick_room else (float(jump), 0.0, 0.0, 0.0, axis.snap))
        return out

    from planner import caps as C
    from planner import transition as Tr

    _PLAIN["trimmed"] = B._trim
    monkeypatch.setattr(B, "curve_caps", _plain_curve_caps)
    for module in (B, L, Jn):
        monkeypatch.setattr(module, "end_tangent", _plain_end_tangent)
    monkeypatch.setattr(Jn, "turn_and_bend", _plain_turn_and_bend)
    monkeypatch.setattr(L, "turn_and_bend", _plain_turn_and_bend)
    monkeypatch.setattr(Jn, "jump_of_third", _plain_jump_of_third)
    monkeypatch.setattr(Jn, "junction_feed", _plain_junction_feed)
    monkeypatch.setattr(L, "junction_feed", _plain_junction_feed)
    monkeypatch.setattr(B, "junction_feed", _plain_junction_feed)
    monkeypatch.setattr(L, "rest_to_rest", _plain_rest_to_rest)
    monkeypatch.setattr(L, "_rest_snap", C.rest_snap)
    monkeypatch.setattr(Tr, "build_profile", _plain_build_profile)
    from planner import plan_profile
    from planner import trajectory as T

    monkeypatch.setattr(T, "_profile", lambda family, length, v0, v1, c: plan_profile(
        family, length, v0, v1, c.feed, c.accel, c.jerk, c.snap))
    from planner.profile import Profile

    monkeypatch.setattr(Profile, "duration", property(lambda self: float(self.t[-1])))
    monkeypatch.setattr(B, "_local_time", _plain_local_time)
    monkeypatch.setattr(B, "_trimmed", _plain_trimmed)
    monkeypatch.setattr(L._Queue, "_model", _plain_queue_model)
    monkeypatch.setattr(L._Queue, "_reach", _plain_queue_reach)
    monkeypatch.setattr(L._Queue, "_back", _plain_queue_back)
    monkeypatch.setattr(L, "segment_limits", _plain_segment_limits)
    monkeypatch.setattr(Jn, "rotary_budgets", plain_budgets)
    B._DURATIONS.clear()
    # nothing the fast run kept may answer for the plain one
    for kept in (L._TURNED, L._JUNCTIONS, L._CAPS_MODELS, L._MODELS, L._LINE_CAPS,
                 Jn._DIRECTIONS, B._TRIMMED):
        kept.clear()


@pytest.mark.parametrize("family, machine_file", [
    ("smooth", None), ("scurve", None), ("trapezoid", None), ("smooth", "mill.toml")])
@pytest.mark.parametrize("path", _plan_programs(), ids=lambda p: p.name)
def test_planner_shortcuts_give_the_plain_codes_plans_bit_for_bit(path, family, machine_file,
                                                                   monkeypatch):
    machine = api.machine(None if machine_file is None else SAMPLES / machine_file)
    segments = _segments(path)
    fast = _plan_digest(segments, machine.limits, family, **machine.planning())
    assert fast[1] > 0

    _use_plain_planner(monkeypatch)
    assert _plan_digest(segments, machine.limits, family, **machine.planning()) == fast


def test_planner_shortcuts_keep_the_plans_of_rotary_moves_bit_for_bit(monkeypatch):
    from planner.limits import AxisLimits

    text = "\n".join([
        "G21 G90 G64 P0.02 F1200",
        "G1 X10 Y0", "X10 Y5 A15", "X12 Y7", "X14 Y7.2", "X16 Y6.9",
        "G2 X20 Y6.9 I2 J0", "G1 X20 Y2 C30", "A40", "X25 Y2", "X25.1 Y2.3", "X25 Y2.6",
        "M2",
    ])
    segments = gcode.parse_text(text).segments
    rotary = (AxisLimits(acceleration=500.0, jerk=5000.0),) * 3
    cases = [(Limits(), "smooth"), (Limits(rotary=rotary), "smooth"),
             (Limits(rotary=rotary), "scurve")]
    fast = [_plan_digest(segments, limits, family) for limits, family in cases]
    assert all(count > 3 for _, count in fast)
    _use_plain_planner(monkeypatch)
    assert [_plan_digest(segments, limits, family) for limits, family in cases] == fast


def _random_limits(rnd):
    from planner.limits import AxisLimits

    return rnd.choice([
        Limits(),
        Limits(feed=10.0 ** rnd.uniform(1, 3), accel=10.0 ** rnd.uniform(2, 4),
               jerk=10.0 ** rnd.uniform(3, 6), snap=10.0 ** rnd.uniform(5, 8)),
        Limits(axes=(AxisLimits(velocity=80.0, acceleration=400.0, jerk=5e3, snap=2e5),
                     AxisLimits(jerk=8000.0), AxisLimits(snap=1e5))),
    ])


@pytest.mark.parametrize("seed", range(4))
def test_curve_caps_inline_are_the_closures_caps_on_random_curves(seed):
    from planner.caps import curve_caps

    rnd = random.Random(seed)
    bisected = 0
    for _ in range(2000):
        limits = _random_limits(rnd)
        feed = 10.0 ** rnd.uniform(-1, 3)
        k = rnd.choice([0.0, 10.0 ** rnd.uniform(-4, 3)])
        k_s = rnd.choice([0.0, 10.0 ** rnd.uniform(-6, 5)])
        m3 = rnd.choice([None, 10.0 ** rnd.uniform(-6, 5)])
        m4 = rnd.choice([0.0, 10.0 ** rnd.uniform(-6, 8)])
        shares = rnd.choice([(0.1, 0.25), (rnd.uniform(0.05, 0.9), rnd.uniform(0.05, 0.9))])
        share_s = rnd.choice([(0.5, 0.25), (0.25, 0.5)])
        got = curve_caps(feed, k, k_s, limits, *shares, m3, m4, share_s)
        want = _plain_curve_caps(feed, k, k_s, limits, *shares, m3, m4, share_s)
        assert repr(got) == repr(want)  # every float, the sign of a zero included
        bisected += got.feed < min(feed, limits.feed)
    assert bisected > 500  # the bisection ran, not only the first test


def _random_pieces(rnd):
    """A random chain of lines with the blends between them, arcs and a helix."""
    from gcode.segments import Arc, Line
    from planner.blend import line_blend

    points = np.cumsum(rnd.choice([1e-3, 0.1, 5.0]) * np.array(
        [[rnd.gauss(0, 1), rnd.gauss(0, 1), rnd.choice([0.0, rnd.gauss(0, 0.3)])]
         for _ in range(12)]), axis=0)
    lines = [Line(a, b, 50.0, i) for i, (a, b) in enumerate(zip(points, points[1:]))]
    out = []
    for a, b in zip(lines, lines[1:]):
        t_in = (a.end - a.start) / a.length
        t_out = (b.end - b.start) / b.length
        d = 0.2 * min(a.length, b.length)
        out += [a, line_blend(a.end, t_in, t_out, d, 50.0, b.line)]
    r = rnd.uniform(0.5, 5.0)
    start = np.array([r, 0.0, 0.0])
    end = np.array([0.0, r, rnd.choice([0.0, 1.0])])
    out += [lines[-1], Arc(start, end, np.zeros(3), 17, 0.5 * np.pi, 50.0, 99),
            Line(end, end + np.array([-1.0, 0.0, 0.0]), 50.0, 100), Line(start, start, 50.0, 101)]
    return out


@pytest.mark.parametrize("seed", range(3))
def test_junctions_of_random_pieces_are_the_plain_junctions(seed):
    from planner import junction as Jn

    rnd = random.Random(seed)
    checked = 0
    for _ in range(20):
        pieces = [p for p in _random_pieces(rnd) if p.length > 0.0]
        for limits in (Limits(), _random_limits(rnd)):
            for a, b in zip(pieces, pieces[1:]):
                turned = Jn.turn_and_bend(a, b)
                plain = _plain_turn_and_bend(a, b)
                assert all(np.array_equal(x, y) for x, y in zip(turned, plain))
                assert Jn.end_tangent(a, True).tolist() == _plain_end_tangent(a, True).tolist()
                assert np.array_equal(Jn.jump_of_third(a, b), _plain_jump_of_third(a, b))
                for family in ("smooth", "scurve", "trapezoid"):
                    want = _plain_junction_feed(a, b, limits, 1e-3, family, plain)
                    assert Jn.junction_feed(a, b, limits, 1e-3, family) == want
                    assert Jn.junction_feed(a, b, limits, 1e-3, family, turned) == want
                checked += 1
    assert checked > 500


def test_a_kept_line_direction_is_read_only_and_never_another_lines():
    from gcode.segments import Line
    from planner import junction as Jn

    rng = np.random.default_rng(4)
    lines = [Line(a, b, 10.0, 1) for a, b in rng.normal(size=(3 * Jn._DIRECTIONS_KEPT, 2, 3))]
    for _ in range(2):  # the second round after the kept ones were dropped
        for line in lines:
            got = Jn.end_tangent(line, True)
            assert got.tolist() == ((line.end - line.start) / line.length).tolist()
            assert Jn.end_tangent(line, False) is got and not got.flags.writeable
    assert len(Jn._DIRECTIONS) <= Jn._DIRECTIONS_KEPT


# -- writing on a second thread ----------------------------------------------------------

def _chunks(count: int, rows: int = 1000):
    for i in range(count):
        k = np.arange(i * rows, (i + 1) * rows)
        x = np.sin(k * 1e-3) * 10.0
        yield Samples(k * 1e-3, np.column_stack([x, -x, x / 3.0]), x, 2 * x, 3 * x, 4 * x, k)


def test_csv_written_behind_is_byte_identical_to_writing_each_chunk_in_turn():
    from cli.output import COLUMNS, csv_rows, write_csv

    out = io.BytesIO()
    assert write_csv(out, _chunks(7)) == 7000
    want = io.BytesIO()
    want.write((",".join(COLUMNS) + "\n").encode())
    for chunk in _chunks(7):
        for text in csv_rows(chunk):
            want.write(text)
    assert out.getvalue() == want.getvalue()
    assert out.getvalue().count(b"\n") == 7001


class _FailingStream(io.BytesIO):
    """A file that fills up after ``after`` writes."""

    def __init__(self, after: int):
        super().__init__()
        self.left = after

    def write(self, data) -> int:
        self.left -= 1
        if self.left < 0:
            raise OSError(28, "No space left on device")
        return super().write(data)


def test_a_failing_stream_raises_its_error_and_stops_taking_chunks():
    from cli.output import write_csv

    taken = []

    def counted():
        for chunk in _chunks(1000, rows=10):
            taken.append(chunk)
            yield chunk

    with pytest.raises(OSError, match="No space left"):
        write_csv(_FailingStream(after=1), counted())
    assert len(taken) < 1000


def test_an_error_while_making_chunks_is_raised_after_the_chunks_before_it_are_written(tmp_path):
    import pyarrow.parquet as pq

    from cli.output import write_parquet

    def broken():
        yield from _chunks(3)
        raise RuntimeError("planner failed at line 12")

    target = tmp_path / "out.parquet"
    with pytest.raises(RuntimeError, match="line 12"):
        write_parquet(target, broken())
    table = pq.read_table(target)  # the writer was closed: a readable file of 3 chunks
    assert table.num_rows == 3000
    assert table.column("line").to_pylist()[-1] == 2999


def test_count_at_most_is_searchsorted_right_of_each_rows_own_table():
    from planner.trajectory import _count_at_most

    rng = np.random.default_rng(3)
    for size in (1, 2, 3, 15, 16, 17, 129):
        tables = np.sort(rng.integers(0, 6, size=(40, size)).astype(float), axis=1)
        which = rng.integers(0, 40, size=500)
        x = rng.integers(-1, 8, size=500) + rng.choice([0.0, 0.5], size=500)
        got = _count_at_most(tables.ravel(), which * size, size, x)
        want = [np.searchsorted(tables[w], v, side="right") for w, v in zip(which, x)]
        assert got.tolist() == want


# -- parsing: the CAM line fast path -----------------------------------------------------

def _corpus_files() -> list[Path]:
    manifest = CORPUS / "MANIFEST.tsv"
    if not manifest.exists():
        return []
    rows = [line.split("\t") for line in manifest.read_text().splitlines()[1:]]
    return [CORPUS / r[0] for r in rows if len(r) > 8 and (CORPUS / r[0]).is_file()]


def _general_block(text: str, n: int):
    """The block of ``text`` through the general path (the lexer's split or the scanner)."""
    from gcode import parser as P
    from gcode.lexer import lex_full, split_simple

    simple = split_simple(text)
    if simple is not None:
        block = P.LineParser._simple_block(simple, n, text)
        if block is not P._SLOW:
            return block
    return P.LineParser._block(lex_full(text, n), n, text)


def _same_block(a, b) -> bool:
    return (a.__class__ is b.__class__ and a.line == b.line and a.source == b.source
            and list(a.codes) == list(b.codes) and a.words == b.words
            and all(x.value.__class__ is y.value.__class__ for x, y in
                    zip(a.words.values(), b.words.values()))
            and a.block_delete == b.block_delete and a.number == b.number
            and a.dynamic == b.dynamic)


def _lines_of_corpus():
    for path in _corpus_files():
        for n, text in enumerate(path.read_text(errors="replace").splitlines(), 1):
            yield path, n, text


def test_every_corpus_line_the_cam_path_takes_gives_the_general_paths_block():
    from gcode import parser as P

    taken = 0
    for path, n, text in _lines_of_corpus():
        match = P._CAM_LINE(text)
        if match is None or match.lastindex is None:
            continue
        taken += 1
        assert _same_block(P._cam_block(match, n, text), _general_block(text, n)), \
            f"{path}:{n}: {text!r}"
    if _corpus_files():
        assert taken > 100_000  # tiger.nc alone has ~60 000 such lines


def _random_cam_lines(rng: random.Random, count: int, numbers: list[str], odd: list[str]):
    """CAM-like lines: G0/G1 and X Y Z F words, sometimes with an odd word, reordered,
    with blanks between them."""
    for _ in range(count):
        parts = []
        if rng.random() < 0.7:
            parts.append(rng.choice(["G0", "G1", "G00", "G01"]))
        for letter in "XYZF":
            if rng.random() < 0.6:
                parts.append(letter + rng.choice(numbers))
        if rng.random() < 0.3:
            parts.insert(rng.randrange(len(parts) + 1), rng.choice(odd))
        if rng.random() < 0.1:
            rng.shuffle(parts)
        yield "".join(rng.choice(["", " ", " ", "\t", "  "]) + p for p in parts)


@pytest.mark.parametrize("seed", range(3))
def test_random_cam_like_lines_give_the_general_paths_block_or_take_the_general_path(seed):
    from gcode import parser as P

    rng = random.Random(seed)
    numbers = ["1", "-2.5", ".5", "+3.", "7.25", "0", "-0.0000", "12345.6789", "9" * 320]
    odd = ["G2", "G10", "G1.", "g1", "A1", "x1", "-", ".", "1e5", "(c)", ";x", "N10", "%",
           "#1", "[1]", "00", "1", "X", "G", "\t", "  "]
    taken = 0
    for text in _random_cam_lines(rng, 3000, numbers, odd):
        match = P._CAM_LINE(text)
        if match is None or match.lastindex is None:
            continue
        taken += 1
        try:
            want = _general_block(text, 3)
        except Exception as error:  # the general path refuses it: so must the fast path
            with pytest.raises(type(error)):
                P._cam_block(match, 3, text)
            continue
        assert _same_block(P._cam_block(match, 3, text), want), repr(text)
    assert taken > 200


def _outcome(path: Path):
    try:
        program = gcode.parse_file(path)
    except gcode.GCodeError as error:
        return "error", [str(d) for d in error.diagnostics]
    return ([(s.__class__.__name__, repr(s)) for s in program.segments],
            [str(w) for w in program.warnings])


def test_every_corpus_program_gives_the_same_segments_and_diagnostics_without_the_cam_path(
        monkeypatch):
    from gcode import parser as P

    files = [p for p in _corpus_files() if p.stat().st_size < 1_000_000]
    if not files:
        pytest.skip("corpus not found")
    fast = {p: _outcome(p) for p in files}
    monkeypatch.setattr(P, "_CAM_LINE", lambda text: None)
    for p in files:
        assert _outcome(p) == fast[p], p


@pytest.mark.parametrize("text", [
    "G1 X1 Y2 Z3 F600\nG1 X" + "9" * 320 + "\nM2",
    "G1 X1 F600\nG1 Y2 X3\nG1 X1 X2\nM2",
    "G0 X1\nG1 X2\nG01 Y3 F0\nM2",
    "G1 X1 F600\nG1 X99999999999\nM2",
    "%\nG1 X1 F600\n G1 Y2 \n%\nG1 X5",
    "G1 X1 F600\nX2 Y3\nG0 Z1.\nG1 Z-.5\nM2",
])
def test_programs_give_the_same_result_and_diagnostics_without_the_cam_path(text, monkeypatch):
    from gcode import parser as P

    def outcome():
        try:
            program = gcode.parse_text(text, "t.ngc")
        except gcode.GCodeError as error:
            return "error", [str(d) for d in error.diagnostics]
        return [repr(s) for s in program.segments], [str(w) for w in program.warnings]

    fast = outcome()
    monkeypatch.setattr(P, "_CAM_LINE", lambda text: None)
    assert outcome() == fast


def test_a_line_of_long_malformed_numbers_is_refused_in_linear_time():
    import time

    digits = "9" * 3000
    text = f"G1 X{digits} Y{digits} Z{digits} F{digits}.5.\nM2"
    started = time.perf_counter()
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_text(text, "long.ngc")
    # before the numbers were matched possessively, 200-digit numbers took 30 s
    assert time.perf_counter() - started < 2.0
    assert [d.line for d in caught.value.diagnostics] == [1]


# -- parsing: runs of CAM lines read in bulk (gcode.bulk, Interpreter.run_cam) ----------

def _scan_lines(lines: list[str], window: int = 1000):
    """(line, ok, g, has, value) for each line, through ``bulk.CamScan`` windows."""
    from gcode import parser as P
    from gcode.bulk import CamScan, Shapes

    shapes = Shapes(P._CAM_LINE)
    for first in range(0, len(lines), window):
        scan = CamScan(lines, first, min(window, len(lines) - first), shapes)
        for k in range(scan.count):
            yield (lines[first + k], bool(scan.ok[k]), int(scan.g[k]), scan.has[k].tolist(),
                   scan.value[k].tolist())


def _check_scanned_line(text, ok, g, has, value, n=1) -> bool:
    """The scan's reading of ``text`` is the CAM path's block; returns ok (taken)."""
    from gcode import parser as P

    match = P._CAM_LINE(text)
    if not ok:
        return False
    assert match is not None, f"the scan takes a line the CAM path does not: {text!r}"
    if match.lastindex is None:  # a blank line: no block
        assert g == -1 and not any(has), repr(text)
        return True
    block = P._cam_block(match, n, text)
    assert g == (block.codes[0].code[0] if block.codes else -1), repr(text)
    for column, letter in enumerate("XYZF"):
        word = block.words.get(letter)
        assert has[column] == (word is not None), (text, letter)
        if word is not None:  # the same double, the sign of a zero included
            assert struct.pack("<d", value[column]) == struct.pack("<d", word.value), \
                (text, letter, value[column], word.value)
    return True


def _too_long(text: str) -> bool:
    """True if a CAM line has a number of more than 15 digits: the one kind of CAM line
    the scan leaves to the per-line path."""
    from gcode import parser as P

    match = P._CAM_LINE(text)
    numbers = [match.group(i) for i in (4, 6, 8, 10) if match.group(i) is not None]
    return any(sum(c.isdigit() for c in number) > 15 for number in numbers)


def test_every_corpus_line_the_bulk_scan_takes_reads_as_the_cam_path_block():
    from gcode import parser as P

    taken = refused = 0
    for path in _corpus_files():
        lines = gcode.split_lines(path.read_bytes().decode("utf-8", "replace"))
        for text, ok, g, has, value in _scan_lines(lines):
            if _check_scanned_line(text, ok, g, has, value):
                taken += 1
            elif P._CAM_LINE(text) is not None:
                assert _too_long(text), repr(text)
                refused += 1
    if _corpus_files():
        assert taken > 100_000  # tiger.nc alone has ~60 000 such lines
        assert refused < 100


@pytest.mark.parametrize("seed", range(3))
def test_random_cam_like_lines_are_scanned_as_the_cam_path_reads_them(seed):
    from gcode import parser as P

    rng = random.Random(seed)
    numbers = ["1", "-2.5", ".5", "+3.", "7.25", "0", "-0.0000", "-0", "+0.", "12345.6789",
               "-.000001", "999999999999999", "0.000000000000001", "9999999999999999", "00012",
               "3.14159265358979", "-123456789.012345", "9" * 320]
    odd = ["G2", "G10", "G1.", "g1", "A1", "x1", "-", ".", "1e5", "(c)", ";x", "N10", "%",
           "#1", "[1]", "00", "1", "X", "G", "\t", "  ", "G001", "G01.", "G1-", "--1", "X1.2.3",
           "é", "\x0c", "G00", "G0", "G11", "G 1", "X 1"]
    lines = list(_random_cam_lines(rng, 4000, numbers, odd))
    taken = 0
    for text, ok, g, has, value in _scan_lines(lines, window=97):
        taken += _check_scanned_line(text, ok, g, has, value)
        if P._CAM_LINE(text) is not None and not ok:
            assert _too_long(text), repr(text)
    assert taken > 1000


def test_the_bulk_scan_reads_numbers_as_float_does_bit_for_bit():
    rng = random.Random(5)
    texts = []
    for _ in range(20000):
        digits = "".join(rng.choice("0123456789") for _ in range(rng.randint(1, 15)))
        cut = rng.randint(0, len(digits))
        number = rng.choice(["", "-", "+"]) + digits[:cut] + rng.choice([".", ""]) + digits[cut:]
        if "." not in number:
            number = number.replace("+", "")  # keep both forms: "+12" and "12"
        texts.append(number)
    lines = ["G1 X" + t for t in texts]
    for text, (_, ok, _, has, value) in zip(texts, _scan_lines(lines)):
        assert ok and has[0]
        assert struct.pack("<d", value[0]) == struct.pack("<d", float(text)), text


def _reading(text: str | None = None, path: Path | None = None):
    """Everything a reading gives: segments (all fields), warnings, lines, inch, end, or
    the error's diagnostics."""
    try:
        if path is not None:
            reader = gcode.open_program(path)
        else:
            reader = gcode.read_text(text, "t.ngc")
        segments = list(reader.segments())
    except gcode.GCodeError as error:
        return "error", [(str(d), d.col, d.source) for d in error.diagnostics]
    return ([(s.__class__.__name__, repr(s)) for s in segments],
            [str(w) for w in reader.warnings], reader.lines, reader.inch, reader.end_line)


def test_every_corpus_program_gives_the_same_segments_and_diagnostics_without_the_bulk_path(
        monkeypatch):
    from gcode import parser as P
    from gcode import runner

    files = [p for p in _corpus_files() if p.stat().st_size < 2_000_000]
    if not files:
        pytest.skip("corpus not found")
    bulk = {p: _reading(path=p) for p in files}
    monkeypatch.setattr(runner, "BULK", False)
    for p in files:
        assert _reading(path=p) == bulk[p], p
    monkeypatch.setattr(P, "_CAM_LINE", lambda text: None)  # and no CAM line path either
    for p in files:
        assert _reading(path=p) == bulk[p], p


def test_small_windows_and_chunks_give_the_same_readings(monkeypatch):
    from gcode import runner
    from gcode.source import FileLines

    files = [p for p in _corpus_files() if p.stat().st_size < 300_000][:25]
    files += sorted(SAMPLES.glob("*.ngc"))
    want = {p: _reading(path=p) for p in files}
    monkeypatch.setattr(runner, "WINDOW", 37)
    monkeypatch.setattr(runner, "MIN_RUN", 2)
    monkeypatch.setattr(FileLines, "CHUNK", 301)
    for p in files:
        assert _reading(path=p) == want[p], p


_RUN = "".join(f"G1 X{i * 0.25:.2f} Y{i % 7 - 3}.5 Z-{i % 3}\n" for i in range(40))


@pytest.mark.parametrize("text", [
    "G21 G90\nG0 X1 Y1 Z1\nG1 F600\n" + _RUN + "M2\n",
    # a run stopped by: an F below zero, G1 with F0, axis words in a modal arc or with no
    # motion mode yet, a point out of reach, a syntax error, M2, a closing %
    "G1 X1 F600\n" + _RUN + "G1 X2 F-5\n" + _RUN + "M2\n",
    "G1 X1 F600\n" + _RUN + "G1 X2 F0\n" + _RUN + "M2\n",
    "G1 X1 F600\n" + _RUN + "G2 X3 Y0 I1\nX5 Y0 I1\n" + _RUN + "M2\n",
    "G21\n" + _RUN + "M2\n",
    "X1\n" + _RUN + "M2\n",
    "G1 F600\n" + _RUN + "G1 X99999999999 Y2\n" + _RUN + "M2\n",
    "G1 F600\n" + _RUN + "G1 X1 X2\n" + _RUN + "G1 Y$\nM2\n",
    "G1 F600\n" + _RUN + "M2\n" + _RUN,
    "%\nG1 F600\n" + _RUN + "%\n" + _RUN,
    # modes changing between runs: G91, G20, G61, G64 P, offsets, G93, comments, blanks
    "G1 F600\n" + _RUN + "G91\n" + _RUN + "G90\n" + _RUN + "M2\n",
    "G1 F600\n" + _RUN + "G20\n" + _RUN + "G21 F300\n" + _RUN + "M2\n",
    "G1 F600\n" + _RUN + "G61\n" + _RUN + "G64 P0.05\n" + _RUN + "G64\n" + _RUN + "M2\n",
    "G1 F600\n" + _RUN + "G92 X0 Y0\n" + _RUN + "G10 L2 P1 X5 R30\n" + _RUN + "G92.1\n"
    + _RUN + "M2\n",
    "G1 F600\n" + _RUN + "G93\nG1 X1 F10\n" + _RUN + "G94 F300\n" + _RUN + "M2\n",
    "G1 F600\n" + _RUN.replace("\n", "\n\n(cut)\n  \n", 7) + "M2\n",
    "G0 X1\n" + _RUN.replace("G1", "G0") + "G1 F100\n" + _RUN.replace("G1 ", "") + "M2\n",
    "G81 X1 Y1 Z-1 R1 F100\n" + _RUN + "G80\n" + _RUN + "M2\n",
    "G1 F600\n" + _RUN + "o100 repeat [3]\n" + _RUN + "o100 endrepeat\n" + _RUN + "M2\n",
    "G1 F600\n" + _RUN + "G1 X" + "1" * 16 + "\n" + _RUN + "M2\n",
    "G1 F600\n" + _RUN,
])
def test_programs_give_the_same_reading_without_the_bulk_path(text, monkeypatch):
    from gcode import runner

    monkeypatch.setattr(runner, "MIN_RUN", 2)
    bulk = _reading(text)
    monkeypatch.setattr(runner, "BULK", False)
    assert _reading(text) == bulk
    monkeypatch.setattr(runner, "MIN_RUN", 16)
    monkeypatch.setattr(runner, "BULK", True)
    assert _reading(text) == bulk


def test_a_bulk_run_shares_end_points_and_matches_the_line_by_line_segments():
    from gcode import runner
    from gcode.segments import fields

    text = "G21 G90\nG0 X1 Y1 Z1\nG1 F600\n" + _RUN * 20 + "M2\n"
    bulk = gcode.parse_text(text).segments
    runner.BULK = False
    try:
        plain = gcode.parse_text(text).segments
    finally:
        runner.BULK = True
    assert len(bulk) == len(plain) == 2 + 800
    for a, b in zip(bulk, plain):
        assert a.__class__ is b.__class__
        for name, value in fields(a).items():
            assert np.array_equal(value, getattr(b, name)), name
        assert a.length == b.length
    for a, b in zip(bulk, bulk[1:]):
        assert b.start is a.end  # one array: the planner relies on them being equal
        assert not b.end.flags.writeable


def test_the_lengths_a_bulk_run_measures_are_line_lengths_bit_for_bit():
    """``run_cam`` measures its lines at once (numpy's ``vecdot``): each is the float that
    ``Line.length`` computes for the line alone, on random lines and on every line read
    in bulk of the corpus programs of 200 kB to 20 MB."""
    import math

    from gcode import interpreter

    if interpreter._vecdot is None:
        pytest.skip("numpy before 2.0 has no vecdot: lengths are measured line by line")
    rng = np.random.default_rng(5)
    steps = rng.normal(size=(3000, 3)) * rng.uniform(1e-4, 30.0, size=(3000, 1))
    points = np.round(np.cumsum(steps, axis=0), 4)
    text = "G21 G90 G1 F600\n" + "".join(f"X{x:.4f} Y{y:.4f} Z{z:.4f}\n" for x, y, z in points)
    programs = [gcode.parse_text(text).segments]
    for path in _corpus_files():
        if path.suffix.lower() in (".ngc", ".nc") and 200_000 < path.stat().st_size < 20_000_000:
            try:
                programs.append(gcode.parse_file(path).segments)
            except gcode.GCodeError:  # the corpus's programs that must fail
                pass
    measured = 0
    for segments in programs:
        for seg in segments:
            if seg.kind == "line" and seg._length is not None:
                d = seg.end - seg.start
                assert seg._length == math.sqrt(float(d.dot(d))), (seg.line, seg._length)
                measured += 1
    assert measured >= 2900


def test_the_shapes_kept_stay_bounded_and_keep_the_cam_shapes(monkeypatch):
    from gcode import bulk
    from gcode import parser as P

    monkeypatch.setattr(bulk, "MAX_SHAPES", 50)
    shapes = bulk.Shapes(P._CAM_LINE)
    cam = shapes[b"G9 X99.9 Y-9.99"]
    assert cam > 0
    for i in range(500):  # lines of many shapes that are no CAM lines
        assert shapes[b"(" + b"?" * i + b")"] == 0
        assert len(shapes) <= 50
    assert shapes[b"G9 X99.9 Y-9.99"] == cam  # kept all along
    assert shapes[b"G99 Z9.9999"] > 0  # and a new CAM shape is still judged


def test_a_kept_profile_is_planned_again_for_a_signed_zero_and_is_read_only():
    from planner import plan_profile
    from planner import trajectory as T
    from planner.caps import Caps

    c = Caps(100.0, 1000.0, 30000.0, 1e6)
    T._PROFILES.clear()
    first = T._profile("smooth", 2.5, 0.0, 3.0, c)
    assert T._profile("smooth", 2.5, 0.0, 3.0, c) is first  # kept: the very object
    assert first.data.tobytes() == plan_profile(
        "smooth", 2.5, 0.0, 3.0, c.feed, c.accel, c.jerk, c.snap).data.tobytes()
    assert not first.data.flags.writeable
    signed = T._profile("smooth", 2.5, -0.0, 3.0, c)
    assert signed is not first and math.copysign(1.0, signed.v[0]) < 0.0
    assert len(T._PROFILES) == 1
    other = T._profile("scurve", 2.5, 0.0, 3.0, c)  # the family is part of the key
    assert other.family == "scurve" and other is not first


def test_planner_shortcuts_keep_the_plans_of_extruding_moves_bit_for_bit(monkeypatch):
    from gcode import Settings
    from planner.limits import AxisLimits

    # extruding lines round corners, a retract and a prime (E alone), travel, an arc
    text = "\n".join([
        "G21 G90", "G92 E0", "M82", "G1 Z0.3 F3000", "G1 X0 Y0 F6000", "G1 E1 F1800",
        "G1 X20 Y0 E1.8 F1200", "G1 X20 Y20 E2.6", "G1 X0 Y20 E3.0", "G1 X0 Y0 E3.4",
        "G1 E2.4 F2400", "G1 X10 Y10 F6000", "G1 X10.5 Y10.2", "G1 X11 Y10", "G1 E3.4 F2400",
        "G1 X15 Y10 E3.6 F900", "G2 X20 Y10 I2.5 J0 E3.9", "G1 X20 Y15 E4.1", "M2", ""])
    segments = gcode.parse_text(text, settings=Settings(extruder=True)).segments
    part = CORPUS / "cncjs_cncjs/examples/gcode/part.gcode"
    if part.is_file():
        segments += gcode.parse_text(part.read_text(), settings=Settings(extruder=True)) \
            .segments[:400]
    assert any(s.extrude is not None for s in segments)
    cases = [(Limits(), "smooth"),
             (Limits(extruder=AxisLimits(40.0, 2000.0, 1e5, 1e8)), "smooth"),
             (Limits(extruder=AxisLimits(40.0, 2000.0, 1e5, 1e8)), "scurve")]
    fast = [_plan_digest(segments, limits, family) for limits, family in cases]
    assert all(count > 10 for _, count in fast)
    _use_plain_planner(monkeypatch)
    assert [_plan_digest(segments, limits, family) for limits, family in cases] == fast


def test_planner_shortcuts_keep_the_plans_of_slight_spirals_bit_for_bit(monkeypatch):
    # arcs rounded to four decimals (end radius a little off the start radius) and their
    # blends: the kept arc caps must tell one spiral margin from another
    text = "\n".join(["G21 G90 G64 P0.01 F1200", "G1 X0 Y0", "G2 X2.0003 Y0 I1 J0",
                      "G1 X4 Y0", "G3 X6 Y0.0004 I1 J0", "G2 X8 Y0 I1.0002 J0",
                      "G1 X8 Y-3", "G2 X8.0001 Y-5 I0 J-1", "G1 X0 Y-5", "M2", ""])
    segments = gcode.parse_text(text).segments
    from planner.caps import spiral_margin

    assert len({spiral_margin(s) for s in segments if s.kind == "arc"}) >= 3
    cases = [(Limits(), family) for family in ("smooth", "scurve", "trapezoid")]
    fast = [_plan_digest(segments, limits, family) for limits, family in cases]
    assert all(count > 5 for _, count in fast)
    _use_plain_planner(monkeypatch)
    assert [_plan_digest(segments, limits, family) for limits, family in cases] == fast
