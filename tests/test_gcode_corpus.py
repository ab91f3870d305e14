"""The real-program corpus against LinuxCNC's interpreter (rs274 2.9.0~pre1).

Programs whose features are all supported must run and produce the same moves as rs274's
canonical calls (``_rs274_reference/<path>.canon.gz``), in order: STRAIGHT_TRAVERSE,
STRAIGHT_FEED, ARC_FEED (end, centre, direction and turns), DWELL and PROGRAM_STOP, the
feed rate and the path mode in force, in machine coordinates (the work, G92 and tool
offsets rs274 announces are added to its program coordinates). rs274 prints ``%.4f`` in
program units, so positions agree to half a unit in the fourth decimal (5e-5 mm, or
1.27e-3 mm in an inch program) -- that is the resolution of the reference, not a
tolerance of the interpreter. Where LinuxCNC's own ``gcode`` module is installed, the
same programs are also compared with it at double precision, to 1e-6 mm.

Programs outside the supported subset must fail cleanly, naming the construct at its
line and column. LinuxCNC's expected-failure programs must fail with the same meaning as
LinuxCNC's expected text.

The corpus lives beside the repository (``/work/shared/corpus``, or ``$JOUNCE_CORPUS``);
these tests are skipped where it is absent. No corpus file is copied into the repository.
"""

from __future__ import annotations

import csv
import gzip
import json
import math
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import gcode
from gcode.nurbs import Nurbs
from gcode.segments import Arc, Dwell, Line

CORPUS = Path(os.environ.get("JOUNCE_CORPUS", "/work/shared/corpus"))
REFERENCE = CORPUS / "_rs274_reference"
BAD = "LinuxCNC_linuxcnc/tests/interp/bad/"
TP = "LinuxCNC_linuxcnc/tests/trajectory-planner/circular-arcs/nc_files/"
LINUXCNC_MOVES = Path(__file__).resolve().parent / "gcode_cases" / "reference" / \
    "linuxcnc_moves.py"
SYSTEM_PYTHON = "/usr/bin/python3"

needs_corpus = pytest.mark.skipif(not (CORPUS / "MANIFEST.tsv").exists(),
                                  reason=f"corpus not found at {CORPUS}")

# Programs rs274 accepts whose every feature is supported: they run and agree with it.
IN_SCOPE = [
    "LinuxCNC_linuxcnc/nc_files/3D_Chips.ngc",
    "LinuxCNC_linuxcnc/nc_files/polar.ngc",
    "LinuxCNC_linuxcnc/nc_files/tort.ngc",
    TP + "performance/circle_small_segments_ncd.ngc",
    TP + "performance/random_lines_0.001in.ngc",
    TP + "performance/trochoidal.ngc",
    TP + "performance/Cereal.ngc",
    TP + "quick-tests/tangent_helix.ngc",
    TP + "quick-tests/zero_length_move.ngc",
    "LinuxCNC_linuxcnc/tests/interp/g6164/test.ngc",
    "LinuxCNC_linuxcnc/tests/interp/fractional-linenumbers/test.ngc",
    "LinuxCNC_linuxcnc/tests/interp/m98m99/01-basics/test.ngc",
    "LinuxCNC_linuxcnc/tests/interp/good/good-arc.small.metric.center-format.ngc",
    "LinuxCNC_linuxcnc/configs/sim/axis/remap/extend-builtins/nc_files/examples.ngc",
    "dillonhuff_gpr/gcode_samples/linuxcnc_sample.ngc",
    "CauldronDevelopmentLLC_CAMotics/examples/tiger/tiger.nc",
    "CauldronDevelopmentLLC_CAMotics/examples/vcarve/vcarve.ngc",
    "SafetyDav3_cnc-sprayer/tests/fusion-inch.nc",
    "fragmuffin_pygcode/tests/test-files/linuxcnc/Mach3 write.tap",
    # rotary axes A, B, C (G93 inverse time with A in daisy.ngc)
    "LinuxCNC_linuxcnc/nc_files/daisy.ngc",
    TP + "diagnostic/abc_tangent.ngc",
    "LinuxCNC_linuxcnc/tests/interp/unit-conversion/test.ngc",
    # G10 L2 R: a coordinate system rotated about Z, and G53 moves that ignore it
    "LinuxCNC_linuxcnc/tests/interp/rotation/g53/g53.ngc",
]
ROTARY = set(IN_SCOPE[-4:])

