"""The real-program corpus against LinuxCNC's interpreter (rs274 2.9.0~pre1).

Programs whose features are all inside the supported subset must run and produce the
same moves as rs274's canonical calls (``_rs274_reference/<path>.canon.gz``), in order:
STRAIGHT_TRAVERSE, STRAIGHT_FEED, ARC_FEED (end, centre, direction and turns), DWELL
and PROGRAM_STOP, and the feed rate in force. rs274 prints ``%.4f`` in program units,
so positions agree to half a unit in the fourth decimal (5e-5 mm, or 1.27e-3 mm in an
inch program) -- that is the resolution of the reference, not a tolerance of the
interpreter. Programs outside the subset must fail cleanly, naming the construct.
The LinuxCNC expected-failure programs in scope must fail with the same meaning.

The corpus lives beside the repository (``/work/shared/corpus``, or ``$JOUNCE_CORPUS``);
these tests are skipped where it is absent. No corpus file is copied into the repository.
"""

from __future__ import annotations

import csv
import gzip
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest

import gcode
from gcode.segments import Arc, Dwell, Line

CORPUS = Path(os.environ.get("JOUNCE_CORPUS", "/work/shared/corpus"))
REFERENCE = CORPUS / "_rs274_reference"
BAD = "LinuxCNC_linuxcnc/tests/interp/bad/"

needs_corpus = pytest.mark.skipif(not (CORPUS / "MANIFEST.tsv").exists(),
                                  reason=f"corpus not found at {CORPUS}")

# Programs whose every feature is supported: they run and agree with rs274.
IN_SCOPE = [
    "LinuxCNC_linuxcnc/nc_files/tort.ngc",
    "LinuxCNC_linuxcnc/tests/trajectory-planner/circular-arcs/nc_files/performance/"
    "circle_small_segments_ncd.ngc",
    "LinuxCNC_linuxcnc/tests/trajectory-planner/circular-arcs/nc_files/performance/"
    "random_lines_0.001in.ngc",
    "LinuxCNC_linuxcnc/tests/trajectory-planner/circular-arcs/nc_files/quick-tests/"
    "tangent_helix.ngc",
    "LinuxCNC_linuxcnc/tests/trajectory-planner/circular-arcs/nc_files/quick-tests/"
    "zero_length_move.ngc",
    "LinuxCNC_linuxcnc/tests/interp/g6164/test.ngc",
    "LinuxCNC_linuxcnc/tests/interp/fractional-linenumbers/test.ngc",
    "dillonhuff_gpr/gcode_samples/linuxcnc_sample.ngc",
    "CauldronDevelopmentLLC_CAMotics/examples/tiger/tiger.nc",
    "CauldronDevelopmentLLC_CAMotics/examples/vcarve/vcarve.ngc",
    "cncjs_cncjs/examples/gcode/arc-yz-plane.gcode",
    "vlachoudis_bCNC/tests/static/sample.gcode",
    "fragmuffin_pygcode/tests/test-files/linuxcnc/Mach3 write.tap",
]

