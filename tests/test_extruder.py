"""The extruder axis E (3-D printer programs, opt-in) end to end: interpreter, caps,
junctions, blends, sampling, outputs, check.

As in ``test_rotary``, sampled E is checked by forward differences: the n-th difference
over h^n is a B-spline-weighted average of the n-th derivative, so it never exceeds the
derivative's largest value; what shows above a limit is a real violation, up to rounding.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

import gcode
from cli.main import EXIT_PROGRAM, jounce
from gcode import Settings
from planner.blend import Blend
from planner.junction import junction_feed
from planner.limits import DEFAULT_EXTRUDER, AxisLimits, Limits, parse_machine
from planner.rotary import _chain, extrude_bounds, run_extrude
from planner.samples import Samples
from planner.trajectory import plan, sample

PERIOD = 1e-3
ON = Settings(extruder=True)
PART = Path("/work/shared/corpus/cncjs_cncjs/examples/gcode/part.gcode")

# A printer program: prime, extruding lines round a square (corners, two E rates), a
# retract, a travel, a prime, relative E (M83), G91, G92 E and an arc that extrudes.
PRINT = """G21 G90
G92 E0
M82
G1 Z0.3 F3000
G1 X0 Y0 F6000
G1 E1 F1800
G1 X20 Y0 E1.8 F1200
G1 X20 Y20 E2.6
G1 X0 Y20 E3.0
G1 X0 Y0 E3.4
G1 E2.4 F2400
G1 X10 Y10 F6000
G1 E3.4 F2400
M83
G1 X15 Y10 E0.2 F900
G2 X20 Y10 I2.5 J0 E0.3
G91
G1 X0 Y5 E0.25
G90
G92 E0
G1 X20 Y0 E0.7
M84
M2
"""


def _program(text: str, settings: Settings = ON):
    return gcode.parse_text(text, settings=settings)


def _extrude_ends(text: str) -> list[list[float]]:
    return [s.extrude.tolist() for s in _program(text).segments
            if getattr(s, "extrude", None) is not None]


def _samples(text: str = PRINT, limits: Limits = Limits(), family: str = "smooth",
             **options) -> tuple[Samples, object]:
    program = _program(text)
    planned = plan(program.segments, limits, family, period=PERIOD, **options)
    return Samples.concat(list(sample(planned, PERIOD, extrude=0.0))), program


def _noise(values: np.ndarray, order: int) -> float:
    return 2.0 ** order * 4 * np.finfo(float).eps * float(np.abs(values).max() + 1) \
        / PERIOD ** order


def assert_e_within(samples: Samples, axis: AxisLimits, family: str, text: str = "") -> None:
    """E's sampled velocity, acceleration, jerk (not for the trapezoid) and snap (smooth
    only) from differences of its positions, within its limits."""
    top = {"trapezoid": 2, "scurve": 3, "smooth": 4}[family]
    names = ("velocity", "acceleration", "jerk", "snap")
    e = samples.extrude
    for order in range(1, top + 1):
        largest = float(np.abs(np.diff(e, n=order)).max()) / PERIOD ** order
        limit = getattr(axis, names[order - 1])
        assert largest <= limit * (1 + 1e-9) + _noise(e, order), \
            (text, family, names[order - 1], largest, limit)


# -- interpreter ----------------------------------------------------------------------------
def test_an_e_word_without_the_extruder_is_refused_naming_the_option():
    with pytest.raises(gcode.GCodeError) as error:
        _program("G1 Z1.0 F3000\nG92 E0\nM2\n", Settings())
    d = error.value.diagnostics[0]
    assert (d.code, d.line, d.col) == ("E202", 2, 5)
    assert d.message.startswith("unsupported word 'E0' (extruder or threading words are "
                                "not supported; E is read as a 3-D printer's extruder axis")
    assert "'--extruder'" in d.message and "'extruder = true'" in d.message


def test_the_cli_refuses_part_gcode_without_the_option_and_says_which(tmp_path):
    program = tmp_path / "p.gcode"
    program.write_text("G1 Z1.0 F3000\nG92 E0\nG1 X1 E1\nM2\n")
    result = CliRunner().invoke(jounce, ["plan", str(program), "-o", str(tmp_path / "p.csv")])
    assert result.exit_code == EXIT_PROGRAM
    assert "p.gcode:2:5: error[E202]: unsupported word 'E0'" in result.stderr
    assert "--extruder" in result.stderr
    assert not (tmp_path / "p.csv").exists()


def test_g92_with_only_e_sets_the_extruder_position_and_moves_nothing():
    program = _program("G1 X1 E2 F600\nG92 E0\nG1 X2 E0.5\nG92 E10\nG1 X3 E11\nM2\n")
    ends = [s.extrude.tolist() for s in program.segments]
    # the axis keeps counting (machine E): G92 changes only what the program calls it
    assert ends == [[0.0, 2.0], [2.0, 2.5], [2.5, 3.5]]
    assert [s.end[0] for s in program.segments] == [1.0, 2.0, 3.0]
    with pytest.raises(gcode.GCodeError) as error:
        _program("G92\nM2\n")
    d = error.value.diagnostics[0]
    assert d.code == "E318" and d.message.endswith("expected at least one of X, Y, Z, A, B, C, E")


def test_m82_m83_g90_g91_decide_whether_e_is_absolute_as_marlin_does():
    # M83 makes E relative; G90 (Marlin) sets E back to absolute with X, Y, Z; G91 makes
    # it relative too; M82 makes it absolute in G91.
    assert _extrude_ends("G1 X1 E1 F600\nM83\nG1 X2 E1\nG1 X3 E1\nG90\nG1 X4 E5\nG91\n"
                         "G1 X1 E1\nM82\nG1 X1 E2\nM2\n") == [
        [0.0, 1.0], [1.0, 2.0], [2.0, 3.0], [3.0, 5.0], [5.0, 6.0], [6.0, 2.0]]


def test_e_is_scaled_by_g20_like_x_y_z():
    assert _extrude_ends("G20\nG1 X1 E1 F10\nM2\n") == [[0.0, 25.4]]


def test_a_move_of_e_alone_is_a_move_of_its_own_at_f_in_e_per_minute():
    line = _program("G1 E-1.5 F1800\nM2\n").segments[0]
    assert line.pure_rotary and line.length == 1.5 and line.feed == 30.0  # mm of E per s
    assert line.start.tolist() == line.end.tolist() == [0.0, 0.0, 0.0]
    inch = _program("G20\nG1 E-0.1 F60\nM2\n").segments[0]
    assert inch.length == pytest.approx(2.54) and inch.feed == pytest.approx(25.4)
    inverse = _program("G93\nG1 E2 F30\nM2\n").segments[0]  # 1/30 min for 2 mm of E
    assert inverse.feed == pytest.approx(1.0)
    mixed = _program("G1 X3 Y4 E1 F600\nM2\n").segments[0]  # F along X, Y, Z
    assert not mixed.pure_rotary and mixed.length == 5.0 and mixed.feed == 10.0
    assert mixed.extrude_rate == pytest.approx(0.2)


@pytest.mark.parametrize("text, code, col, words", [
    ("G81 X1 Y1 Z-1 R1 E1 F100\nM2\n", "E314", 18, "the extruder axis E does not move"),
    ("G28 E0\nM2\n", "E203", 5, "the extruder axis takes G92 E"),
    ("G1 A10 E1 F100\nM2\n", "E203", 8, "move of the rotary axes alone"),
    ("G5.2 X0 Y0 P1 L3 E1\nM2\n", "E203", 18, "extruder axis word 'E1'"),
    ("G1 X1 E10000000000 F100\nM2\n", "E323", 7, "coordinate out of range: E1e+10 mm"),
])
def test_e_where_it_cannot_move_is_an_error_naming_it(text, code, col, words):
    with pytest.raises(gcode.GCodeError) as error:
        _program(text)
    d = error.value.diagnostics[0]
    assert (d.code, d.col) == (code, col) and words in d.message, d.message


def test_printer_m_codes_are_accepted_only_with_the_extruder():
    assert _program("M82\nM83\nM84\nM2\n").segments == []
    with pytest.raises(gcode.GCodeError) as error:
        _program("M84\nM2\n", Settings())
    assert error.value.diagnostics[0].code == "E201"


def test_the_bulk_path_reads_part_gcode_as_the_line_by_line_path_does(monkeypatch):
    if not PART.exists():
        pytest.skip("corpus not found")
    from gcode import runner
    from gcode.segments import fields

    def reading():
        program = gcode.parse_file(PART, ON)
        return program.segments, [str(w) for w in program.warnings]

    bulk, warnings = reading()
    monkeypatch.setattr(runner, "BULK", False)
    plain, plain_warnings = reading()
    assert warnings == plain_warnings and len(bulk) == len(plain) > 44000
    for a, b in zip(bulk, plain):
        assert a.__class__ is b.__class__
        for name, value in fields(a).items():
            other = getattr(b, name)
            assert (value is None and other is None) or np.array_equal(value, other), name
    moved = [s for s in bulk if s.extrude is not None]
    assert moved[-1].extrude[1] == pytest.approx(993.91569 - 2.0)  # G91 G92 E0 G1 E-2


# -- caps, junctions, blends -------------------------------------------------------------------
def test_e_limits_project_on_a_line_through_its_rate():
    from planner.caps import segment_caps

    e = AxisLimits(2.0, 50.0, 1000.0, 1e5)
    line = _program("G1 X10 E5 F6000\nM2\n").segments[0]  # 0.5 mm of E per mm
    caps = segment_caps(line, Limits(extruder=e))
    assert (caps.feed, caps.accel, caps.jerk) == (4.0, 100.0, 2000.0)
    assert caps.snap == pytest.approx(2e5)


def test_a_step_of_e_rate_passes_at_speed_where_e_has_room_and_stops_where_it_has_none():
    before, after = _program("G1 X10 E0.3 F1200\nG1 X20 E0.61\nM2\n").segments
    # Collinear lines: only E's rate steps, from 0.030 to 0.031 mm/mm. Its velocity steps
    # by v 0.001 within a period, 2 v 0.001 / T^3 in the fourth differences, held within
    # a tenth of the snap E has room for: S_e - 0.031 S (what the profiles may use).
    room = DEFAULT_EXTRUDER.snap - 0.031 * Limits().snap
    expected = 0.1 * room * PERIOD ** 3 / (2.0 * 0.001)
    assert junction_feed(before, after, Limits(), PERIOD) == pytest.approx(expected, rel=1e-6)
    assert expected == pytest.approx(49.998, rel=1e-5)
    # E's limits at or below what the profiles may give it (rate times the path limits)
    tight = AxisLimits(100.0, 0.031 * 1000.0, 0.031 * 30000.0, 0.031 * 1e6)
    assert junction_feed(before, after, Limits(extruder=tight), PERIOD) == 0.0


# Lines 5 mm long turning by 10 degrees, E rates 0.04, 0.04, 0.02 and 0.06 mm/mm: blended
# at G64 P0.05.
POLYGON = """G64 P0.05
G1 X0 Y0 F6000
G1 X5.0000 Y0.0000 E0.2 F900
G1 X9.9240 Y0.8682 E0.4
G1 X14.6225 Y2.5783 E0.5
G1 X18.9526 Y5.0783 E0.8
M2
"""


def test_corners_of_extruding_lines_are_blended_and_e_follows_the_blend():
    text = POLYGON
    program = _program(text)
    blocks = plan(program.segments, Limits(), "smooth", period=PERIOD).blocks
    pieces = [s for b in blocks for s in b.path.segments]
    blends = [s for s in pieces if isinstance(s, Blend)]
    assert len(blends) == 3 and all(b.extrude is not None for b in blends)
    # each piece starts with the E the piece before it ends with
    for a, b in zip(pieces[1:], pieces[2:]):
        assert b.extrude[0] == pytest.approx(a.extrude[-1], abs=1e-12)
    corner = blends[1]
    assert corner.extrude_end_rate(False) == pytest.approx(0.04, rel=1e-4)
    assert corner.extrude_end_rate(True) == pytest.approx(0.02, rel=1e-4)
    assert pieces[-1].extrude[1] == 0.8
    # E at the blend's ends is the programmed lines' E there (linear in the distance)
    line = program.segments[2]
    d = float(np.linalg.norm(corner.start - line.end))
    assert corner.extrude[0] == pytest.approx(0.4 - d * line.extrude_rate, abs=1e-12)
    blended = _samples(text)[0]
    stopped = _samples(text, exact_stop=True)[0]
    assert len(blended) < 0.9 * len(stopped)
    assert blended.extrude[-1] == stopped.extrude[-1] == 0.8


def test_the_e_derivative_bounds_of_a_blend_match_finite_differences_of_e_along_it():
    blend = [s for b in plan(_program(POLYGON).segments, Limits(), period=PERIOD).blocks
             for s in b.path.segments if isinstance(s, Blend)][1]
    bounds = extrude_bounds(blend.control, blend.extrude)
    # E(s) on a fine grid of arc length, differentiated numerically
    s = np.linspace(0.0, blend.length, 4001)
    e = blend.extrude_point(s)
    h = s[1] - s[0]
    numeric = [np.abs(np.diff(e, n)).max() / h ** n for n in (1, 2, 3)]
    for bound, value in zip(bounds, numeric):
        assert value <= bound and value >= 0.9 * bound / 1.02, (bound, value)
    # the chain rule on a curve whose E is its own arc length is dE/ds = 1, the rest 0
    u = np.linspace(0.0, 1.0, 11)
    t = np.stack([np.cos(u), np.sin(u), 0 * u], axis=1)  # a unit circle, speed 1
    n = np.stack([-np.sin(u), np.cos(u), 0 * u], axis=1)
    one, *rest = _chain(n, -t, -n, t, 1 + 0 * u, 0 * u, 0 * u, 0 * u)
    assert np.allclose(one, 1.0) and all(np.allclose(x, 0.0) for x in rest)


def test_run_extrude_is_linear_on_lines_and_exact_at_the_end():
    program = _program("G1 X10 E1 F600\nM2\n")
    run = plan(program.segments, Limits(), period=PERIOD).blocks[0].path
    assert run_extrude(run, np.array([0.0, 2.5, 10.0]), 0.0).tolist() == [0.0, 0.25, 1.0]


# -- sampled motion -------------------------------------------------------------------------
@pytest.mark.parametrize("family", ["smooth", "scurve", "trapezoid"])
def test_every_sampled_e_stays_within_its_limits_and_reaches_them_where_they_bind(family):
    # E much tighter than the path: the retract and prime moves are held by E's limits
    axis = AxisLimits(10.0, 200.0, 8000.0, 5e5)
    samples, _ = _samples(limits=Limits(extruder=axis), family=family)
    assert_e_within(samples, axis, family, PRINT)
    velocity = float(np.abs(np.diff(samples.extrude)).max()) / PERIOD
    assert velocity == pytest.approx(10.0, rel=1e-3)


def _block_end_e(blocks) -> list[tuple[int, float]]:
    """(source line, E) at the end of every planned block: the profile evaluated at the
    block's duration, E at that path parameter."""
    out, hold = [], 0.0
    for block in blocks:
        if block.path is None:
            continue
        s = block.profile.evaluate(np.array([block.duration]))[0]
        e = float(run_extrude(block.path, s, hold)[0])
        out.append((block.path.segments[-1].line, e))
        hold = e
    return out


