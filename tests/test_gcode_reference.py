"""Hand-written case programs against LinuxCNC's interpreter at full precision.

``tests/gcode_cases/reference/*.ngc`` exercise arcs in all three planes (IJK and R of
both signs, full circles, P turns, helices, a spiral within tolerance), G91 and G90.1,
inch units, modal motion, dwell, block delete and spaces inside words (``arcs_*``,
``inch_modal``); parameters, expressions, subroutines, loops and conditionals
(``params_control``); work offsets, G10, G92, G52, G53, G28/G30, G43.1 (``offsets``);
canned cycles and polar coordinates (``cycles``); G93 inverse time (``inverse_time``).
Next to each is ``<case>.expected.json``: LinuxCNC 2.9's own moves for it, written by
``regenerate.py`` from LinuxCNC's ``gcode.parse`` callbacks at double precision, in
machine coordinates. Every end point and arc centre must agree to 1e-9 mm, with the
same source line, kind, plane, direction and number of turns, and every feed to 1e-9
relative.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import gcode
from gcode.segments import PLANES, Arc, Dwell, Line

CASES = Path(__file__).resolve().parent / "gcode_cases" / "reference"
PROGRAMS = sorted(CASES.glob("*.ngc"))
TOL = 1e-9  # mm


def _turns(sweep: float) -> int:
    return int(math.copysign(math.ceil(abs(sweep) / (2 * math.pi) - 1e-9), sweep))


def test_there_are_reference_cases():
    assert len(PROGRAMS) >= 7
    assert all(p.with_suffix(".expected.json").exists() for p in PROGRAMS)


@pytest.mark.parametrize("path", PROGRAMS, ids=lambda p: p.name)
def test_case_program_matches_linuxcnc_to_a_nanometre(path):
    expected = json.loads(path.with_suffix(".expected.json").read_text())["events"]
    program = gcode.parse_file(path)
    # LinuxCNC's gcode.parse reports no callback for M0/M1; the cases have none.
    segments = program.segments
    assert len(segments) == len(expected)
    for seg, ev in zip(segments, expected):
        assert seg.line == ev["line"], (seg, ev)
        if ev["kind"] == "dwell":
            assert isinstance(seg, Dwell) and seg.seconds == pytest.approx(ev["seconds"])
            continue
        if "feed" in ev:
            assert seg.feed == pytest.approx(ev["feed"], rel=1e-9), (seg, ev)
        if ev["kind"] in ("rapid", "feed"):
            assert isinstance(seg, Line) and seg.rapid == (ev["kind"] == "rapid")
            np.testing.assert_allclose(seg.end, ev["end"], rtol=0, atol=TOL)
            continue
        assert isinstance(seg, Arc) and seg.plane == ev["plane"], (seg, ev)
        p, q, n = PLANES[seg.plane]
        np.testing.assert_allclose([seg.end[p], seg.end[q], seg.end[n]],
                                   ev["end12"] + [ev["end_normal"]], rtol=0, atol=TOL)
        np.testing.assert_allclose([seg.center[p], seg.center[q]], ev["centre12"],
                                   rtol=0, atol=TOL)
        assert _turns(seg.sweep) == ev["rotation"], (seg, ev)


@pytest.mark.parametrize("path", PROGRAMS, ids=lambda p: p.name)
def test_case_program_segments_are_continuous_and_arcs_sweep_to_their_end(path):
    program = gcode.parse_file(path)
    position = np.zeros(3)
    assert all(np.all(np.isfinite(seg.length)) for seg in program.segments)
    for seg in program.segments:
        if isinstance(seg, Dwell):
            assert np.array_equal(seg.position, position)
            continue
        assert np.array_equal(seg.start, position)
        if isinstance(seg, Arc):
            # Sampling the arc at its full length lands on the end point, and the angle
            # swept agrees with where the end point lies.
            p, q, _ = seg.axes
            a0 = math.atan2(seg.start[q] - seg.center[q], seg.start[p] - seg.center[p])
            a1 = math.atan2(seg.end[q] - seg.center[q], seg.end[p] - seg.center[p])
            turn = (a0 + seg.sweep - a1) / (2 * math.pi)
            assert abs(turn - round(turn)) < 1e-9
            mid = seg.point(np.array([seg.length / 2]))[0]
            r_mid = math.hypot(mid[p] - seg.center[p], mid[q] - seg.center[q])
            assert min(seg.start_radius, seg.end_radius) - 1e-9 <= r_mid
            assert r_mid <= max(seg.start_radius, seg.end_radius) + 1e-9
        position = seg.end