# Programs that use something outside the subset: (file, code, text the first error
# must contain). rs274's own verdict is in MANIFEST.tsv; see the notes for each.
OUT_OF_SCOPE = [
    # (file, code, text in the message, line, col) of the first error.
    ("LinuxCNC_linuxcnc/nc_files/3D_Chips.ngc", "E204", "parameter '#'", 8, 1),
    ("LinuxCNC_linuxcnc/nc_files/cone.ngc", "E201", "'G28' (reference return)", 2, 13),
    ("LinuxCNC_linuxcnc/nc_files/daisy.ngc", "E203", "o-word 'O100'", 3, 1),
    ("LinuxCNC_linuxcnc/nc_files/polar.ngc", "E201", "'G81' (canned cycle)", 9, 1),
    ("LinuxCNC_linuxcnc/nc_files/systems.ngc", "E201", "'G54' (work coordinate system)", 1, 1),
    ("LinuxCNC_linuxcnc/nc_files/nurbs/G5/nurbs-xy.ngc", "E201", "'G5.2' (NURBS)", 11, 1),
    ("LinuxCNC_linuxcnc/nc_files/nurbs/G5/butterfly-zx.ngc", "E201", "'G5.2' (NURBS)", 12, 1),
    ("LinuxCNC_linuxcnc/nc_files/nurbs/G6/Curva_Stella #1=1.ngc", "E201", "'G54'", 1, 9),
    ("LinuxCNC_linuxcnc/configs/sim/axis/vismach/5axis/table-rotary-tilting/demos/"
     "boat-xyzac.ngc", "E201", "'M428'", 2, 1),
    ("LinuxCNC_linuxcnc/configs/sim/axis/vismach/5axis/table-rotary-tilting/demos/"
     "impeller-7bl-xyzac.ngc", "E201", "'M428'", 4, 1),
    ("LinuxCNC_linuxcnc/tests/trajectory-planner/circular-arcs/nc_files/performance/"
     "trochoidal.ngc", "E201", "'G54'", 8, 1),
    ("LinuxCNC_linuxcnc/tests/trajectory-planner/circular-arcs/nc_files/performance/"
     "Cereal.ngc", "E201", "'G53' (machine coordinates)", 17, 4),
    ("LinuxCNC_linuxcnc/tests/trajectory-planner/circular-arcs/nc_files/diagnostic/"
     "abc_tangent.ngc", "E202", "'A0' (rotary axis", 4, 10),
    ("LinuxCNC_linuxcnc/tests/trajectory-planner/circular-arcs/nc_files/wz-tests/130207L.ngc",
     "E201", "'G92.1'", 1, 1),
    # G64 R is a planner dial of a newer fork; rs274 2.9 rejects it the same way.
    ("LinuxCNC_linuxcnc/tests/interp/g64-r-planner/test.ngc", "E304",
     "R word with no g code that uses it", 2, 8),
    ("LinuxCNC_linuxcnc/tests/interp/inverse-time-with-comp/inverse.ngc", "E203",
     "o-word 'o100'", 2, 1),
    ("LinuxCNC_linuxcnc/tests/interp/unit-conversion/test.ngc", "E201", "'G54'", 7, 1),
    ("LinuxCNC_linuxcnc/tests/interp/m98m99/01-basics/test.ngc", "E201",
     "'M98' (subprogram call)", 6, 1),
    ("LinuxCNC_linuxcnc/tests/interp/cam-nisley/cam.ngc", "E204", "parameter '#'", 6, 1),
    ("LinuxCNC_linuxcnc/tests/interp/rotation/g53/g53.ngc", "E201", "'G10'", 2, 1),
    # The good arc is computed by an expression; see the test that evaluates it.
    ("LinuxCNC_linuxcnc/tests/interp/good/good-arc.small.metric.center-format.ngc", "E205",
     "expression '['", 4, 15),
    ("LinuxCNC_linuxcnc/tests/interp/m98m99/03-error-M98-no-P-word/test.ngc", "E201",
     "'M98'", 4, 1),
    ("Michael-F-Bryan_gcode-rs/tests/data/program_1.gcode", "E203", "o-word 'O1000'", 3, 1),
    ("Michael-F-Bryan_gcode-rs/tests/data/_program_3.gcode", "E201", "'G71' (lathe", 3, 1),
    ("Michael-F-Bryan_gcode-rs/tests/data/_mach3.gcode", "E201", "'G53'", 4, 1),
    ("Michael-F-Bryan_gcode-rs/tests/data/_gcodeLexer_samples.ngc", "E103",
     "unclosed comment", 8, 2),
    ("fragmuffin_pygcode/tests/test-files/linuxcnc/unsupported/Colt.tap", "E201", "'G71'", 3, 5),
    ("dillonhuff_gpr/gcode_samples/camaster_sample.tap", "E205", "expression '['", 1, 2),
    ("dillonhuff_gpr/gcode_samples/mazak_sample.EIA", "E201", "'G53.5'", 2, 1),
    ("cncjs_cncjs/examples/gcode/helical-thread-milling.gcode", "E201",
     "'G42' (cutter radius compensation)", 5, 1),
    # In scope, but wrong: after a full circle, "N55 X.75" continues G2 with no centre.
    # rs274 fails here with the same text.
    ("cncjs_cncjs/examples/gcode/full-circle-without-xyz.gcode", "E401",
     "R i j k words all missing for arc", 11, 5),
    ("cncjs_cncjs/examples/gcode/part.gcode", "E201", "'G92'", 2, 1),
    ("SafetyDav3_cnc-sprayer/tests/fusion-inch.nc", "E201", "'G28'", 9, 1),
    ("SafetyDav3_cnc-sprayer/advanced-tests/7997A.NC", "E203", "o-word 'O7997A'", 2, 1),
    ("LinuxCNC_linuxcnc/configs/sim/axis/remap/extend-builtins/nc_files/examples.ngc",
     "E201", "'M61' (set tool number)", 8, 1),
    (BAD + "g64-m19-r-ambiguous.ngc", "E201", "'M19'", 2, 5),
    (BAD + "nested.ngc", "E203", "o-word 'O1'", 3, 1),
    (BAD + "ccomp-gouging.ngc", "E201", "'G41.1' (cutter radius compensation)", 3, 1),
]