@pytest.mark.parametrize("exact_stop", [True, False])
def test_e_at_every_block_end_is_the_programmed_e(exact_stop):
    program = _program(PRINT)
    programmed = {s.line: float(s.extrude[1]) if s.extrude is not None else None
                  for s in program.segments}
    blocks = plan(program.segments, Limits(), period=PERIOD, exact_stop=exact_stop).blocks
    ends = _block_end_e(blocks)
    checked = 0
    for line, e in ends:
        if programmed.get(line) is not None:
            assert e == pytest.approx(programmed[line], abs=1e-12), line
            checked += 1
    # exact stop: every one of the 11 moves of E ends a block; blended, those next to
    # the moves of E alone and to travels still do
    assert checked == 11 if exact_stop else checked >= 5
    samples = _samples()[0]
    assert samples.extrude[-1] == program.segments[-1].extrude[1] == pytest.approx(4.85)


def test_on_a_line_sampled_e_follows_the_tool_in_proportion():
    samples, _ = _samples("G1 X40 E2 F3000\nM2\n")
    assert np.allclose(samples.extrude, samples.position[:, 0] * 0.05, rtol=0, atol=1e-12)


RANDOM_PRINTS = int(os.environ.get("JOUNCE_EXTRUDER_CASES", "16"))


def _random_print(rng: np.random.Generator) -> str:
    lines = ["G21 G90 " + rng.choice(["G64", "G64 P0.05", "G61"]), "M82", "G92 E0"]
    e = 0.0
    for _ in range(int(rng.integers(4, 12))):
        kind = rng.choice(["extrude", "extrude", "travel", "retract", "arc"])
        if kind == "retract":
            step = float(rng.uniform(0.2, 2.0))
            lines += [f"G1 E{e - step:.5f} F{rng.uniform(600, 3000):.0f}", f"G1 E{e:.5f}"]
            continue
        x, y = (float(v) for v in rng.uniform(-20, 20, 2).round(3))
        if kind == "travel":
            lines.append(f"G1 X{x} Y{y} F{rng.uniform(1000, 9000):.0f}")
            continue
        e += float(rng.uniform(0.0, 2.0))
        if kind == "arc":
            lines.append(f"G2 X{x} Y{y} R{rng.uniform(25, 40):.3f} E{e:.5f} F900")
        else:
            lines.append(f"G1 X{x} Y{y} E{e:.5f} F{rng.uniform(300, 3000):.0f}")
    return "\n".join(lines) + "\nM2\n"