# Programs with splines and NURBS that rs274 accepts: every other move agrees with its canon
# as above; each G5 / G5.1 / G5.2 curve is a NURBS_FEED there with the same number of
# control points (rs274 prints no more of it), and the points LinuxCNC's own ``gcode``
# module puts on it lie on jounce's curve (``test_nurbs_corpus_curves_pass_through_...``).
NURBS_IN_SCOPE = [
    "LinuxCNC_linuxcnc/nc_files/systems.ngc",
    "LinuxCNC_linuxcnc/nc_files/nurbs/G5/nurbs-xy.ngc",
]
# NURBS programs for newer LinuxCNC than the reference rs274 (G5.2 in G18, the G6.2
# dialect): rs274 2.9.0~pre1 rejects them; jounce runs them, each curve through its
# control points (first and last) with the knots and weights as written.
NURBS_NEWER = [
    ("LinuxCNC_linuxcnc/nc_files/nurbs/G5/butterfly-zx.ngc", 6),
    ("LinuxCNC_linuxcnc/nc_files/nurbs/G6/Curva_Stella #1=1.ngc", 1),
]

# rs274 rejects these only because they end without M2/M30 or '%'; jounce runs them
# (warning W103) and their moves agree with what rs274 made before it stopped.
NO_PROGRAM_END = [
    "cncjs_cncjs/examples/gcode/arc-yz-plane.gcode",
    "vlachoudis_bCNC/tests/static/sample.gcode",
]

# Programs that use something unsupported, or that rs274 also rejects: (file, code,
# text the first error must contain, line, col). rs274's verdict is in MANIFEST.tsv.
OUT_OF_SCOPE = [
    # rs274 accepts these; they need cutter compensation.
    ("LinuxCNC_linuxcnc/tests/interp/inverse-time-with-comp/inverse.ngc", "E201",
     "cutter radius compensation (G42.1) is not supported", 4, 1),
    ("LinuxCNC_linuxcnc/tests/interp/cam-nisley/cam.ngc", "E201",
     "cutter radius compensation (G42) is not supported", 74, 1),
    # rs274 rejects these too (its reason in the comment where it differs).
    ("LinuxCNC_linuxcnc/nc_files/cone.ngc", "E202", "'W100' (axis words", 34, 8),  # W axis
    ("LinuxCNC_linuxcnc/configs/sim/axis/vismach/5axis/table-rotary-tilting/demos/"
     "boat-xyzac.ngc", "E201", "'M428' (M code greater than 199", 2, 1),
    ("LinuxCNC_linuxcnc/configs/sim/axis/vismach/5axis/table-rotary-tilting/demos/"
     "impeller-7bl-xyzac.ngc", "E201", "'M428' (M code greater than 199", 4, 1),
    (TP + "wz-tests/130207L.ngc", "E201", "'M111' (user-defined M code)", 2, 1),
    # G64 R is a planner dial of a newer fork; rs274 2.9 rejects it the same way.
    ("LinuxCNC_linuxcnc/tests/interp/g64-r-planner/test.ngc", "E304",
     "R word with no g code that uses it", 2, 8),
    ("Michael-F-Bryan_gcode-rs/tests/data/program_1.gcode", "E305",
     "cannot do g1 with zero feed rate", 9, 1),
    ("Michael-F-Bryan_gcode-rs/tests/data/_program_3.gcode", "E201", "'G71' (lathe", 3, 1),
    ("Michael-F-Bryan_gcode-rs/tests/data/_mach3.gcode", "E317",
     "must use g0 or g1 with g53", 4, 1),
    ("Michael-F-Bryan_gcode-rs/tests/data/_gcodeLexer_samples.ngc", "E103",
     "unclosed comment", 8, 2),
    ("fragmuffin_pygcode/tests/test-files/linuxcnc/unsupported/Colt.tap", "E201", "'G71'", 3,
     5),
    ("dillonhuff_gpr/gcode_samples/camaster_sample.tap", "E101", "stray character '['", 1, 2),
    ("dillonhuff_gpr/gcode_samples/mazak_sample.EIA", "E201", "'G53.5'", 2, 1),
    ("cncjs_cncjs/examples/gcode/helical-thread-milling.gcode", "E201",
     "cutter radius compensation (G42) is not supported", 5, 1),
    # After a full circle, "N55 X.75" continues G2 with no centre; rs274 says the same.
    ("cncjs_cncjs/examples/gcode/full-circle-without-xyz.gcode", "E401",
     "R i j k words all missing for arc", 11, 5),
    # "G92 E0" (a 3D printer's extruder reset): rs274 "All axes missing with g52 or g92".
    ("cncjs_cncjs/examples/gcode/part.gcode", "E202", "'E0' (extruder", 2, 5),
    ("SafetyDav3_cnc-sprayer/advanced-tests/7997A.NC", "E111",
     "unknown control command 'a' in o-word 'O7997'", 2, 6),
]

