"""Sampled setpoints: limits held on every row, positions on their segments, exact end."""

from __future__ import annotations

from pathlib import Path

import math

import numpy as np
import pytest

import gcode
from gcode.segments import Arc, Dwell, Line
from planner.blend import DEFAULT_BLEND_TOL as BLEND_TOL
from planner.blend import Blend
from planner.limits import Limits
from planner.samples import Samples
from planner.trajectory import plan, sample

SAMPLES = Path(__file__).resolve().parent.parent / "samples"
FAMILIES = ("smooth", "scurve", "trapezoid")
LIMITS = Limits(feed=100.0, accel=1000.0, jerk=30000.0, snap=1.0e6, rapid=200.0)
PERIOD = 0.001
REL = 1e-9


def _all_samples(planned) -> Samples:
    return Samples.concat(list(sample(planned, PERIOD, chunk_rows=4096)))


def _distance_to_polyline(a, b, points):
    d = b - a
    L2 = float(d @ d)
    u = np.clip(((points - a) @ d) / L2, 0.0, 1.0)
    return np.linalg.norm(points - (a + u[:, None] * d), axis=1)


def _distance_to_segment(seg, points: np.ndarray) -> np.ndarray:
    """Distance (mm) of each point from the programmed path of ``seg``.

    For a blend that is the corner it replaces: the two programmed blocks around it.
    """
    if isinstance(seg, Blend):
        return np.min([_distance_to_segment(piece, points) for piece, _, _ in seg.pieces],
                      axis=0)
    if isinstance(seg, Line):
        d = seg.end - seg.start
        L2 = float(d @ d)
        u = np.clip(((points - seg.start) @ d) / L2, 0.0, 1.0)
        return np.linalg.norm(points - (seg.start + u[:, None] * d), axis=1)
    p, q, n = seg.axes
    r = np.hypot(points[:, p] - seg.center[p], points[:, q] - seg.center[q])
    r_lo, r_hi = sorted((seg.start_radius, seg.end_radius))
    radial = np.maximum(r_lo - r, 0.0) + np.maximum(r - r_hi, 0.0)
    z_lo, z_hi = sorted((seg.start[n], seg.end[n]))
    normal = np.maximum(z_lo - points[:, n], 0.0) + np.maximum(points[:, n] - z_hi, 0.0)
    return np.hypot(radial, normal)


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("name", ["part.ngc", "inch.ngc", "paper_move_L2.ngc"])
def test_every_sample_respects_the_limits_and_stays_on_its_segment(name, family):
    program = gcode.parse_file(SAMPLES / name)
    planned = plan(program.segments, LIMITS, family)
    rows = _all_samples(planned)

    assert np.all(np.diff(rows.t) > 0)
    np.testing.assert_allclose(np.diff(rows.t), PERIOD, rtol=1e-9)
    for block in planned.blocks:
        inside = (rows.t >= block.start) & (rows.t < block.start + block.duration)
        seg = block.segment
        if isinstance(seg, Dwell):
            assert np.all(rows.position[inside] == seg.position)
            continue
        caps = block.caps
        assert np.all(np.abs(rows.feed[inside]) <= caps.feed * (1 + REL))
        assert np.all(np.abs(rows.accel[inside]) <= caps.accel * (1 + REL))
        if family != "trapezoid":
            assert np.all(np.abs(rows.jerk[inside]) <= caps.jerk * (1 + REL))
        if family == "smooth":
            assert np.all(np.abs(rows.snap[inside]) <= caps.snap * (1 + REL))
        assert caps.feed <= (LIMITS.rapid if getattr(seg, "rapid", False) else LIMITS.feed)
        points = rows.position[inside]
        # Every row lies on one of the block's segments: within 1e-9 mm of a programmed
        # line or arc, or within the blend tolerance of the corner a blend replaces.
        off = np.min([_distance_to_segment(s, points) - (BLEND_TOL if isinstance(s, Blend) else 0)
                      for s in block.segments], axis=0) if len(points) else np.zeros(1)
        assert np.max(off) < 1e-9

    last_move = [b.segment for b in planned.blocks if not isinstance(b.segment, Dwell)][-1]
    assert np.array_equal(rows.position[-1], last_move.end)
    assert rows.feed[-1] == 0.0 and rows.accel[-1] == 0.0