@pytest.mark.parametrize("seed", range(RANDOM_PRINTS))
def test_random_prints_keep_e_within_its_limits_and_end_at_the_programmed_e(seed):
    rng = np.random.default_rng(seed)
    text = _random_print(rng)
    axis = AxisLimits(*rng.uniform([5, 100, 3000, 1e5], [100, 10000, 1e6, 1e9]))
    family = str(rng.choice(["smooth", "scurve", "trapezoid"]))
    samples, program = _samples(text, Limits(extruder=axis), family)
    assert_e_within(samples, axis, family, text)
    moved = [s for s in program.segments if s.extrude is not None]
    assert samples.extrude[-1] == (moved[-1].extrude[1] if moved else 0.0), text


# -- machine file, command line, outputs -----------------------------------------------------
def run(*args) -> object:
    return CliRunner().invoke(jounce, [str(a) for a in args])


def test_the_machine_file_enables_the_extruder_and_gives_e_limits():
    machine = parse_machine("[machine]\nextruder = true\n[axis.e]\nmax_velocity = 40\n")
    assert machine.extruder and machine.settings.extruder
    assert machine.limits.extruder == AxisLimits(40.0, DEFAULT_EXTRUDER.acceleration,
                                                 DEFAULT_EXTRUDER.jerk, DEFAULT_EXTRUDER.snap)
    assert not machine.with_overrides(extruder=False).settings.extruder
    from planner.limits import MachineFileError

    with pytest.raises(MachineFileError) as error:
        parse_machine("[machine]\nextruder = \"yes\"\n")
    assert error.value.code == "E603" and "'machine.extruder' must be true or false" in \
        error.value.message


