"""gcode.nurbs_blocks: G06.2 / G6.2 and G5.2 / G5.3 sequences and G5 / G5.1 splines read
into ``Nurbs`` segments, their words in program units and offsets, G91, and the errors at
the line and column of the offending word."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import gcode
from gcode.nurbs import Nurbs
from gcode.segments import Line

HERE = Path(__file__).resolve().parent
SAMPLES = HERE.parent / "samples"
REFERENCE = Path("/work/shared/reference/nurbs")
needs_reference = pytest.mark.skipif(not (REFERENCE / "curves").is_dir(),
                                     reason=f"no reference curves in {REFERENCE}")

# Omega (CNCLite), degree 2: a small curve with weights 1 and 2.
OMEGA = [(0, 1), (0, 0), (6, 0), (4, 2), (1, 11), (5, 16), (11, 16), (15, 11), (12, 2),
         (10, 0), (16, 0), (16, 1)]
OMEGA_W = [1, 2, 2, 1, 1, 1, 1, 1, 1, 2, 2, 1]


def curves(text: str, settings: gcode.Settings | None = None) -> list[Nurbs]:
    program = gcode.parse_text(text, "t.ngc", settings)
    return [s for s in program.segments if isinstance(s, Nurbs)]


def error(text: str) -> gcode.Diagnostic:
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_text(text, "t.ngc")
    return caught.value.diagnostics[0]


def fanuc(points, weights, knots, rank, head="G0 X0 Y1\n", tail="G01 X16 Y1\nM30\n"):
    lines = [head.rstrip("\n")]
    for i, ((x, y), w) in enumerate(zip(points, weights)):
        lines.append(("G06.2 P%d " % rank if i == 0 else "") +
                     f"K{knots[i]} X{x} Y{y} R{w}" + (" F600" if i == 0 else ""))
    lines += [f"K{k}" for k in knots[len(points):]]
    return "\n".join(lines) + "\n" + tail


OMEGA_KNOTS = [0, 0, 0, .1, .2, .3, .4, .5, .6, .7, .8, .9, 1, 1, 1]


def test_fanuc_sequence_gives_one_curve_with_the_programmed_points_weights_and_knots():
    [seg] = curves(fanuc(OMEGA, OMEGA_W, OMEGA_KNOTS, 3))
    c = seg.curve
    assert c.degree == 2 and seg.line == 2 and seg.feed == 10.0
    assert np.array_equal(c.control_points[:, :2], np.array(OMEGA, float))
    assert np.array_equal(c.weights, OMEGA_W) and np.array_equal(c.knots, OMEGA_KNOTS)
    assert seg.length == pytest.approx(52.09328241258937, rel=1e-12)  # the reference value


def test_default_rank_is_4_and_missing_coordinates_keep_the_previous_points():
    text = ("G0 X0 Y0 Z5\nG06.2 K0 X0 Y0 F60\nK0 X1\nK0 Y1\nK0 Z2\nK1\nK1\nK1\nK1\n"
            "G1 X0\nM2\n")
    [seg] = curves(text)
    assert seg.curve.degree == 3
    assert seg.curve.control_points.tolist() == [[0, 0, 5], [1, 0, 5], [1, 1, 5], [1, 1, 2]]


def test_linuxcnc_g6_2_dialect_with_integer_knots_is_the_same_curve():
    lines = ["G0 X0 Y1", "F600", "G6.2 X0 Y1 R1 K0 P3 Q1"]
    for (x, y), w, k in zip(OMEGA[1:], OMEGA_W[1:], OMEGA_KNOTS[1:12]):
        lines.append(f"    X{x} Y{y} R{w} K{round(k * 10)}")
    lines += ["G6.2 K10"] * 3 + ["G1 X16 Y1", "M2"]
    [g6] = curves("\n".join(lines) + "\n")
    [fa] = curves(fanuc(OMEGA, OMEGA_W, OMEGA_KNOTS, 3))
    assert g6.line == 3
    assert np.allclose(g6.curve.knots, np.array(OMEGA_KNOTS) * 10, rtol=0, atol=1e-12)
    u = np.linspace(0, 1, 101)
    assert np.max(np.abs(g6.curve.points(10 * u) - fa.curve.points(u))) < 1e-12
    assert g6.length == pytest.approx(fa.length, rel=1e-13)


def test_g5_2_builds_linuxcncs_uniform_clamped_knots_and_takes_the_current_point_first():
    text = "G0 X0 Y1\nF600\nG5.2 L3 X0 Y0 P2\n" + "".join(
        f"X{x} Y{y} P{w}\n" for (x, y), w in zip(OMEGA[2:], OMEGA_W[2:])) + "G5.3\nM2\n"
    [seg] = curves(text)
    # n + 1 = 12 points of order k = 3: 0 0 0, 1 .. n - k + 1 = 9, then 10 10 10
    assert seg.curve.knots.tolist() == [0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 10, 10]
    assert seg.curve.weights.tolist() == OMEGA_W and seg.line == 3
    assert seg.length == pytest.approx(52.09328241258937, rel=1e-12)


def test_g5_2_weight_of_the_current_point_and_an_order_above_3():
    [seg] = curves("G0 X0 Y0\nF600\nG5.2 P3 L4\nX1 Y1 P1\nX2 Y0 P1\nX3 Y1 P1\nG5.3\nM2\n")
    assert seg.curve.degree == 3 and seg.curve.weights.tolist() == [3, 1, 1, 1]
    assert seg.curve.knots.tolist() == [0, 0, 0, 0, 1, 1, 1, 1]


def test_g5_1_and_g5_are_exact_bezier_curves_and_g5_without_ij_continues_the_tangent():
    text = "G0 X1 Y1\nF600\nG5.1 X3 Y1 I1 J1\nG5 X6 Y1 I1 J0 P0 Q1\nG5 X9 Y1 P-1 Q0\nM2\n"
    q, c1, c2 = curves(text)
    assert q.curve.degree == 2 and q.curve.control_points[:, :2].tolist() == \
        [[1, 1], [2, 2], [3, 1]]
    assert c1.curve.degree == 3 and c1.curve.control_points[:, :2].tolist() == \
        [[3, 1], [4, 1], [6, 2], [6, 1]]
    # I J taken as -P -Q of the previous G5: (0, -1) from (6, 1)
    assert c2.curve.control_points[:, :2].tolist() == [[6, 1], [6, 0], [8, 1], [9, 1]]
    # the quadratic Bezier at t = 1/2: (P0 + 2 P1 + P2) / 4
    mid = q.curve.points(np.array([0.5]))[0]
    assert np.allclose(mid[:2], [2.0, 1.5], atol=1e-15)


def test_g5_leaves_the_modal_motion_as_it_was():
    program = gcode.parse_text("G0 X0 Y0\nF600\nG5 X1 Y0 I0 J1 P0 Q1\nX2\nM2\n", "t.ngc")
    last = program.segments[-1]
    assert isinstance(last, Line) and last.rapid  # as rs274: the G0 goes on


def test_inch_and_work_offsets_apply_to_control_points():
    settings = gcode.Settings(work_offsets={1: (10.0, 20.0, 0.0)})
    text = "G20\nG0 X0 Y0\nG06.2 P2 K0 X0 Y0 F10\nK0 X1 Y2\nK1\nK1\nG1 X0\nM2\n"
    [seg] = curves(text, settings)
    assert np.allclose(seg.curve.control_points, [[10, 20, 0], [35.4, 70.8, 0]], atol=1e-12)
    assert seg.feed == pytest.approx(10 * 25.4 / 60)
    [g52] = curves("G20\nG0 X0 Y0\nF10\nG5.2 X1 Y0 P1\nX1 Y1 P1\nG5.3\nM2\n", settings)
    assert np.allclose(g52.curve.control_points[1:, :2], [[35.4, 20], [35.4, 45.4]])


def test_g91_fanuc_points_are_increments_from_the_previous_one():
    [seg] = curves("G0 X5 Y5\nG91\nG06.2 P2 K0 X0 Y0 F60\nK0 X1 Y0\nK1 X0 Y1\nK2\nK2\n"
                   "G1 X0\nM2\n")
    assert seg.curve.control_points[:, :2].tolist() == [[5, 5], [6, 5], [6, 6]]


def test_g91_g5_2_points_are_increments_from_where_the_sequence_started():
    # LinuxCNC moves its current point only at G5.3 (checked with its gcode module)
    [seg] = curves("G0 X10 Y10\nF600\nG91\nG5.2\nX0 Y1 P1\nX2 Y2 P1\nX2 Y0 P1\nX0 Y0 P2\n"
                   "G5.3\nM2\n")
    assert seg.curve.control_points[:, :2].tolist() == \
        [[10, 10], [10, 11], [12, 12], [12, 10], [10, 10]]


def test_the_next_move_starts_where_the_curve_ends():
    program = gcode.parse_text(fanuc(OMEGA, OMEGA_W, OMEGA_KNOTS, 3, tail="G1 X20\nM2\n"),
                               "t.ngc")
    line = program.segments[-1]
    assert isinstance(line, Line) and line.start.tolist() == [16, 1, 0]
    assert line.end.tolist() == [20, 1, 0]


@pytest.mark.parametrize("text,code,line,col,words", [
    # first control point away from the current position (absolute mode)
    ("G0 X0 Y0\nG06.2 P2 K0 X0.001 Y0 F60\nK1 X1 Y1\nK1\nK1\nG1 X0\nM2\n", "E709", 2, 13,
     "differs from the current position"),
    # in G91 its increments must then be zero
    ("G0 X0 Y0\nG91\nG06.2 P2 K0 X1 Y0 F60\nK1 X1 Y1\nK1\nK1\nG1 X0\nM2\n", "E709", 3, 13,
     "(1.0000, 0.0000, 0.0000)"),
    # the end of the file inside the sequence
    ("G0 X0 Y0\nG06.2 P2 K0 X0 Y0 F60\nK1 X1 Y1\nK1\n", "E702", 4, 1,
     "the end of the file ends the G6.2 block sequence from line 2 after 1 knot-only block"),
    ("G0 X0 Y0\nG06.2 P2 K0 X0 Y0 F60\nK1 X1 Y1\nM2\n", "E703", 4, 1, "'M2' leaves"),
    # a control point after the knot-only blocks began
    ("G0 X0 Y0\nG06.2 P3 K0 X0 Y0 F60\nK0 X1 Y1\nK0 X2 Y0\nK1\nK1 X3 Y3\nM2\n", "E701", 6,
     4, "control point after a knot-only block"),
    # words of other codes inside the sequence
    ("G0 X0 Y0\nG06.2 P2 K0 X0 Y0 F60\nK1 X1 Y1 F100\nK1\nK1\nM2\n", "E701", 3, 10,
     "word 'F100' inside"),
    ("G0 X0 Y0\nG06.2 P2 K0 X0 Y0 F60\nK1 X1 Y1 M8\nK1\nK1\nM2\n", "E701", 3, 10, "'M8'"),
    ("G0 X0 Y0\nF60\nG5.2\nX1 Y1 P1\nG1 X0\nM2\n", "E703", 5, 1, "before G5.3"),
    ("G0 X0 Y0\nF60\nG5.2\nX1 Y1\nM2\n", "E708", 4, 1, "weight missing"),
    ("G0 X0 Y0\nF60\nG5.2\nX1 Y1 P1\nX2 P1\nM2\n", "E711", 5, 1, "needs both X and Y"),
    ("G0 X0 Y0\nF60\nG5.2\nX1 Y1 P1\nG5.3\nM2\n", "E710", 5, 1, "are too few"),
    ("G0 X0 Y0\nF60\nG5.3\nM2\n", "E712", 3, 1, "without G5.2 first"),
    ("G0 X0 Y0\nG06.2 P2 K0 X0 Y0\nM2\n", "E305", 2, 1, "zero feed rate"),
    ("G0 X0 Y0\nF60\nG5 X1 Y1 I1 J1 P1\nM2\n", "E711", 3, 16, "needs both P and Q"),
    ("G0 X0 Y0\nF60\nG5.1 X1 Y1 I1\nM2\n", "E711", 3, 12, "needs both I and J"),
    ("G0 X0 Y0\nF60\nG5.1 X1 Y1 Z1 I1 J1\nM2\n", "E712", 3, 12, "may not move Z"),
])
def test_nurbs_errors_point_at_the_offending_word(text, code, line, col, words):
    d = error(text)
    assert (d.code, d.line, d.col) == (code, line, col), d
    assert words in d.message, d.message


def test_a_weight_error_points_at_the_r_word_of_its_block():
    weights = list(OMEGA_W)
    weights[7] = -1
    d = error(fanuc(OMEGA, weights, OMEGA_KNOTS, 3))
    assert (d.code, d.line, d.col) == ("E708", 9, d.source.index("R") + 1)
    assert "weight 7 is -1" in d.message and "curve from line 2" in d.message


def test_a_knot_error_points_at_the_k_word_that_breaks_the_rule():
    knots = list(OMEGA_KNOTS)
    knots[14] = 1.5  # the last knot-only block: the end is no longer clamped
    d = error(fanuc(OMEGA, OMEGA_W, knots, 3))
    # knot 12 (the first knot-only block, line 14) differs from the last
    assert (d.code, d.line, d.col) == ("E706", 14, 1) and d.source == "K1"
    assert "knot 12 (1) differs from the last knot (1.5)" in d.message


def test_streaming_reads_the_same_curves():
    text = fanuc(OMEGA, OMEGA_W, OMEGA_KNOTS, 3)
    whole = curves(text)
    path = Path(gcode.__file__).parent.parent / "samples" / "butterfly_g06_2.nc"
    streamed = [s for s in gcode.open_program(path).segments() if isinstance(s, Nurbs)]
    assert len(whole) == len(streamed) == 1
    assert np.array_equal(streamed[0].curve.knots, gcode.parse_file(path).segments[1].curve.knots)


@needs_reference
@pytest.mark.parametrize("sample,curve,scale", [
    ("butterfly_g06_2.nc", "butterfly", 1.0), ("omega_g5_2.ngc", "cnclite_omega", 10.0)])
def test_samples_hold_the_reference_curves_exactly(sample, curve, scale):
    data = json.loads((REFERENCE / "curves" / f"{curve}.json").read_text())
    [seg] = [s for s in gcode.parse_file(SAMPLES / sample).segments if isinstance(s, Nurbs)]
    c = seg.curve
    assert c.degree == data["degree"]
    assert np.array_equal(c.control_points[:, :2], np.array(data["control_points"]))
    assert np.array_equal(c.weights, data["weights"])
    # G5.2 builds 0..10 where the data has 0..1 in steps of 0.1: the same curve
    assert np.allclose(c.knots, np.array(data["knots"]) * scale, rtol=0, atol=1e-12)
    assert seg.length == pytest.approx(data["computed"]["arc_length"], rel=1e-11)


def test_g5_2_sample_is_the_curve_linuxcnc_makes_of_it():
    from test_gcode_corpus import CURVE_POINT_TOL, linuxcnc_curve_deviation

    path = SAMPLES / "omega_g5_2.ngc"
    curves = [s for s in gcode.parse_file(path).segments if isinstance(s, Nurbs)]
    worst = linuxcnc_curve_deviation(path, curves)
    if worst is None:
        pytest.skip("LinuxCNC's gcode module is not installed")
    assert len(curves) == 1 and worst <= CURVE_POINT_TOL


@pytest.mark.skipif(shutil.which("rs274") is None, reason="rs274 (LinuxCNC) not installed")
def test_rs274_reads_the_g5_2_sample_as_one_curve_of_the_same_points():
    out = subprocess.run(["rs274", "-g", str(SAMPLES / "omega_g5_2.ngc")], capture_output=True,
                         text=True, timeout=60).stdout
    assert re.findall(r"NURBS_FEED\((\d+),", out) == ["12"]
    [seg] = [s for s in gcode.parse_file(SAMPLES / "omega_g5_2.ngc").segments
             if isinstance(s, Nurbs)]
    assert len(seg.curve.control_points) == 12