# -- rs274 canon --------------------------------------------------------------------------
_CALL = re.compile(r"^\s*\d+\s+N\S*\s+([A-Z0-9_]+)\((.*)\)\s*$")
_PLANES = {"CANON_PLANE_XY": 17, "CANON_PLANE_XZ": 18, "CANON_PLANE_YZ": 19}
_AXES = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}


def read_canon(path: Path) -> list[tuple]:
    """The motion events of an rs274 canon file, converted to mm, mm/s and machine axes.

    Events: ("rapid", end), ("feed", end, feed), ("arc", plane, end, centre1, centre2,
    rotation, feed), ("dwell", seconds), ("mode", exact_stop, blend_tol); ``end`` shape
    (3,) mm; ``centre1, centre2`` the in-plane centre (mm); ``feed`` mm/s. rs274 prints
    program coordinates; the offsets it announces (SET_G5X_OFFSET, SET_G92_OFFSET,
    USE_TOOL_LENGTH_OFFSET) are added to give machine coordinates, as the front end's
    segments are. Each event also carries the unit of its printed numbers (mm per unit).
    """
    unit = 1.0
    plane = 17
    feed = 0.0
    g5x = np.zeros(3)
    g92 = np.zeros(3)
    tool = np.zeros(3)
    events = []

    def xyz(args):
        return np.array([float(a) for a in args[:3]])

    with gzip.open(path, "rt") as handle:
        for text in handle:
            m = _CALL.match(text)
            if not m:
                continue
            name, args = m[1], [a.strip() for a in m[2].split(",")] if m[2] else []
            offset = (g5x + g92 + tool) * unit
            if name == "USE_LENGTH_UNITS":
                new = 25.4 if args[0] == "CANON_UNITS_INCHES" else 1.0
                # The offsets are printed in the units in force: keep them in mm.
                g5x, g92, tool = g5x * unit / new, g92 * unit / new, tool * unit / new
                unit = new
            elif name == "SET_G5X_OFFSET":
                g5x = xyz(args[1:])
            elif name == "SET_G92_OFFSET":
                g92 = xyz(args)
            elif name == "USE_TOOL_LENGTH_OFFSET":
                tool = np.array([float(v) for v in args[0].split()])
            elif name == "SELECT_PLANE":
                plane = _PLANES[args[0]]
            elif name == "SET_FEED_RATE":
                feed = float(args[0]) * unit / 60.0
            elif name == "STRAIGHT_TRAVERSE":
                events.append(("rapid", xyz(args) * unit + offset, unit))
            elif name == "STRAIGHT_FEED":
                events.append(("feed", xyz(args) * unit + offset, feed, unit))
            elif name == "ARC_FEED":
                p, q, n = _AXES[plane]
                e1, e2, c1, c2 = (float(a) * unit for a in args[:4])
                rotation, normal = int(args[4]), float(args[5]) * unit
                end = np.zeros(3)
                end[p], end[q], end[n] = e1 + offset[p], e2 + offset[q], normal + offset[n]
                events.append(("arc", plane, end, c1 + offset[p], c2 + offset[q], rotation,
                               feed, unit))
            elif name == "DWELL":
                events.append(("dwell", float(args[0])))
            elif name in ("PROGRAM_STOP", "OPTIONAL_PROGRAM_STOP"):
                events.append(("dwell", 0.0))
            elif name == "SET_MOTION_CONTROL_MODE":
                if args[0] == "CANON_CONTINUOUS":
                    tol = float(args[1]) * unit if len(args) > 1 else 0.0
                    events.append(("mode", False, tol or None, unit))
                else:
                    events.append(("mode", True, None, unit))
    return events


def _turns(sweep: float) -> int:
    return int(math.copysign(math.ceil(abs(sweep) / (2 * math.pi) - 1e-9), sweep))