def test_plan_writes_an_e_column_only_where_e_moves(tmp_path):
    program = tmp_path / "p.gcode"
    program.write_text(PRINT)
    assert run("plan", program, "--extruder", "-o", tmp_path / "p.csv", "-q").exit_code == 0
    lines = (tmp_path / "p.csv").read_text().splitlines()
    assert lines[0] == "t,x,y,z,e,feed,accel,jerk,snap,line"
    assert lines[-1].split(",")[4] == "4.85"
    assert run("plan", program, "--extruder", "-o", tmp_path / "p.parquet",
               "-q").exit_code == 0
    table = pq.read_table(tmp_path / "p.parquet")
    assert table.schema.names == lines[0].split(",")
    assert table.column("e").to_numpy()[-1] == pytest.approx(4.85, abs=1e-15)
    plain = tmp_path / "plain.ngc"
    plain.write_text("G1 X10 F600\nM2\n")
    assert run("plan", plain, "--extruder", "-o", tmp_path / "plain.csv", "-q").exit_code == 0
    assert (tmp_path / "plain.csv").read_text().splitlines()[0] == \
        "t,x,y,z,feed,accel,jerk,snap,line"


def test_check_verifies_the_e_column_against_e_limits(tmp_path):
    program = tmp_path / "p.gcode"
    program.write_text(PRINT.replace("M84", "G1 E40 F2400"))
    out = tmp_path / "p.csv"
    assert run("plan", program, "--extruder", "-o", out, "-q").exit_code == 0
    result = run("check", out, "--json")
    assert result.exit_code == 0, result.stdout
    found = {f["quantity"]: f for f in json.loads(result.stdout)["findings"]}
    assert found["e velocity"]["largest"] == pytest.approx(40.0, rel=1e-6)  # F2400 of E
    assert found["e jerk"]["limit"] == DEFAULT_EXTRUDER.jerk
    assert found["e jerk"]["unit"] == "mm/s^3"
    slower = tmp_path / "slow.toml"
    slower.write_text("[axis.e]\nmax_velocity = 35\n")
    result = run("check", out, "--machine", slower)
    assert result.exit_code == EXIT_PROGRAM
    assert "e velocity" in result.stdout and "VIOLATION" in result.stdout


