"""Modal interpreter: what each supported code does, and every unsupported one failing.

Expected values are derived by hand in the comments; where a behaviour is LinuxCNC's
choice rather than geometry, the comment says what rs274 printed for the same block.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import gcode
from gcode.interpreter import Interpreter
from gcode.segments import Arc, Dwell, Line

PI = math.pi


def run(text: str) -> gcode.Program:
    return gcode.parse_text(text, "t.ngc")


def segs(text: str):
    return run(text).segments


def error(text: str) -> gcode.Diagnostic:
    with pytest.raises(gcode.GCodeError) as caught:
        run(text)
    return caught.value.diagnostics[0]


def near(a, b, tol=1e-12):
    return np.allclose(np.asarray(a, float), np.asarray(b, float), rtol=0, atol=tol)


# -- straight moves, feed, modal motion -----------------------------------------------------
def test_rapid_and_feed_lines_start_at_the_origin_in_mm_with_feed_in_mm_per_second():
    s0, s1 = segs("G0 X1 Y2 Z3\nG1 X4 F600\nM2\n")
    assert isinstance(s0, Line) and s0.rapid and s0.feed is None
    assert near(s0.start, [0, 0, 0]) and near(s0.end, [1, 2, 3]) and s0.line == 1
    # F600 mm/min = 10 mm/s.
    assert not s1.rapid and s1.feed == 10.0 and near(s1.end, [4, 2, 3]) and s1.line == 2


def test_axis_words_continue_the_modal_motion():
    s = segs("G1 X1 F60\nY1\nZ-1\nG0 X5\nY5\nM2\n")
    assert [x.rapid for x in s] == [False, False, False, True, True]
    assert near(s[2].end, [1, 1, -1]) and near(s[4].end, [5, 5, -1])
    assert all(x.feed == 1.0 for x in s[:3])


def test_axis_words_before_any_motion_code_are_an_error_as_in_rs274():
    d = error("G21 G90\nX1 Y2\nM2\n")
    assert (d.code, d.line, d.col) == ("E302", 2, 1)
    assert "axis word 'X1' with no motion mode active" in d.message


def test_g80_cancels_the_motion_mode():
    d = error("G1 X1 F100\nG80\nX2\nM2\n")
    assert (d.code, d.line) == ("E302", 3)
    assert error("G80 X1\n").code == "E303"


def test_g80_beside_another_motion_code_gives_way_to_it_as_in_rs274():
    # rs274: "G0 G80 X1" and "G80 G0 X1" both print STRAIGHT_TRAVERSE(1, 0, 0).
    for text in ("G0 G80 X1\nM2\n", "G80 G0 X1\nM2\n"):
        [s] = segs(text)
        assert s.rapid and near(s.end, [1, 0, 0])


def test_motion_code_without_axis_words_is_a_zero_length_move_as_in_rs274():
    # rs274 prints STRAIGHT_TRAVERSE and STRAIGHT_FEED to the current point for these.
    s = segs("G0 X1\nG0\nG1 F100\nM2\n")
    assert len(s) == 3 and s[1].rapid and s[2].feed == 100 / 60
    assert s[1].length == 0.0 and s[2].length == 0.0 and near(s[2].end, [1, 0, 0])


def test_zero_length_moves_are_emitted():
    s = segs("G1 X1 F100\nX1\nG0 X1 Y0\nM2\n")
    assert [x.length for x in s] == [1.0, 0.0, 0.0]


def test_feed_moves_need_a_feed_rate():
    d = error("G21\nG1 X1\n")
    assert (d.code, d.line, d.col) == ("E305", 2, 1)
    assert d.message.startswith("cannot do g1 with zero feed rate")
    assert error("G1 X1 F0\n").code == "E305"
    assert error("G1 F0\nX1\n").col == 1
    assert error("G2 X1 I.5\n").message.startswith("cannot make arc with zero feed rate")
    assert error("G1 F-10 X1\n").code == "E306"


def test_feed_is_modal_and_rapids_do_not_use_it():
    s = segs("G1 X1 F120\nG0 X0\nG1 X2\nM2\n")
    assert [x.feed for x in s] == [2.0, None, 2.0]


def test_segments_are_continuous_and_their_points_read_only():
    s = segs("G1 X1 F100\nG2 X2 I.5\nG0 Z1\nG4 P1\nG1 X0\nM2\n")
    for a, b in zip(s, s[1:]):
        end = a.position if isinstance(a, Dwell) else a.end
        start = b.position if isinstance(b, Dwell) else b.start
        assert np.array_equal(end, start)
    with pytest.raises(ValueError):
        s[0].end[0] = 5.0


# -- distance modes and units ---------------------------------------------------------------
def test_incremental_distance_mode_adds_to_the_current_point():
    s = segs("G0 X1 Y1\nG91\nG0 X1 Y-2\nX1\nG90 X0\nM2\n")
    assert near(s[1].end, [2, -1, 0]) and near(s[2].end, [3, -1, 0]) and near(s[3].end, [0, -1, 0])


def test_inch_programs_are_converted_to_mm_once_coordinates_centres_radii_and_feed():
    program = run("G20\nG1 X1 F10\nG3 X1 Y2 I0 J1\nG2 X3 Y2 R1\nG64 P0.01\nG0 Z1\nM2\n")
    line, arc_ijk, arc_r, rapid = program.segments
    assert program.inch
    assert near(line.end, [25.4, 0, 0]) and line.feed == pytest.approx(10 * 25.4 / 60)
    assert near(arc_ijk.center[:2], [25.4, 25.4]) and near(arc_ijk.end, [25.4, 50.8, 0])
    # R1 inch = 25.4 mm: a semicircle from X1 to X3 about X2.
    assert near(arc_r.center[:2], [50.8, 50.8], 1e-9) and arc_r.sweep == pytest.approx(-PI)
    assert rapid.blend_tol == pytest.approx(0.254) and near(rapid.end, [76.2, 50.8, 25.4])


def test_switching_back_to_g21_keeps_the_position_and_reads_mm_again():
    program = run("G20 G0 X1\nG21 G0 Y1\nG1 X0 F60\nM2\n")
    assert near(program.segments[1].end, [25.4, 1, 0]) and program.segments[2].feed == 1.0
    assert program.inch


def test_f_on_the_line_that_selects_g20_is_read_in_the_previous_units_with_a_warning():
    # LinuxCNC's order of execution sets the feed (step 4) before the units (step 16);
    # rs274 prints SET_FEED_RATE(10) before USE_LENGTH_UNITS(CANON_UNITS_INCHES).
    program = run("G20 F10 G1 X1\nM2\n")
    assert program.segments[0].feed == pytest.approx(10 / 60)
    [w] = program.warnings
    assert (w.code, w.line, w.col, w.severity) == ("W101", 1, 5, "warning")
    assert run("G20\nF10 G1 X1\nM2\n").segments[0].feed == pytest.approx(10 * 25.4 / 60)
    assert run("G21 F10 G1 X1\nM2\n").warnings == []  # no change of units, no warning


def test_program_that_never_selects_g20_is_not_inch():
    assert not run("G21 G0 X1\nM2\n").inch


# -- arcs -----------------------------------------------------------------------------------
def test_g2_and_g3_quarter_circles_in_xy_with_ijk_centres():
    cw, ccw = segs("G1 X10 F100\nG2 X20 Y-10 I0 J-10\nG3 X30 Y0 I10 J0\nM2\n")[1:]
    # G2 from (10, 0) about (10, -10) to (20, -10): a clockwise quarter turn.
    assert isinstance(cw, Arc) and cw.plane == 17
    assert near(cw.center, [10, -10, 0]) and cw.sweep == pytest.approx(-PI / 2)
    assert cw.radius == pytest.approx(10) and cw.length == pytest.approx(5 * PI)
    # G3 from (20, -10) about (30, -10) to (30, 0): from angle pi counter-clockwise to
    # angle pi/2 is three quarters of a turn (down, round and up).
    assert near(ccw.center, [30, -10, 0]) and ccw.sweep == pytest.approx(3 * PI / 2)


@pytest.mark.parametrize("code,r,centre,sweep", [
    # From (0, 0) to (10, 10) with |R| = 10: the centres are (10, 0) and (0, 10).
    # G2 R10: clockwise the short way, about (10, 0), a quarter turn.
    ("G2", "10", (10, 0), -PI / 2),
    # G2 R-10: clockwise the long way, about (0, 10), three quarters.
    ("G2", "-10", (0, 10), -3 * PI / 2),
    ("G3", "10", (0, 10), PI / 2),
    ("G3", "-10", (10, 0), 3 * PI / 2),
])
def test_r_form_arcs_take_the_short_way_for_positive_r_and_the_long_way_for_negative(
        code, r, centre, sweep):
    [arc] = segs(f"G17 F100\n{code} X10 Y10 R{r}\nM2\n")
    assert near(arc.center[:2], centre, 1e-12) and arc.sweep == pytest.approx(sweep)
    assert near(arc.end, [10, 10, 0])


def test_r_form_semicircle_and_a_radius_just_too_small_within_tolerance():
    [arc] = segs("G2 X10 R5 F100\nM2\n")
    assert near(arc.center[:2], [5, 0], 1e-12) and arc.sweep == pytest.approx(-PI)
    # Half the chord exceeds |R| by 0.001 mm < 0.00127 mm: accepted as a semicircle.
    [arc] = segs("G2 X10.002 R5 F100\nM2\n")
    assert arc.sweep == pytest.approx(-PI)
    assert error("G2 X10.003 R5 F100\n").code == "E408"


def test_ijk_arc_ending_where_it_starts_is_a_full_circle_and_p_adds_turns():
    full, three, helix = segs("F100\nG2 X0 Y0 I5\nG3 I5 J0 P3\nG2 Z-4 J5 P2\nM2\n")
    assert near(full.center[:2], [5, 0]) and full.sweep == pytest.approx(-2 * PI)
    assert full.length == pytest.approx(10 * PI)
    assert three.sweep == pytest.approx(6 * PI) and near(three.end, [0, 0, 0])
    # Two turns of a helix of radius 5 dropping 4 mm: length hypot(2 * 2 pi 5, 4).
    assert helix.sweep == pytest.approx(-4 * PI) and helix.rise == -4.0
    assert helix.length == pytest.approx(math.hypot(20 * PI, 4))
    assert near(helix.end, [0, 0, -4])


def test_p_turns_on_a_partial_arc_add_whole_turns():
    [arc] = segs("G3 X-5 Y5 I-5 P2 F100\nM2\n")
    # From (0,0) about (-5, 0): start angle 0, end angle pi/2, plus one whole turn.
    assert arc.sweep == pytest.approx(PI / 2 + 2 * PI)


def test_p_on_an_arc_must_be_a_whole_number_of_at_least_one():
    assert error("G2 X0 I1 P1.5 F1\n").code == "E309"
    assert "should be 1 or greater" in error("G2 X0 I1 P0 F1\n").message
    assert segs("G2 X0 I1 P2.0004 F1\nM2\n")[0].sweep == pytest.approx(-4 * PI)


def test_a_block_with_only_a_centre_word_continues_a_modal_arc():
    # rs274: "G2 X0 I-.5" then "I1" prints a second ARC_FEED (a full circle).
    s = segs("G1 X1 F60\nG2 X0 I-.5\nI1\nM2\n")
    assert isinstance(s[2], Arc) and near(s[2].center[:2], [1, 0])
    assert s[2].sweep == pytest.approx(-2 * PI)


def test_helix_in_xy_moves_z_linearly():
    [arc] = segs("G3 X0 Y10 Z5 I0 J5 F100\nM2\n")
    mid = arc.point(np.array([arc.length / 2]))[0]
    assert near(mid, [5, 5, 2.5], 1e-9)


def test_zx_plane_g18_arcs_use_k_and_i_and_run_from_z_towards_x():
    # G18: first axis Z, second X. G3 from (X0, Z0) about (X5, Z0) to (X10, Z0) sweeps
    # +pi through the point Z = +5 (counter-clockwise seen from +Y, RS274NGC).
    [arc] = segs("G18 G3 X10 Z0 I5 K0 F100\nM2\n")
    assert arc.plane == 18 and arc.sweep == pytest.approx(PI)
    assert near(arc.center, [5, 0, 0])
    assert near(arc.point(np.array([arc.length / 2]))[0], [5, 0, 5], 1e-9)
    [arc] = segs("G18 G2 X10 Z0 Y3 R5 F100\nM2\n")
    assert near(arc.point(np.array([arc.length / 2]))[0], [5, 1.5, -5], 1e-9)


def test_yz_plane_g19_arcs_use_j_and_k():
    [arc] = segs("G19 G2 Y10 Z0 J5 K0 F100\nM2\n")
    # G19: first Y, second Z (seen from +X, Y to the right and Z up). G2 from Y0 to Y10
    # about Y5 goes clockwise from 9 o'clock over the top: through Z = +5.
    assert arc.plane == 19 and arc.sweep == pytest.approx(-PI)
    assert near(arc.point(np.array([arc.length / 2]))[0], [0, 5, 5], 1e-9)


@pytest.mark.parametrize("plane,word,name", [("G17", "K1", "XY"), ("G18", "J1", "XZ"),
                                             ("G19", "I1", "YZ")])
def test_centre_words_outside_the_plane_are_errors_as_in_linuxcnc(plane, word, name):
    d = error(f"{plane} G2 X1 Y1 Z1 {word} F10\n")
    assert d.code == "E403" and d.col == len(plane) + 14
    assert f"{word[0]} word given for arc in {name} plane" in d.message


def test_incremental_centres_by_default_and_absolute_after_g90_1():
    a, b, c = segs("G0 X10 Y10\nG91 G2 X10 Y0 I5 F100\nG90 G90.1 G3 X10 Y10 I15 J10\n"
                   "G91.1 G2 X20 Y10 I5 J0\nM2\n")[1:]
    assert near(a.center[:2], [15, 10]) and near(a.end, [20, 10, 0])
    assert near(b.center[:2], [15, 10])
    assert near(c.center[:2], [15, 10])
    d = error("G90.1 G2 X2 I1 F10\n")
    assert d.code == "E404" and "J word missing in absolute center arc" in d.message


def test_arc_within_linuxcncs_tolerance_keeps_its_true_end_point_as_a_spiral():
    # Centre 24.9859 from a start at 0 and end at 50: r1 = 24.9859, r2 = 25.0141,
    # abs_err 0.0282 < 2 * 0.01 * sqrt 2 = 0.02828 mm.
    [arc] = segs("G2 X50 I24.9859 F100\nM2\n")
    assert list(arc.end) == [50.0, 0.0, 0.0]
    assert arc.start_radius == pytest.approx(24.9859) and arc.end_radius == pytest.approx(25.0141)


@pytest.mark.parametrize("units,x,i,ok", [
    # Start X0, end X = x, centre offset I = i: r1 = i, r2 = x - i.
    # mm, t_abs = 2 * 0.01 * sqrt 2 = 0.028284: abs_err 0.0282 passes, 0.0284 (0.11 %) fails.
    ("G21", 50, "24.9859", True), ("G21", 50, "24.9858", False),
    # inch, t_abs = 0.0028284: past t_abs the 0.1 % relative limit decides:
    # abs_err 0.0099 on r = 10 (0.099 %) passes, 0.0101 (0.101 %) fails.
    ("G20", 20, "9.99505", True), ("G20", 20, "9.99495", False),
    # Past 100 * t_abs = 0.28284 inch everything fails, even at 0.095 %.
    ("G20", 600, "299.859", True), ("G20", 600, "299.858", False),
])
def test_arc_radius_tolerance_is_linuxcncs_in_program_units(units, x, i, ok):
    text = f"{units}\nG2 X{x} I{i} F10\nM2\n"
    if ok:
        assert isinstance(segs(text)[0], Arc)
    else:
        d = error(text)
        assert d.code == "E407" and "r1=" in d.message and "r2=" in d.message


def test_radius_mismatch_message_gives_both_radii_in_program_units():
    d = error("G20\nG0 X1\nG2 X2 I0.6 F10\n")
    assert (d.code, d.line, d.col) == ("E407", 3, 1)
    # r1 = 0.6, r2 = |2 - 1.6| = 0.4 inch; abs 0.2, rel 0.2 / 0.6 = 33.33 %.
    assert d.message == ("radius to end of arc differs from radius to start: "
                         "start=(X1.0000,Y0.0000) center=(X1.6000,Y0.0000) "
                         "end=(X2.0000,Y0.0000) r1=0.6000 r2=0.4000 abs_err=0.2 "
                         "rel_err=33.3333%")


@pytest.mark.parametrize("text,code,col,message", [
    ("G2 X1 F10", "E401", 1, "R i j k words all missing for arc 'G2'"),
    ("G1 X1 F10\nG2 X2", "E401", 1, "R i j k words all missing for arc 'G2'"),
    ("G3 X1 R1 J1 F10", "E402", 10, "mixed radius-ijk format for arc"),
    ("G2 Z1 R1 F10", "E405", 1, "X and Y words missing for arc in XY plane"),
    ("G18 G2 X1 R5 F10\nG2 Y3 R5", "E405", 1, "Z and X words missing for arc in XZ plane"),
    ("G2 X0 I0 F10", "E406", 1, "zero-radius arc 'G2'"),
    ("G2 X1 I0.00001 F10", "E406", 1, "zero-radius arc"),
    ("G2 X0.001 R0 F10", "E406", 11, "zero-radius arc 'G2' with 'R0'"),
    ("G2 X3 R1 F10", "E408", 7, "arc radius too small to reach end point: 'R1' but the end "
                                "point is 3.0000 away, expected |R| >= 1.5000"),
    ("G3 X0 Y0 Z1 R1 F10", "E409", 1, "current point same as end point of arc 'G3'"),
])
def test_arc_errors_name_the_arc_and_say_what_was_expected(text, code, col, message):
    d = error(text + "\n")
    assert (d.code, d.col) == (code, col) and message in d.message


# -- dwell, path control, program end -------------------------------------------------------
def test_g4_dwells_p_seconds_at_the_current_point_before_the_lines_motion():
    # rs274 order of execution: "G4 P1 X1" under G1 dwells, then moves.
    s = segs("G1 X2 F60\nG4 P1.5 X1\nG20 G4 P2\nM2\n")
    assert isinstance(s[1], Dwell) and s[1].seconds == 1.5 and near(s[1].position, [2, 0, 0])
    assert isinstance(s[2], Line) and near(s[2].end, [1, 0, 0])
    assert s[3].seconds == 2.0  # seconds are not a length


def test_g4_needs_a_non_negative_p_and_cannot_share_p_with_an_arc():
    assert error("G4\n").code == "E307"
    assert "is negative" in error("G4 P-1\n").message
    assert error("G2 X1 I1 G4 P1 F10\n").code == "E308"


def test_m0_and_m1_pause_with_a_zero_second_dwell_after_the_lines_motion():
    s = segs("G0 X1 M0\nM1\nM2\n")
    assert isinstance(s[1], Dwell) and s[1].seconds == 0.0 and near(s[1].position, [1, 0, 0])
    assert isinstance(s[2], Dwell) and s[2].line == 2


@pytest.mark.parametrize("end", ["M2", "M30", "m02", "M30 G0 X9"])
def test_m2_and_m30_end_the_program_and_later_lines_are_not_read(end):
    program = run(f"G0 X1\n{end}\nG0 X2\nthis is not G-code &&&\n")
    assert program.end_line == 2 and program.warnings == []
    assert [s.end[0] for s in program.segments] == ([1.0, 9.0] if "X9" in end else [1.0])


def test_a_program_without_m2_ends_at_the_end_of_the_file_with_a_warning():
    program = run("G0 X1\nG0 X2\n")
    assert program.end_line is None and len(program.segments) == 2
    assert [(w.code, w.line) for w in program.warnings] == [("W103", 2)]


def test_path_control_modes_mark_the_following_segments():
    s = segs("G0 X1\nG61\nG0 X2\nG64 P0.05\nG0 X3\nG61.1 G0 X4\nG64 G0 X5\nG64 P0 G0 X6\n"
             "M2\n")
    assert [(x.exact_stop, x.blend_tol) for x in s] == [
        (False, None), (True, None), (False, 0.05), (True, None), (False, None),
        (False, None)]


def test_g64_q_is_accepted_and_ignored_with_one_warning():
    program = run("G64 P0.01 Q0.01\nG64 P0.02 Q0.02\nG0 X1\nM2\n")
    assert program.segments[0].blend_tol == 0.02
    assert [w.code for w in program.warnings] == ["W104"]


def test_spindle_tool_coolant_and_cancel_codes_are_accepted_and_move_nothing():
    program = run("G17 G21 G40 G49 G90 G94 G91.1\nT1 M6\nS12000 M3\nM4\nM5\nM7\nM8\nM9\n"
                  "G0 X1\nM2\n")
    assert len(program.segments) == 1


# -- what is not supported ------------------------------------------------------------------
@pytest.mark.parametrize("word,what", [
    ("G95", "feed per revolution"),
    ("G33", "spindle-synchronized"), ("G38.2", "probing"), ("G17.1", "UV plane"),
    ("G84", "tapping cycle"), ("G74", "tapping cycle"), ("G88", "manual retract"),
    ("G76", "threading"),
    ("G7", "lathe"), ("G70", "Mach3"), ("G12", ""),
    ("G1.5", ""),
    ("M19", "spindle orientation"), ("M60", "pallet"), ("M62", "I/O"), ("M100", "user"),
    ("M428", ""), ("M48", "override"), ("M70", "modal state"),
])
def test_unsupported_code_is_an_error_naming_it_at_its_column(word, what):
    d = error(f"G0 X1\nG0 {word}\n")
    code = word.split()[0]
    assert (d.code, d.line, d.col) == ("E201", 2, 4)
    assert d.message.startswith(f"unsupported code '{code}'") and what in d.message
    assert "expected one of" in d.message


@pytest.mark.parametrize("word,what", [
    ("U1", "axis"), ("V1", "axis"), ("W1", "axis"), ("D1", "cutter radius offset"), ("E1", "extruder"),
])
def test_unsupported_word_letter_is_an_error_naming_it(word, what):
    d = error(f"G0 X1 {word}\n")
    assert (d.code, d.col) == ("E202", 7)
    assert d.message.startswith(f"unsupported word '{word}' ({what}")


@pytest.mark.parametrize("text,code,col,message", [
    ("G0 X#<y>", "E312", 5, "named parameter #<y> not defined"),
    ("#0 = 1", "E312", 1, "parameter number #0 out of range"),
    ("G0 X#5602", "E312", 5, "parameter number #5602 out of range: expected 1 to 5601"),
    ("#5420 = 1", "E312", 1, "parameter #5420 is read-only"),
    ("#<_x> = 1", "E312", 1, "cannot assign to read-only parameter #<_x>"),
    ("G0 X#1.5", "E313", 5, "non-integer value 1.5 for a parameter number"),
    ("G0 X[1/0]", "E311", 7, "attempt to divide by zero"),
    ("G0 X[SQRT[-1]]", "E311", 6, "negative argument to sqrt"),
    ("G0 X[5 MOD 0]", "E311", 8, "not a number"),
    ("G0 X[10 ** 400]", "E311", 9, "infinity"),
    ("G0 X[-8 ** 0.5]", "E311", 9, "attempt to raise negative to non-integer power"),
    ("G[#1 - 1] X1", "E107", 1, "bad code number in 'G[#1-1]' (value -1)"),
])
def test_expression_and_parameter_errors_name_the_operation_at_its_column(text, code, col,
                                                                         message):
    d = error(text + "\n")
    assert (d.code, d.col) == (code, col) and message in d.message, d


@pytest.mark.parametrize("text,col", [
    ("G41 D1", 1), ("G42 D1", 1), ("G41.1 D1", 1), ("G1 X1 F1 G42.1", 10)])
def test_cutter_radius_compensation_is_a_clear_error(text, col):
    d = error(text + "\n")
    code = text.split()[-1] if "G42.1" in text else text.split()[0]
    assert (d.code, d.col) == ("E201", col)
    assert d.message.startswith(f"cutter radius compensation ({code}) is not supported")


def test_of_several_unsupported_things_the_leftmost_is_reported():
    assert error("G0 U1 G5.1\n").col == 4
    assert error("G0 G5.1 U1\n").col == 4


@pytest.mark.parametrize("line,col,first,second", [
    ("G17 G18", 5, "G17", "G18"), ("G90 G91", 5, "G90", "G91"), ("G20 G21", 5, "G20", "G21"),
    ("G90.1 G91.1", 7, "G90.1", "G91.1"), ("G61 G64", 5, "G61", "G64"), ("G0 G1 X1", 4, "G0", "G1"),
    ("G1 G1 X1 F1", 4, "G1", "G1"), ("M3 M4", 4, "M3", "M4"), ("M7 M8", 4, "M7", "M8"),
    ("M0 M2", 4, "M0", "M2"),
])
def test_two_codes_from_one_modal_group_are_an_error(line, col, first, second):
    d = error(line + "\n")
    assert (d.code, d.col) == ("E301", col)
    assert f"'{first}' and '{second}'" in d.message


@pytest.mark.parametrize("text,col,message", [
    ("G0 X1 I1", 7, "I word with no G2 or G3 to use it"),
    ("G1 X1 K1 F1", 7, "K word with no G2 or G3 to use it"),
    ("G1 X1 F1 P1", 10, "P word with no G2, G3, G4, G10, G64 or dwelling cycle to use it"),
    ("G0 X1 Q1", 7, "Q word with no G64, G73, G83 or M61 to use it"),
    ("G0 X1 L1", 7, "L word with no g code that uses it"),
    ("G0 X1 H1", 7, "H word with no G43 to use it"),
    ("G61 R0.5", 5, "R word with no g code that uses it"),
    ("G1 X1 F1\nR2", 1, "R word with no g code that uses it"),
])
def test_words_with_no_code_to_use_them_are_errors_as_in_linuxcnc(text, col, message):
    d = error(text + "\n")
    assert (d.code, d.col) == ("E304", col) and message in d.message


def test_interpreter_stops_at_its_first_error():
    with pytest.raises(gcode.GCodeError) as caught:
        run("G41\nG54\nM2\n")
    assert [d.line for d in caught.value.diagnostics] == [1]


def test_fast_path_and_general_path_give_identical_segments(monkeypatch):
    text = ("G21 G90 G17\nG0 X1 Y2 Z3\nG1 X2 F300\nY3\nZ-1 F100\nG0 X0\nX1\nG1 X1 Y1 Z1\n"
            "G91\nX1\nG1 Y-1 F50\nG90\nG2 X3 Y1 I1\nX5 Y1 R1\nG1 X6\nG20 G1 X1 F10\nX2 Y2\n"
            "G0 Z1\nG1\nM2\n")
    fast = run(text)
    monkeypatch.setattr(gcode, "Interpreter",
                        lambda filename, settings=None: Interpreter(filename, fast=False,
                                                                    settings=settings))
    slow = run(text)
    assert len(fast.segments) == len(slow.segments)
    for a, b in zip(fast.segments, slow.segments):
        assert type(a) is type(b) and a.line == b.line
        for name in ("start", "end", "feed", "rapid", "exact_stop", "blend_tol", "center",
                     "sweep"):
            assert np.array_equal(getattr(a, name, 0), getattr(b, name, 0)), name