def compare_with_canon(program: gcode.Program, events: list[tuple]) -> list[str]:
    """Differences between our segments and rs274's canon events (empty if none)."""
    problems: list[str] = []
    segs = program.segments
    moves = sum(1 for e in events if e[0] != "mode")
    if len(segs) != moves:
        problems.append(f"{len(segs)} segments but {moves} canon moves")

    def res(unit):  # half the last printed digit, in mm, plus rounding of the product
        return 0.5e-4 * unit * (1 + 1e-6) + 1e-9

    mode = (False, None, 1.0)  # rs274 starts in G64 without tolerance
    k = 0
    for ev in events:
        kind = ev[0]
        if kind == "mode":
            mode = ev[1:]
            continue
        if k >= len(segs) or len(problems) > 10:
            break
        seg = segs[k]
        where = f"segment {k} (line {seg.line})"
        k += 1
        if kind == "dwell":
            if not isinstance(seg, Dwell) or abs(seg.seconds - ev[1]) > 0.5e-4:
                problems.append(f"{where}: expected dwell {ev[1]}, got {seg}")
            continue
        if kind in ("rapid", "feed"):
            end, unit = ev[1], ev[-1]
            ok = isinstance(seg, Line) and seg.rapid == (kind == "rapid")
            if not ok or np.max(np.abs(seg.end - end)) > res(unit):
                problems.append(f"{where}: expected {kind} to {end}, got {seg}")
                continue
            if kind == "feed" and not math.isclose(seg.feed, ev[2], rel_tol=1e-4, abs_tol=1e-6):
                problems.append(f"{where}: feed {seg.feed} mm/s, rs274 {ev[2]} mm/s")
        else:
            _, plane, end, c1, c2, rotation, feed, unit = ev
            if not isinstance(seg, Arc) or seg.plane != plane:
                problems.append(f"{where}: expected arc in G{plane}, got {seg}")
                continue
            p, q, _ = _AXES[plane]
            if (np.max(np.abs(seg.end - end)) > res(unit)
                    or abs(seg.center[p] - c1) > res(unit) or abs(seg.center[q] - c2) > res(unit)):
                problems.append(f"{where}: expected arc to {end} about ({c1}, {c2}), got {seg}")
            if _turns(seg.sweep) != rotation:
                problems.append(f"{where}: rotation {_turns(seg.sweep)}, rs274 {rotation}")
            if not math.isclose(seg.feed, feed, rel_tol=1e-4, abs_tol=1e-6):
                problems.append(f"{where}: feed {seg.feed} mm/s, rs274 {feed} mm/s")
        exact, tol, unit = mode
        if seg.exact_stop != exact or (tol is None) != (seg.blend_tol is None) or (
                tol is not None and abs(seg.blend_tol - tol) > res(unit)):
            problems.append(f"{where}: path mode {(seg.exact_stop, seg.blend_tol)}, "
                            f"rs274 {(exact, tol)}")
    return problems


def _manifest() -> dict[str, dict]:
    with open(CORPUS / "MANIFEST.tsv", newline="") as handle:
        return {row["file"]: row for row in csv.DictReader(handle, delimiter="\t")}


# -- tests --------------------------------------------------------------------------------
@needs_corpus
def test_every_corpus_program_is_listed_as_in_scope_or_out_of_scope():
    programs = {f for f, row in _manifest().items() if row["kind"] in ("program", "expected-FAIL")}
    bad_in_scope = {BAD + n for n in ("bad-arc.small.metric.center-format.ngc",
                                      "bad-arc.medium.metric.center-format.ngc",
                                      "bad-arc.big.imperial.center-format.ngc",
                                      "no-feed-rate.ngc", "no-ijr.ngc", "g64-r-on-g61.ngc")}
    listed = set(IN_SCOPE) | {case[0] for case in OUT_OF_SCOPE} | bad_in_scope
    assert programs == listed


@needs_corpus
@pytest.mark.parametrize("name", IN_SCOPE)
def test_in_scope_corpus_program_agrees_with_rs274_canon(name):
    program = gcode.parse_file(CORPUS / name)
    events = read_canon(REFERENCE / (name + ".canon.gz"))
    assert compare_with_canon(program, events) == []
    assert program.lines == len((CORPUS / name).read_bytes().decode("latin-1").splitlines())


@needs_corpus
@pytest.mark.parametrize("name,code,text,line,col", OUT_OF_SCOPE)
def test_out_of_scope_corpus_program_fails_cleanly_naming_the_construct(name, code, text,
                                                                         line, col):
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_file(CORPUS / name)
    first = caught.value.diagnostics[0]
    assert (first.code, first.line, first.col) == (code, line, col)
    assert text in first.message and first.severity == "error"
    source_lines = (CORPUS / name).read_bytes().decode("latin-1").split("\n")
    assert first.source == source_lines[first.line - 1].rstrip("\r")