def test_the_recording_plots_e(tmp_path):
    pytest.importorskip("rerun")
    from test_rerun_recording import column

    program = tmp_path / "p.gcode"
    program.write_text("G1 X10 E1 F600\nG1 E0.5 F1200\nM2\n")
    out, rrd = tmp_path / "p.csv", tmp_path / "p.rrd"
    assert run("plan", program, "--extruder", "-o", out, "--rrd", rrd, "-q").exit_code == 0
    _, values = column(rrd, "/extruder", "Scalars:scalars")
    _, names = column(rrd, "/extruder", "SeriesLines:names", static=True)
    assert names == [["e"]]
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert np.allclose(np.array(values).ravel(), rows[:, 4], rtol=0, atol=1e-9)


def test_jounce_machine_prints_the_extruder_setting_and_e_limits():
    result = run("machine", "--extruder")
    assert result.exit_code == 0
    assert "extruder = true" in result.stdout and "[axis.e]" in result.stdout
    assert "[axis.e]" not in run("machine").stdout


def test_a_move_of_e_alone_runs_within_e_limits_not_the_path_limits():
    # 1 mm of E at F1800 (30 mm/s), from rest to rest, with E's defaults A = 1e4, J = 1e6,
    # S = 1e9: reaching 30 mm/s needs a peak acceleration ap with ap (ap/J + J/S) = 30,
    # ap = 5000 (< A), in 30/ap + ap/J + J/S = 0.012 s, over 30 * 0.012 = 0.36 mm; the
    # cruise covers the rest: T = 1/30 + 0.012 (the path limits, A = 1000, give 0.150 s).
    planned = plan(_program("G1 E1 F1800\nM2\n").segments, Limits(), period=PERIOD)
    assert planned.duration == pytest.approx(1 / 30 + 30 / 5000 + 5000 / 1e6 + 1e6 / 1e9,
                                             rel=1e-9)
    slow = AxisLimits(10.0, 200.0, 8000.0, 5e5)  # and E's limits where they are lower
    planned = plan(_program("G1 E5 F1800\nM2\n").segments, Limits(extruder=slow),
                   period=PERIOD)
    assert planned.duration == pytest.approx(5 / 10 + 10 / 200 + 200 / 8000 + 8000 / 5e5,
                                             rel=1e-9)


