"""G10 L2 R: coordinate systems rotated about Z, as LinuxCNC's canon applies them.

machine = R (program + G92) + origin + tool, with R the rotation of the coordinate system
in force; G53 moves are machine coordinates and ignore it. Checked against rs274 where
it is installed, and by hand.
"""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

import gcode

# Two rotated systems, lines, G91, arcs (IJ and R), G92, polar words, G43.1, G28 with an
# axis, G10 L20 in a rotated system, a canned cycle, G53, and a rotation of the active one.
PROGRAM = """G21 G90 G17
G10 L2 P2 X10 Y5 Z0 R30
G10 L2 P3 X-4 Y2 R-60
G55
G0 X1 Y1
G1 X5 Y2 F600
G91 G1 X2 Y1
G90
G2 X10 Y3 I1.5 J0
G3 X6 Y4 R3
G92 X0 Y0
G0 X1 Y1
G92.1
G1 @3 ^45
G43.1 Z1 X0.5
G0 X1 Y1
G49
G28.1
G0 X3 Y3
G28 X2
G10 L20 P2 X0 Y0
G0 X1 Y0
G56
G0 X1 Y1
G81 X2 Y2 Z-1 R1
G80
G54
G0 X0 Y0
G53 G0 X5
G10 L2 P0 R15
G0 X2 Y2
M2
"""


def test_a_move_in_a_rotated_system_lands_where_the_rotation_puts_it():
    segments = gcode.parse_text("G10 L2 P1 X10 Y5 R90\nG0 X1 Y2\nG1 X2 Y2 F600\nM2\n").segments
    # R90 about the origin (10, 5): program (1, 2) is machine (10 - 2, 5 + 1)
    assert segments[0].end.tolist() == [8.0, 6.0, 0.0]
    assert segments[1].end.tolist() == [8.0, 7.0, 0.0]


def test_g53_ignores_the_rotation_and_the_program_point_follows_the_machine():
    segments = gcode.parse_text("G10 L2 P1 R45\nG53 G0 X1 Y1\nG91 G0 X1\nM2\n").segments
    assert segments[0].end.tolist() == [1.0, 1.0, 0.0]
    # one program unit along the rotated X: (cos 45, sin 45)
    assert np.allclose(segments[1].end, [1 + math.sqrt(0.5), 1 + math.sqrt(0.5), 0.0],
                       rtol=0, atol=1e-15)


def test_an_xy_arc_turns_with_the_system_and_keeps_its_sweep():
    plain = gcode.parse_text("G0 X1\nG3 X-1 Y0 I-1 J0 F600\nM2\n").segments[1]
    turned = gcode.parse_text("G10 L2 P1 R90\nG0 X1\nG3 X-1 Y0 I-1 J0 F600\nM2\n").segments[1]
    assert turned.sweep == plain.sweep == math.pi
    assert np.allclose(turned.end, [0.0, -1.0, 0.0], rtol=0, atol=1e-15)
    assert np.allclose(turned.center, [0.0, 0.0, 0.0], rtol=0, atol=1e-15)


def test_an_arc_outside_the_xy_plane_of_a_rotated_system_is_an_error():
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_text("G10 L2 P1 R30\nG18 G2 X1 Z0 I0.5 K0 F100\nM2\n")
    d = caught.value.diagnostics[0]
    assert (d.code, d.line, d.col) == ("E203", 2, 5)
    assert "rotated by 30 degrees" in d.message and "expected G17" in d.message


@pytest.mark.skipif(shutil.which("rs274") is None, reason="rs274 (LinuxCNC) not installed")
def test_rotated_systems_agree_with_rs274(tmp_path):
    from test_gcode_corpus import compare_with_canon, rs274_events

    path = tmp_path / "rotation.ngc"
    path.write_text(PROGRAM)
    events = rs274_events(path)
    assert sum(1 for e in events if e[0] != "mode") == 20
    assert compare_with_canon(gcode.parse_file(path), events) == []



@pytest.mark.parametrize("text,line,col,message", [
    ("G10 L2 P1 R30\nG0 X0 Y0\nG5.2 X0 Y0 P1 L3 F600\nX10 Y10 P1\nX20 Y0 P1\nG5.3\n", 3, 1,
     "'G5.2' in a coordinate system rotated by 30 degrees"),
    ("G0 X0 Y0\nG5.2 X0 Y0 P1 L3 A10 F600\nX10 Y10 P1\nX20 Y0 P1\nG5.3\n", 2, 18,
     "rotary axis word 'A10' with 'G5.2' is not supported"),
])
def test_splines_and_nurbs_refuse_rotated_systems_and_rotary_words(text, line, col, message):
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_text(text + "M2\n")
    d = caught.value.diagnostics[0]
    assert (d.code, d.line, d.col) == ("E203", line, col) and message in d.message