# LinuxCNC's programs meant to fail: (file, code, line, col). The first error must carry
# the meaning of LinuxCNC's expected text (the file's first line, as rs274 prints it).
EXPECTED_FAIL = [
    (BAD + "bad-arc.small.metric.center-format.ngc", "E407", 6, 1),
    (BAD + "bad-arc.medium.metric.center-format.ngc", "E407", 6, 1),
    (BAD + "bad-arc.big.imperial.center-format.ngc", "E407", 6, 1),
    (BAD + "no-feed-rate.ngc", "E305", 2, 1),
    (BAD + "no-ijr.ngc", "E401", 2, 1),
    (BAD + "g64-r-on-g61.ngc", "E304", 2, 5),
    (BAD + "nested.ngc", "E501", 6, 3),
    ("LinuxCNC_linuxcnc/tests/interp/m98m99/03-error-M98-no-P-word/test.ngc", "E508", 4, 1),
]
# These fail too, but on a construct jounce does not support before reaching LinuxCNC's
# reason: M19 (then the missing program end), G41.1 (then the gouge).
EXPECTED_FAIL_UNSUPPORTED = [
    (BAD + "g64-m19-r-ambiguous.ngc", "E201", "'M19' (spindle orientation)", 2, 5),
    (BAD + "ccomp-gouging.ngc", "E201", "cutter radius compensation (G41.1)", 3, 1),
]


# -- rs274 canon --------------------------------------------------------------------------
_CALL = re.compile(r"^\s*\d+\s+N\S*\s+([A-Z0-9_]+)\((.*)\)\s*$")
_PLANES = {"CANON_PLANE_XY": 17, "CANON_PLANE_XZ": 18, "CANON_PLANE_YZ": 19}
_AXES = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}


def rs274_events(program: Path, timeout: float = 60) -> list[tuple]:
    """``read_canon`` of what ``rs274 -g program`` prints (run in the program's folder,
    where it finds subroutine files), through ``program`` + ``.canon`` beside it."""
    canon = program.with_name(program.name + ".canon")
    with open(canon, "w") as out:
        subprocess.run(["rs274", "-g", str(program)], stdout=out, stderr=subprocess.DEVNULL,
                       check=True, cwd=program.parent, timeout=timeout)
    return read_canon(canon)