def _with_expressions_evaluated(path: Path) -> str:
    """The program with each ``[...]`` expression replaced by its value.

    The bad-arc programs compute their I word as ``[a + [b * sqrt[2]]]``; expressions
    are outside the subset, so the test evaluates them (they use only + - * and sqrt)
    and hands the front end the literal number, formatted with 17 significant digits.
    """
    def value(match: re.Match) -> str:
        expr = match[0].replace("[", "(").replace("]", ")")
        assert re.fullmatch(r"[\d\s.+\-*()sqrt]+", expr), expr
        return repr(eval(expr, {"__builtins__": {}}, {"sqrt": math.sqrt}))

    text = path.read_text()
    return re.sub(r"\[.*\]", value, text)


@needs_corpus
@pytest.mark.parametrize("name,start,center,end,r1,r2,abs_err,rel_err", [
    ("bad-arc.small.metric.center-format.ngc", "X0.0000,Y0.0000", "X24.9857,Y0.0000",
     "X50.0000,Y0.0000", "24.9857", "25.0143", "0.02857", "0.1142"),
    ("bad-arc.medium.metric.center-format.ngc", "X0.0000,Y0.0000", "X998.5000,Y0.0000",
     "X2000.0000,Y0.0000", "998.5000", "1001.5000", "3", "0.2996"),
    ("bad-arc.big.imperial.center-format.ngc", "X0.0000,Y0.0000", "X300.1428,Y0.0000",
     "X600.0000,Y0.0000", "300.1428", "299.8572", "0.2857", "0.0952"),
])
def test_linuxcnc_bad_arc_programs_fail_with_both_radii_as_linuxcnc_reports_them(
        name, start, center, end, r1, r2, abs_err, rel_err):
    path = CORPUS / BAD / name
    expected = path.read_text().splitlines()[0].lstrip(";")
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_text(_with_expressions_evaluated(path), str(path))
    [diag] = caught.value.diagnostics
    assert diag.code == "E407" and diag.line == 6 and diag.col == 1
    assert diag.message == expected[0].lower() + expected[1:]
    assert (f"start=({start}) center=({center}) end=({end}) r1={r1} r2={r2} "
            f"abs_err={abs_err} rel_err={rel_err}%") in diag.message


@needs_corpus
def test_linuxcnc_good_arc_just_inside_the_tolerance_runs_and_keeps_its_end_point():
    path = CORPUS / "LinuxCNC_linuxcnc/tests/interp/good/good-arc.small.metric.center-format.ngc"
    program = gcode.parse_text(_with_expressions_evaluated(path), str(path))
    events = read_canon(REFERENCE / "LinuxCNC_linuxcnc/tests/interp/good/"
                        "good-arc.small.metric.center-format.ngc.canon.gz")
    assert compare_with_canon(program, events) == []
    arc = program.segments[-1]
    assert isinstance(arc, Arc) and list(arc.end) == [50.0, 0.0, 0.0]
    # Centre 25 - 0.0099 sqrt 2: r1 = 24.98600, r2 = 25.01400; a slight spiral.
    assert arc.start_radius == pytest.approx(25 - 0.0099 * math.sqrt(2), abs=1e-12)
    assert arc.end_radius == pytest.approx(25 + 0.0099 * math.sqrt(2), abs=1e-12)


@needs_corpus
@pytest.mark.parametrize("name,code,line,col", [
    ("no-feed-rate.ngc", "E305", 2, 1),
    ("no-ijr.ngc", "E401", 2, 1),
    ("g64-r-on-g61.ngc", "E304", 2, 5),
])
def test_linuxcnc_bad_programs_in_scope_fail_with_linuxcncs_error_text(name, code, line, col):
    path = CORPUS / BAD / name
    expected = path.read_text().splitlines()[0].lstrip(";")
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_file(path)
    [diag] = caught.value.diagnostics
    assert (diag.code, diag.line, diag.col) == (code, line, col)
    assert expected.lower() in diag.message.lower()


@needs_corpus
def test_manifest_errors_for_in_scope_bad_programs_match_the_stored_rs274_stderr():
    """The expected texts used above are what rs274 itself printed."""
    for name in ("no-feed-rate.ngc", "no-ijr.ngc", "g64-r-on-g61.ngc",
                 "bad-arc.small.metric.center-format.ngc"):
        stderr = (REFERENCE / BAD / (name + ".stderr.txt")).read_text().splitlines()
        expected = (CORPUS / BAD / name).read_text().splitlines()[0].lstrip(";")
        assert stderr[-2].strip() == expected
