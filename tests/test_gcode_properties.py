"""Random invariants of the G-code front end, derandomized (set JOUNCE_GCODE_EXAMPLES for more).

* Any text at all gives a ``Program`` or a ``GCodeError`` -- never another exception --
  and every diagnostic points inside the text.
* Random programs built from the supported subset run, and give continuous, finite
  segments; the interpreter's fast path agrees exactly with its general path.
"""

from __future__ import annotations

import math
import os

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import gcode
from gcode.interpreter import Interpreter
from gcode.segments import Arc, Dwell, fields

EXAMPLES = int(os.environ.get("JOUNCE_GCODE_EXAMPLES", "300"))

# Characters G-code is made of, so that random text often gets past the first word.
GCODE_ALPHABET = "GMXYZIJKRFPQSTNOA0123456789.-+ \t()%/;#[]\n\r"


def _check_outcome(text: str) -> None:
    try:
        program = gcode.parse_text(text)
    except gcode.GCodeError as error:
        lines = gcode.parser.split_lines(text)
        assert error.diagnostics and any(d.is_error for d in error.diagnostics)
        for d in error.diagnostics:
            assert 1 <= d.line <= max(len(lines), 1) and d.col >= 1
            assert d.code in gcode.CODES
        return
    assert isinstance(program, gcode.Program)
    for seg in program.segments:
        points = [seg.position] if isinstance(seg, Dwell) else [seg.start, seg.end]
        assert all(p.shape == (3,) for p in points)


@settings(max_examples=EXAMPLES, deadline=None, derandomize=True)
@given(st.text(st.characters(min_codepoint=1, max_codepoint=0x2FF), max_size=200))
def test_random_printable_text_gives_a_program_or_a_gcode_error(text):
    _check_outcome(text)


@settings(max_examples=EXAMPLES, deadline=None, derandomize=True)
@given(st.text(st.sampled_from(GCODE_ALPHABET), max_size=300))
def test_random_gcode_like_text_gives_a_program_or_a_gcode_error(text):
    _check_outcome(text)


def _number(draw, low=-50.0, high=50.0, decimals=None) -> str:
    value = draw(st.floats(low, high, allow_nan=False))
    if decimals is None:
        decimals = draw(st.integers(0, 4))
    return f"{value:.{decimals}f}"


@st.composite
def programs(draw) -> str:
    """A program of supported moves that LinuxCNC would accept."""
    lines = [draw(st.sampled_from(["G21", "G20"])) + " G90 G17 F" + str(draw(st.integers(1, 5000))),
             "G0 X0"]  # a motion mode for the modal lines
    for _ in range(draw(st.integers(1, 25))):
        kind = draw(st.sampled_from(["G0", "G1", "modal", "arc", "dwell", "mode", "g91"]))
        if kind in ("G0", "G1"):
            axes = draw(st.lists(st.sampled_from("XYZ"), min_size=0, max_size=3, unique=True))
            lines.append(kind + "".join(f" {a}{_number(draw)}" for a in axes))
        elif kind == "modal":
            lines.append(f"X{_number(draw)} Y{_number(draw)}")
        elif kind == "arc":
            # A centre-format full circle or a semicircle by R: always valid geometry.
            code = draw(st.sampled_from(["G2", "G3"]))
            i, j = _number(draw, 0.5, 5, 4), _number(draw, 0.5, 5, 4)
            if draw(st.booleans()):
                lines.append(f"{code} I{i} J{j} P{draw(st.integers(1, 3))} Z{_number(draw)}")
            else:
                lines.append(f"G91 {code} X{2 * float(i)} R{i}\nG90")
            lines.append("G1")  # back to a straight motion mode (a zero-length move)
        elif kind == "dwell":
            lines.append(f"G4 P{draw(st.integers(0, 3))}")
        elif kind == "mode":
            lines.append(draw(st.sampled_from(["G61", "G64", "G64 P0.01", "G61.1"])))
        else:
            lines.append(f"G91 G1 X{_number(draw)}\nG90")
    lines.append("M2")
    return "\n".join(lines) + "\n"


@settings(max_examples=EXAMPLES // 3, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(programs())
def test_random_supported_programs_run_with_continuous_finite_segments(text):
    program = gcode.parse_text(text)
    position = np.zeros(3)
    for seg in program.segments:
        if isinstance(seg, Dwell):
            assert np.array_equal(seg.position, position)
            continue
        assert np.array_equal(seg.start, position)
        assert np.all(np.isfinite(seg.end)) and math.isfinite(seg.length)
        if isinstance(seg, Arc):
            assert math.isfinite(seg.sweep) and seg.sweep != 0.0
            assert seg.start_radius == seg.start_radius  # not NaN
        position = seg.end


@settings(max_examples=EXAMPLES // 3, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(programs())
def test_fast_path_agrees_with_the_general_path_on_random_programs(text):
    def run(fast: bool):
        lines = gcode.parser.split_lines(text)
        interp = Interpreter("t", fast=fast)
        for block in gcode.Parser(lines, "t"):
            interp.execute(block)
            if interp.end_line is not None:
                break
        return interp.segments

    for a, b in zip(run(True), run(False), strict=True):
        assert type(a) is type(b)
        for name, value in fields(a).items():
            assert np.array_equal(value, getattr(b, name)), name