def read_canon(path: Path) -> list[tuple]:
    """The motion events of an rs274 canon file, converted to mm, mm/s and machine axes.

    Events: ("rapid", end, abc), ("feed", end, abc, feed), ("arc", plane, end, centre1,
    centre2, rotation, feed, abc), ("dwell", seconds), ("mode", exact_stop, blend_tol);
    ``end`` shape (3,) mm; ``abc`` shape (3,) degrees (rs274 prints A, B, C after X, Y, Z,
    never scaled by G20); ``centre1, centre2`` the in-plane centre (mm); ``feed`` mm/s, or
    deg/s for a move of the rotary axes alone (rs274's rate is then degrees per minute).
    rs274 prints program coordinates; the offsets it announces (SET_G5X_OFFSET,
    SET_G92_OFFSET, USE_TOOL_LENGTH_OFFSET) and the rotation (SET_XY_ROTATION, degrees
    about Z) give machine coordinates, as the front end's segments are, the way LinuxCNC's
    canon does: machine = R (program + G92) + origin + tool. Each event also carries the
    unit of its printed numbers (mm per unit).
    """
    unit = 1.0
    plane = 17
    rate, rate_unit = 0.0, 1.0  # the printed feed rate and the unit it was set in
    g5x = np.zeros(6)
    g92 = np.zeros(6)
    tool = np.zeros(3)
    here = np.zeros(6)  # machine x, y, z, a, b, c
    turn = np.eye(2)  # SET_XY_ROTATION
    events = []

    def to_machine(program6):  # printed x y z a b c -> machine mm and degrees
        frame = (program6 + g92) * scale6()
        out = frame + g5x * scale6()
        out[:2] = turn @ frame[:2] + g5x[:2] * unit
        out[:3] += tool * unit
        return out

    def xyz(args):
        return np.array([float(a) for a in args[:3]])

    def axes6(args):
        values = [float(a) for a in args[:6]]
        return np.array(values + [0.0] * (6 - len(values)))

    def scale6():  # printed to mm and degrees
        return np.array([unit] * 3 + [1.0] * 3)

    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as handle:
        for text in handle:
            m = _CALL.match(text)
            if not m:
                continue
            name, args = m[1], [a.strip() for a in m[2].split(",")] if m[2] else []
            feed = rate * rate_unit / 60.0
            if name == "USE_LENGTH_UNITS":
                new = 25.4 if args[0] == "CANON_UNITS_INCHES" else 1.0
                # The offsets are printed in the units in force: keep them in mm.
                g5x[:3], g92[:3], tool = g5x[:3] * unit / new, g92[:3] * unit / new, \
                    tool * unit / new
                unit = new
            elif name == "SET_G5X_OFFSET":
                g5x = axes6(args[1:])
            elif name == "SET_G92_OFFSET":
                g92 = axes6(args)
            elif name == "USE_TOOL_LENGTH_OFFSET":
                tool = np.array([float(v) for v in args[0].split()])
            elif name == "SET_XY_ROTATION":
                angle = math.radians(float(args[0]))
                turn = np.array([[math.cos(angle), -math.sin(angle)],
                                 [math.sin(angle), math.cos(angle)]])
            elif name == "SELECT_PLANE":
                plane = _PLANES[args[0]]
            elif name == "SET_FEED_RATE":
                rate, rate_unit = float(args[0]), unit
            elif name in ("STRAIGHT_TRAVERSE", "STRAIGHT_FEED"):
                end6 = to_machine(axes6(args))
                if name == "STRAIGHT_TRAVERSE":
                    events.append(("rapid", end6[:3], end6[3:], unit))
                else:
                    if np.max(np.abs(end6[:3] - here[:3])) < 1e-9 and \
                            np.any(end6[3:] != here[3:]):
                        feed = rate / 60.0  # the rotary axes alone: degrees per minute
                    events.append(("feed", end6[:3], end6[3:], feed, unit))
                here = end6
            elif name == "ARC_FEED":
                p, q, n = _AXES[plane]
                e1, e2, c1, c2 = (float(a) for a in args[:4])
                rotation, normal = int(args[4]), float(args[5])
                end6, centre6 = np.zeros(6), np.zeros(6)
                end6[p], end6[q], end6[n] = e1, e2, normal
                end6[3:] = [float(a) for a in args[6:9]]
                centre6[p], centre6[q] = c1, c2
                end6, centre6 = to_machine(end6), to_machine(centre6)
                events.append(("arc", plane, end6[:3], centre6[p], centre6[q], rotation,
                               feed, end6[3:], unit))
                here = end6
            elif name == "NURBS_FEED":  # NURBS_FEED(<control points>, ...)
                events.append(("nurbs", int(args[0]), feed, unit))
                here = np.full(6, np.nan)  # rs274 prints no end point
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
    abc = np.zeros(3)  # where the rotary axes are

    def rotary_differs(seg, want) -> bool:
        nonlocal abc
        if getattr(seg, "rotary", None) is not None:
            if np.max(np.abs(seg.rotary[0] - abc)) > 1e-9:
                return True
            abc = seg.rotary[1]
        return np.max(np.abs(abc - want)) > 0.5e-4 * (1 + 1e-6) + 1e-9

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
        if kind == "nurbs":
            _, count, feed, unit = ev
            if not isinstance(seg, Nurbs) or len(seg.curve.control_points) != count:
                problems.append(f"{where}: expected a curve of {count} control points, got "
                                f"{seg}")
                continue
            if not math.isclose(seg.feed, feed, rel_tol=1e-4, abs_tol=1e-6):
                problems.append(f"{where}: feed {seg.feed} mm/s, rs274 {feed} mm/s")
        elif kind in ("rapid", "feed"):
            end, want_abc, unit = ev[1], ev[2], ev[-1]
            ok = isinstance(seg, Line) and seg.rapid == (kind == "rapid")
            if not ok or np.max(np.abs(seg.end - end)) > res(unit):
                problems.append(f"{where}: expected {kind} to {end}, got {seg}")
                continue
            if rotary_differs(seg, want_abc):
                problems.append(f"{where}: rotary axes at {abc}, rs274 {want_abc}")
            if kind == "feed" and not math.isclose(seg.feed, ev[3], rel_tol=1e-4, abs_tol=1e-6):
                problems.append(f"{where}: feed {seg.feed} mm/s, rs274 {ev[3]} mm/s")
        else:
            _, plane, end, c1, c2, rotation, feed, want_abc, unit = ev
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
            if rotary_differs(seg, want_abc):
                problems.append(f"{where}: rotary axes at {abc}, rs274 {want_abc}")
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
def _settings(path: Path) -> gcode.Settings:
    """The tool table rs274 was run with (its folder's test.tbl, else generic.tbl)."""
    table = path.parent / "test.tbl"
    if not table.exists():
        table = REFERENCE / "generic.tbl"
    # rs274 standalone reads tool tables in inches.
    return gcode.Settings(tool_table=gcode.read_tool_table(table, units="inch"))