def test_segments_json_gives_each_move_of_e_its_ends(tmp_path):
    program = tmp_path / "p.gcode"
    program.write_text("G1 X10 E1 F600\nG1 E0.5 F1200\nM2\n")
    result = run("segments", program, "--extruder", "--json")
    assert result.exit_code == 0, result.output
    records = json.loads(result.stdout)
    assert [r.get("extrude") for r in records] == [[0.0, 1.0], [1.0, 0.5]]
    assert records[1]["length"] == 0.5 and records[1]["feed"] == 20.0


def test_check_judges_a_move_of_e_alone_that_starts_at_a_chunk_boundary():
    from cli.check import SetpointCheck
    from planner.limits import DEFAULT_MACHINE

    samples, _ = _samples()
    data = {"t": samples.t, "x": samples.position[:, 0], "y": samples.position[:, 1],
            "z": samples.position[:, 2], "e": samples.extrude, "feed": samples.feed,
            "accel": samples.accel, "jerk": samples.jerk, "snap": samples.snap,
            "line": samples.line.astype(float)}
    names = list(data)
    # the first row of every move of E alone: where the tool stands and E starts
    xyz_still = np.all(np.diff(samples.position, axis=0) == 0.0, axis=1)
    starts = np.flatnonzero(xyz_still & (np.diff(samples.extrude) != 0.0))
    starts = starts[np.r_[True, np.diff(starts) > 1]]
    assert len(starts) >= 3  # the first prime, the retract, the prime
    check = SetpointCheck(DEFAULT_MACHINE, names, {n: 0.0 for n in names})
    edges = [0, *[int(k) + 1 for k in starts], len(samples)]  # each such row ends a chunk
    for lo, hi in zip(edges, edges[1:]):
        check.add({n: v[lo:hi] for n, v in data.items()})
    findings = {f.quantity: f for f in check.result()}
    assert not [f.quantity for f in findings.values() if f.violated]
    assert findings["jerk column (e alone)"].largest == pytest.approx(DEFAULT_EXTRUDER.jerk)