@pytest.mark.parametrize("family", ["smooth", "scurve"])
def test_resultant_acceleration_and_jerk_from_positions_stay_within_limits_on_arcs(family):
    """Finite differences of the sampled positions see the normal components too."""
    program = gcode.parse_file(SAMPLES / "part.ngc")
    planned = plan(program.segments, LIMITS, family)
    rows = _all_samples(planned)
    p = rows.position
    acc = np.linalg.norm(np.diff(p, 2, axis=0), axis=1) / PERIOD**2
    jerk = np.linalg.norm(np.diff(p, 3, axis=0), axis=1) / PERIOD**3
    # A central difference over a few periods averages the true value: allow 1 %.
    assert acc.max() <= LIMITS.accel * 1.01
    if family == "smooth":
        assert jerk.max() <= LIMITS.jerk * 1.01
    assert acc.max() > 0.5 * LIMITS.accel  # the limits are actually approached


def test_smooth_jerk_never_steps_by_more_than_snap_times_period():
    program = gcode.parse_file(SAMPLES / "part.ngc")
    planned = plan(program.segments, LIMITS, "smooth")
    rows = _all_samples(planned)
    assert np.max(np.abs(np.diff(rows.jerk))) <= LIMITS.snap * PERIOD * (1 + 1e-9)


def test_arcs_run_below_the_feed_that_would_overload_the_centripetal_acceleration():
    # r = 1 mm at a programmed 100 mm/s would need 10,000 mm/s^2 of centripetal
    # acceleration alone; the cap keeps the resultant within A = 1000.
    program = gcode.parse_text("G21 G17\nG1 X1 F6000\nG3 X1 Y0 I-1 J0\nM2\n")
    planned = plan(program.segments, LIMITS, "smooth")
    arc_block = [b for b in planned.blocks if isinstance(b.segment, Arc)][0]
    caps = arc_block.caps
    assert caps.feed**2 / 1.0 <= LIMITS.accel * np.sqrt(3) / 2 * (1 + 1e-9)
    # the tangential acceleration keeps at least a quarter of what the snap leaves it at
    # rest on this curvature (planner.caps._snap_room: 3 k a^2 within half of S / 2)
    assert caps.accel >= 0.25 * math.sqrt(0.5 * LIMITS.snap / 6.0) and caps.jerk > 0
    assert arc_block.profile.peak_feed <= caps.feed * (1 + 1e-12)


def test_final_position_is_exact_for_a_program_ending_in_an_inch_arc():
    program = gcode.parse_file(SAMPLES / "inch.ngc")
    planned = plan(program.segments, LIMITS, "smooth")
    rows = _all_samples(planned)
    # The program's last move is G0 Z0.2 (inch) from (0, 1.5): 5.08 mm up.
    np.testing.assert_array_equal(rows.position[-1], planned.final_position)
    np.testing.assert_allclose(rows.position[-1], [0.0, 1.5 * 25.4, 0.2 * 25.4], atol=1e-12)


def test_a_grid_that_lands_exactly_on_block_ends_has_no_duplicate_rows():
    program = gcode.parse_text("G1 X1 F600\nG4 P0.25\nM2\n")
    planned = plan(program.segments, LIMITS, "trapezoid")
    rows = _all_samples(planned)
    k = np.rint(rows.t / PERIOD).astype(int)
    assert np.array_equal(k, np.arange(len(k)))
    assert rows.t[-1] >= planned.duration - 1e-12
    # The dwell holds the end of the move for 0.25 s: 250 rows at X1.
    assert np.count_nonzero((rows.feed == 0) & (rows.position[:, 0] == 1.0)) >= 250