def _read(name: str) -> gcode.Program:
    path = CORPUS / name
    return gcode.parse_file(path, _settings(path))


def _first_error(name: str) -> gcode.Diagnostic:
    path = CORPUS / name
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_file(path, _settings(path))
    first = caught.value.diagnostics[0]
    assert first.severity == "error"
    source_lines = path.read_bytes().decode("latin-1").split("\n")
    assert first.source == source_lines[first.line - 1].rstrip("\r")
    return first


@needs_corpus
def test_every_corpus_program_is_listed_once():
    programs = {f for f, row in _manifest().items() if row["kind"] in ("program", "expected-FAIL")}
    lists = [IN_SCOPE, NO_PROGRAM_END, NURBS_IN_SCOPE, [c[0] for c in NURBS_NEWER],
             [c[0] for c in OUT_OF_SCOPE],
             [c[0] for c in EXPECTED_FAIL], [c[0] for c in EXPECTED_FAIL_UNSUPPORTED]]
    listed = [name for names in lists for name in names]
    assert len(listed) == len(set(listed)) and set(listed) == programs


@needs_corpus
def test_every_program_rs274_accepts_is_in_scope_or_names_an_unsupported_construct():
    accepted = {f for f, row in _manifest().items()
                if row["kind"] == "program" and row["rs274_2.9.0pre1_result"] == "ok"}
    unsupported = {c[0] for c in OUT_OF_SCOPE if c[1] in ("E201", "E202", "E203")}
    assert accepted == set(IN_SCOPE) | set(NURBS_IN_SCOPE) | (accepted & unsupported)
    assert len(IN_SCOPE) == 23 and len(accepted - set(IN_SCOPE) - set(NURBS_IN_SCOPE)) == 2


@needs_corpus
@pytest.mark.parametrize("name", IN_SCOPE + NO_PROGRAM_END)
def test_in_scope_corpus_program_agrees_with_rs274_canon(name):
    program = _read(name)
    events = read_canon(REFERENCE / (name + ".canon.gz"))
    assert compare_with_canon(program, events) == []
    assert program.lines == len((CORPUS / name).read_bytes().decode("latin-1").splitlines())
    if name in NO_PROGRAM_END:
        assert [w.code for w in program.warnings][-1:] == ["W103"]