@pytest.mark.parametrize("seed", range(int(os.environ.get("JOUNCE_EXTRUDER_BLENDS", "4"))))
def test_the_e_derivative_bounds_cover_a_dense_evaluation_of_random_blends(seed):
    from planner.blend import _line_controls
    from planner import rotary

    rng = np.random.default_rng(seed)
    for _ in range(25):
        turn = rng.uniform(0.01, 3.1)
        t_in, t_out = np.array([1.0, 0.0, 0.0]), np.array([np.cos(turn), np.sin(turn), 0.0])
        d = rng.uniform(0.001, 2.0)
        r_in, r_out = rng.uniform(-0.1, 0.1, 2)
        control = _line_controls(np.zeros(3), t_in, t_out, d)
        a = np.array([-1.0, -0.75, -0.5, -0.25, 0.0, 0.0, 0.0, 0.0]) * d
        b = np.array([0.0, 0.0, 0.0, 0.0, 0.25, 0.5, 0.75, 1.0]) * d
        extrude = 5.0 + r_in * a + r_out * b
        bounds = extrude_bounds(control, extrude)
        dense = rotary._BOUND_POINTS
        try:
            rotary._BOUND_POINTS, rotary._BOUND_MARGIN = 16385, 1.0
            rotary._bound_bases.cache_clear()
            exact = extrude_bounds(control, extrude)
        finally:
            rotary._BOUND_POINTS, rotary._BOUND_MARGIN = dense, 1.02
            rotary._bound_bases.cache_clear()
        assert all(x <= bound for x, bound in zip(exact, bounds)), (turn, d, r_in, r_out)


def test_e_limits_lower_the_caps_of_a_blend_and_hold_through_it():
    # E at 1 mm per mm along the polygon, E's acceleration and jerk far below the path's
    text = POLYGON.replace("E0.2", "E5").replace("E0.4", "E10").replace("E0.5", "E15") \
        .replace("E0.8", "E20")
    axis = AxisLimits(100.0, 100.0, 2000.0, 1e6)
    limits = Limits(extruder=axis)
    blocks = plan(_program(text).segments, limits, period=PERIOD).blocks
    blends = [s for b in blocks for s in b.path.segments if isinstance(s, Blend)]
    assert blends
    for blend in blends:
        free = Blend(blend.control, blend.corner, (blend._t_in, blend._t_out, blend._k_in,
                                                   blend._k_out), blend.pieces, blend.feed,
                     blend.line, shape=(blend.max_curvature, blend.max_curvature_rate,
                                        blend.max_third, blend.max_fourth)).caps(limits)
        held = blend.caps(limits)
        assert held.accel < free.accel and held.jerk <= free.jerk
    samples, _ = _samples(text, limits)
    assert_e_within(samples, axis, "smooth", text)