@needs_corpus
@pytest.mark.parametrize("name", NURBS_IN_SCOPE)
def test_nurbs_corpus_program_agrees_with_rs274_canon(name):
    program = _read(name)
    events = read_canon(REFERENCE / (name + ".canon.gz"))
    assert sum(isinstance(s, Nurbs) for s in program.segments) == \
        sum(e[0] == "nurbs" for e in events) > 0
    assert compare_with_canon(program, events) == []


# LinuxCNC's gcode module samples each curve with nurbs_point at u = u_max i / d,
# i = 1 .. d - 1 (d = 15 per control point, u_max = n - k + 2 on its integer knots), then
# goes to the last control point. Evaluated at the same u (G5 / G5.1 have knots 0..1 and
# u_max 1 as well), jounce's curve must give the same points: both evaluate the same
# rational B-spline in double precision, so they differ by rounding (~1e-13 mm) and the
# inch round trip of the module (x / 25.4 * 25.4); 1e-9 mm leaves room for both and would
# still catch a knot vector off by anything. The biarcs LinuxCNC's motion controller makes
# of the same points are not compared: they are its approximation, not the curve.
CURVE_POINT_TOL = 1e-9


def linuxcnc_curve_deviation(path: Path, curves: list[Nurbs]) -> float | None:
    """Largest distance (mm) between the points LinuxCNC's gcode module puts on each of
    ``curves`` (the program's curves, in order) and jounce's curve at the same u; None if
    the module is not installed."""
    if not Path(SYSTEM_PYTHON).exists():
        return None
    result = subprocess.run([SYSTEM_PYTHON, str(LINUXCNC_MOVES), str(path)],
                            capture_output=True, text=True, cwd=path.parent)
    if result.returncode != 0 or not result.stdout.strip():
        return None
    events = json.loads(result.stdout.splitlines()[0])["events"]
    # the module emits one straight feed per sample; the moves of a curve come as a run of
    # 15 n of them (n control points)
    feeds = [e for e in events if e["kind"] == "feed"]
    start, worst = 0, 0.0
    for seg in curves:
        n = len(seg.curve.control_points)
        while not np.allclose(feeds[start]["end"][:2], seg.curve.points(
                np.array([seg.curve.knots[-1] / (15 * n)]))[0][:2], atol=1e-6):
            start += 1
        got = np.array([e["end"] for e in feeds[start:start + 15 * n]])
        ours = seg.curve.points(seg.curve.knots[-1] * np.arange(1, 15 * n) / (15 * n))
        worst = max(worst, float(np.max(np.abs(got[:-1] - ours))),
                    float(np.max(np.abs(got[-1] - seg.end))))
        start += 15 * n
    return worst


@needs_corpus
@pytest.mark.parametrize("name", NURBS_IN_SCOPE)
def test_nurbs_corpus_curves_pass_through_linuxcncs_own_points(name):
    curves = [s for s in _read(name).segments if isinstance(s, Nurbs)]
    worst = linuxcnc_curve_deviation(CORPUS / name, curves)
    if worst is None:
        pytest.skip("LinuxCNC's gcode module is not installed")
    assert len(curves) > 0 and worst <= CURVE_POINT_TOL


@needs_corpus
@pytest.mark.parametrize("name,curves", NURBS_NEWER)
def test_newer_linuxcnc_nurbs_programs_run_with_their_curves_through_their_end_points(
        name, curves):
    program = _read(name)
    found = [s for s in program.segments if isinstance(s, Nurbs)]
    assert len(found) == curves
    for k, seg in enumerate(program.segments[1:], 1):
        prev = program.segments[k - 1]
        if not isinstance(prev, Dwell) and not isinstance(seg, Dwell):
            assert np.array_equal(prev.end, seg.start)
    for seg in found:
        assert np.array_equal(seg.point(np.array([0.0, seg.length])),
                              seg.curve.control_points[[0, -1]])


@needs_corpus
@pytest.mark.parametrize("name", IN_SCOPE[:6])
def test_streaming_the_corpus_gives_the_same_segments(name):
    path = CORPUS / name
    whole = _read(name).segments
    reader = gcode.open_program(path, _settings(path))
    streamed = list(reader.segments())
    assert len(streamed) == len(whole)
    for a, b in zip(streamed, whole):
        assert type(a) is type(b) and a.line == b.line and np.array_equal(a.end if not
               isinstance(a, Dwell) else a.position, b.end if not isinstance(b, Dwell)
               else b.position)


@needs_corpus
@pytest.mark.parametrize("name,code,text,line,col", OUT_OF_SCOPE + EXPECTED_FAIL_UNSUPPORTED)
def test_out_of_scope_corpus_program_fails_cleanly_naming_the_construct(name, code, text,
                                                                         line, col):
    first = _first_error(name)
    assert (first.code, first.line, first.col) == (code, line, col), first
    assert text in first.message


FIVE_AXIS = "LinuxCNC_linuxcnc/configs/sim/axis/vismach/5axis/table-rotary-tilting/demos/"
_TCP_SWITCH = re.compile(r"^\s*M\s*42[89]\b.*$", re.IGNORECASE | re.MULTILINE)


@needs_corpus
@pytest.mark.skipif(shutil.which("rs274") is None, reason="rs274 (LinuxCNC) not installed")
@pytest.mark.parametrize("name", ["boat-xyzac.ngc", "impeller-7bl-xyzac.ngc"])
def test_five_axis_cam_without_its_kinematics_switch_agrees_with_rs274(name, tmp_path):
    # M428/M429 switch LinuxCNC's tool-centre-point kinematics, user M codes that rs274 and
    # jounce both reject (OUT_OF_SCOPE). Blanked (line numbers kept), the rest is 5-axis
    # CAM output in G93 with A and C: the same moves as rs274's, rotary axes included.
    text = (CORPUS / FIVE_AXIS / name).read_bytes().decode("latin-1")
    stripped = tmp_path / name
    stripped.write_text(_TCP_SWITCH.sub("", text), encoding="latin-1")
    events = rs274_events(stripped, timeout=300)
    program = gcode.parse_file(stripped)
    assert sum(1 for e in events if e[0] != "mode") > 1800
    assert compare_with_canon(program, events) == []
    turning = [s for s in program.segments if getattr(s, "rotary", None) is not None]
    assert len(turning) > 500
    assert any(s.kind == "line" and s.feed is not None for s in turning)


def _normal(text: str) -> str:
    return " ".join(text.lower().replace("-", " ").split())


@needs_corpus
@pytest.mark.parametrize("name,code,line,col", EXPECTED_FAIL)
def test_linuxcnc_expected_failures_fail_with_linuxcncs_meaning(name, code, line, col):
    first = _first_error(name)
    assert (first.code, first.line, first.col) == (code, line, col), first
    expected = _manifest()[name]["expected_error"] or \
        (CORPUS / name).read_text().splitlines()[0].lstrip(";( ").rstrip(" )")
    rs274 = _manifest()[name]["rs274_2.9.0pre1_result"].removeprefix("ERROR: ")
    assert _normal(rs274).startswith(_normal(expected)[:20])
    # The same meaning: LinuxCNC's words (up to the first colon) are in the message.
    assert _normal(rs274.split(":")[0]) in _normal(first.message), (rs274, first.message)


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
    # The I word of each is an expression ([a + [b * sqrt[2]]]), evaluated by jounce.
    path = CORPUS / BAD / name
    expected = path.read_text().splitlines()[0].lstrip(";")
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_file(path)
    [diag] = caught.value.diagnostics
    assert diag.code == "E407" and diag.line == 6 and diag.col == 1
    assert diag.message == expected[0].lower() + expected[1:]
    assert (f"start=({start}) center=({center}) end=({end}) r1={r1} r2={r2} "
            f"abs_err={abs_err} rel_err={rel_err}%") in diag.message


@needs_corpus
def test_linuxcnc_good_arc_just_inside_the_tolerance_runs_and_keeps_its_end_point():
    arc = _read("LinuxCNC_linuxcnc/tests/interp/good/good-arc.small.metric.center-format.ngc"
                ).segments[-1]
    assert isinstance(arc, Arc) and list(arc.end) == [50.0, 0.0, 0.0]
    # Centre 25 - 0.0099 sqrt 2: r1 = 24.98600, r2 = 25.01400; a slight spiral.
    assert arc.start_radius == pytest.approx(25 - 0.0099 * math.sqrt(2), abs=1e-12)
    assert arc.end_radius == pytest.approx(25 + 0.0099 * math.sqrt(2), abs=1e-12)


@needs_corpus
def test_manifest_errors_for_bad_programs_match_the_stored_rs274_stderr():
    """The expected texts used above are what rs274 itself printed."""
    for name in ("no-feed-rate.ngc", "no-ijr.ngc", "g64-r-on-g61.ngc", "nested.ngc",
                 "bad-arc.small.metric.center-format.ngc"):
        stderr = (REFERENCE / BAD / (name + ".stderr.txt")).read_text().splitlines()
        expected = (CORPUS / BAD / name).read_text().splitlines()[0].lstrip(";")
        assert stderr[-2].strip() == expected


# -- LinuxCNC's own gcode module, at double precision ---------------------------------------
def _has_linuxcnc() -> bool:
    if not os.path.exists(SYSTEM_PYTHON):
        return False
    probe = subprocess.run([SYSTEM_PYTHON, "-I", "-c", "import gcode; gcode.parse"],
                           capture_output=True)
    return probe.returncode == 0


needs_linuxcnc = pytest.mark.skipif(not (CORPUS / "MANIFEST.tsv").exists() or
                                    not _has_linuxcnc(),
                                    reason="corpus or LinuxCNC's gcode module not available")

# This build of LinuxCNC's module crashes on tool changes and tool table lookups; with the
# corpus's all-zero tool table these words move nothing, so both sides read the program
# without them.
_TOOL_WORDS = re.compile(r"(?<![A-Za-z])(?:[Tt]\s*(?:\d+|#<[^>]*>|#\d+)|[Mm]\s*0*6(?![\d.])|"
                         r"[Mm]\s*61\s*[Qq]\s*\d+|[Gg]\s*43(?:\.\d)?(?:\s*[Hh]\s*\d+)?|"
                         r"[Gg]\s*49|[Hh]\s*\d+)")


def _without_tool_words(path: Path, out: Path) -> Path:
    text = path.read_bytes().decode("latin-1")
    out.write_text(_TOOL_WORDS.sub(" ", text), encoding="latin-1")
    return out


@needs_linuxcnc
def test_in_scope_corpus_programs_agree_with_linuxcncs_gcode_module_to_a_micrometre(tmp_path):
    # The module's embedded interpreter ignores M98 (rs274 runs it; see the canon test),
    # and the axis mask this harness gives it is X, Y, Z: rotary programs are compared
    # with rs274 only.
    names = [n for n in IN_SCOPE + NO_PROGRAM_END if "m98m99" not in n and n not in ROTARY]
    copies = [_without_tool_words(CORPUS / n, tmp_path / f"{i}{Path(n).suffix}")
              for i, n in enumerate(names)]
    run = subprocess.run([SYSTEM_PYTHON, str(LINUXCNC_MOVES), *map(str, copies)],
                         capture_output=True, text=True, check=True, cwd=tmp_path)
    results = [json.loads(line) for line in run.stdout.splitlines()]
    worst = 0.0
    for name, copy, result in zip(names, copies, results, strict=True):
        events = result["events"]
        segments = [s for s in gcode.parse_file(copy).segments if s.kind != "dwell"
                    or s.seconds > 0]  # gcode.parse reports no M0/M1
        moves = [e for e in events if e["kind"] != "dwell" or e["seconds"] > 0]
        assert len(segments) == len(moves), name
        for seg, ev in zip(segments, moves):
            assert seg.line == ev["line"], (name, seg, ev)
            if ev["kind"] == "dwell":
                continue
            if ev["kind"] == "arc":
                p, q, n = seg.axes
                got = [seg.end[p], seg.end[q], seg.end[n], seg.center[p], seg.center[q]]
                want = ev["end12"] + [ev["end_normal"]] + ev["centre12"]
            else:
                got, want = list(seg.end), ev["end"]
            worst = max(worst, float(np.max(np.abs(np.subtract(got, want)))))
            assert np.allclose(got, want, rtol=0, atol=1e-6), (name, seg, ev)
    assert worst < 1e-6
