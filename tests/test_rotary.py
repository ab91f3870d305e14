"""Rotary axes A, B, C end to end: interpreter, caps, junctions, sampling, outputs, check.

The sampled checks use forward differences of the rotary positions, as
``test_machine_axis_limits`` does for X, Y, Z: the n-th difference over h^n is a
B-spline-weighted average of the n-th derivative, so it never exceeds the derivative's
largest value; what shows above a limit is a real violation, up to float rounding.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

import gcode
from cli.main import EXIT_PROGRAM, jounce
from planner.blend import Blend
from planner.caps import KINK_SNAP_SHARE, segment_caps
from planner.junction import junction_feed
from planner.limits import AxisLimits, Limits
from planner.samples import Samples
from planner.trajectory import plan, sample

PERIOD = 1e-3
# A, B, C tighter than the path, and different from each other.
ROTARY = (AxisLimits(90, 500, 10000, 1e6), AxisLimits(60, 300, 5000, 4e5, rapid=80),
          AxisLimits(45, 250, 6000, 5e5))
LIMITS = Limits(rotary=ROTARY)
MACHINE_TOML = """
[axis.a]
max_velocity = 90
max_acceleration = 500
max_jerk = 10000
max_snap = 1e6
[axis.b]
max_velocity = 60
max_acceleration = 300
max_jerk = 5000
max_snap = 4e5
rapid_velocity = 80
[axis.c]
max_velocity = 45
max_acceleration = 250
max_jerk = 6000
max_snap = 5e5
"""

# Pure-rotary moves, lines and an arc that turn A, B, C, rapids, G91, a corner between
# rotary lines in G64, and plain XYZ moves in between.
PROGRAM = """G21 G90 G64
G0 X0 Y0 Z0 A0 B0 C0
G1 A90 F3600
G1 X10 A180 F1200
G1 Y10 A200
G1 X20
G2 X30 Y10 I5 J0 C120 F600
G0 A0 B30
G1 B60 C150 F2400
G91 G1 X-10 B-30
G90 G1 X0 Y0 A-45 F6000
M2
"""


def _samples(text: str = PROGRAM, limits: Limits = LIMITS, family: str = "smooth",
             **options) -> tuple[Samples, object]:
    program = gcode.parse_text(text)
    planned = plan(program.segments, limits, family, period=PERIOD, **options)
    return Samples.concat(list(sample(planned, PERIOD, rotary=np.zeros(3)))), program


def _noise(values: np.ndarray, order: int) -> float:
    return 2.0 ** order * 4 * np.finfo(float).eps * float(np.abs(values).max() + 1) \
        / PERIOD ** order


# -- interpreter ----------------------------------------------------------------------------
def _rotary_ends(text: str) -> list[list[float]]:
    return [s.rotary[1].tolist() for s in gcode.parse_text(text).segments
            if getattr(s, "rotary", None) is not None]


def test_rotary_words_are_degrees_whatever_g20_and_add_up_in_g91():
    assert _rotary_ends("G20 G0 X1 A10 B20 C30\nG91 G0 A5 C-5\nM2\n") == [
        [10.0, 20.0, 30.0], [15.0, 20.0, 25.0]]
    x = gcode.parse_text("G20 G0 X1 A10\nM2\n").segments[0].end[0]
    assert x == 25.4


def test_work_offsets_g92_and_g53_apply_to_the_rotary_axes_as_in_linuxcnc():
    # G10 L2: A origin 5; G92 A1 at machine 5 makes the offset -1; G53 ignores both.
    text = "G10 L2 P1 A5\nG0 A0\nG92 A1\nG0 A3\nG53 G0 A12\nG92.1\nG0 A0\nM2\n"
    assert [e[0] for e in _rotary_ends(text)] == [5.0, 7.0, 12.0, 5.0]


def test_settings_may_give_the_rotary_parts_of_offsets_and_positions():
    settings = gcode.Settings(work_offsets={1: (0, 0, 0, 10, 0, 0)},
                              g28_position=(0, 0, 0, 0, 45, 0))
    program = gcode.parse_text("G0 A1\nG28\nM2\n", settings=settings)
    assert program.segments[0].rotary[1].tolist() == [11.0, 0.0, 0.0]
    assert program.segments[-1].rotary[1].tolist() == [0.0, 45.0, 0.0]  # G28: machine


def test_rotary_position_parameters_are_program_coordinates():
    program = gcode.parse_text("G10 L2 P1 A5\nG0 A20 B3\n#1 = #5423\n#2 = #<_a>\n"
                               "#3 = #<_abs_a>\nG0 X[#1 + #2 * 10 + #3 * 100]\nM2\n")
    # program A 20 (machine 25 = 20 + origin 5), absolute 25: 20 + 200 + 2500
    assert program.segments[-1].end[0] == 2720.0


def test_a_pure_rotary_feed_is_degrees_per_minute_even_in_g20():
    line = gcode.parse_text("G20 G1 A90 F600\nM2\n").segments[0]
    assert line.pure_rotary and line.length == 90.0 and line.feed == 10.0  # deg/s
    mixed = gcode.parse_text("G20\nG1 X1 A90 F6\nM2\n").segments[0]
    assert not mixed.pure_rotary and mixed.length == 25.4 and mixed.feed == pytest.approx(2.54)


def test_inverse_time_covers_pure_rotary_and_mixed_moves():
    # G93: each move takes 1/F minutes, whatever its path parameter is.
    rotary, mixed = gcode.parse_text("G93 G1 A30 F2\nG1 X3 A60 F4\nM2\n").segments
    assert rotary.length / rotary.feed == pytest.approx(30.0)
    assert mixed.length / mixed.feed == pytest.approx(15.0)


def test_a_rotary_word_in_a_canned_cycle_is_an_error_naming_it():
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_text("G0 Z5\nG81 X1 Y1 Z-1 R2 A10 F100\nM2\n")
    d = caught.value.diagnostics[0]
    assert (d.code, d.line, d.col) == ("E314", 2, 18)
    assert "cannot put 'A10' in canned cycle 'G81'" in d.message


def test_rotary_words_out_of_range_are_an_error():
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_text("G0 X1 B[10 ** 12]\nM2\n")
    d = caught.value.diagnostics[0]
    assert (d.code, d.col) == ("E323", 7) and "degrees" in d.message


@pytest.mark.skipif(shutil.which("rs274") is None, reason="rs274 (LinuxCNC) not installed")
def test_offsets_homing_and_inverse_time_with_rotary_axes_agree_with_rs274(tmp_path):
    from test_gcode_corpus import compare_with_canon, rs274_events

    text = ("G21 G90 G94\nG0 X1 Y2 Z3 A10 B20 C30\nG28.1\nG0 X5 A50\nG28 A0\nG0 X2 A5\n"
            "G28\nG30.1\nG0 B90\nG30 B0\nG53 G0 A12\nG52 A3\nG0 A1\nG52 A0\nG92 B5\n"
            "G0 B6\nG92.2\nG0 B6\nG92.3\nG0 B6\nG92.1\nG55\nG10 L20 P2 A100\nG0 A0 X0\n"
            "G91 G0 A-10 C5\nG90\nG93 G1 X1 A20 F2\nG1 A40 F3\nG2 X2 Y2 R1 C60 F4\n"
            "G94 G20 G1 A50 F10\nG1 X2 A60\nG21\nG0 Y0\nM2\n")
    path = tmp_path / "rotary.ngc"
    path.write_text(text)
    events = rs274_events(path)
    assert sum(1 for e in events if e[0] != "mode") == 23
    assert compare_with_canon(gcode.parse_file(path), events) == []


# -- caps and junctions ---------------------------------------------------------------------
def test_a_line_that_turns_a_gets_as_limits_divided_by_its_rate():
    # X10 A90: 9 degrees per mm, so A's 90 deg/s allows 10 mm/s, 500 deg/s^2 55.6 mm/s^2 ...
    line = gcode.parse_text("G1 X10 A90 F6000\nM2\n").segments[0]
    caps = segment_caps(line, LIMITS)
    assert caps.feed == pytest.approx(10.0, rel=1e-15)
    assert caps.accel == pytest.approx(500 / 9, rel=1e-15)
    assert caps.jerk == pytest.approx(10000 / 9, rel=1e-15)
    assert caps.snap == pytest.approx(1e6 / 9, rel=1e-15)


def test_a_pure_rotary_rapid_uses_the_rotary_rapid_velocity_and_the_path_limits():
    # B turns 30, A 40: direction (0.8, 0.6); A allows 90 / 0.8, B's rapid 80 / 0.6
    line = gcode.parse_text("G0 A40 B30\nM2\n").segments[0]
    caps = segment_caps(line, LIMITS)
    assert line.length == 50.0
    assert caps.feed == pytest.approx(min(90 / 0.8, 80 / 0.6, LIMITS.rapid), rel=1e-15)
    assert caps.accel == pytest.approx(min(500 / 0.8, 300 / 0.6, LIMITS.accel), rel=1e-15)


def test_a_junction_where_a_limited_rotary_rate_steps_stops():
    first, second = gcode.parse_text("G1 X10 A90 F600\nG1 X20 A90\nM2\n").segments
    # A's rate steps by 9 deg/mm: its velocity would step by 9 v within one period, on
    # top of a profile jerk that may be at A's limit there (planner.rotary): stop.
    assert junction_feed(first, second, LIMITS, PERIOD) == 0.0
    # Without rotary limits the collinear XYZ junction does not limit the feed at all,
    # nor does a rate that stays the same (tangent X, A moves).
    assert junction_feed(first, second, Limits(), PERIOD) == math.inf
    third, fourth = gcode.parse_text("G1 X1 A100 F600\nG1 X2 A200 F1200\nM2\n").segments
    assert junction_feed(third, fourth, LIMITS, PERIOD) == math.inf


def test_corpus_five_axis_cam_keeps_every_rotary_axis_within_its_jerk_limit():
    # boat-xyzac.ngc's lines 1175-1183 (G93, A and C): at 1180 -> 1181 C's rate steps from
    # -31.7 to -37.6 deg/mm; with half the jerk limit given to that kick the sampled C jerk
    # was 6900 deg/s^3 (planner.rotary).
    text = ("G21 G90 G0 X35.578 Y7.643 Z-5.332 A-18.762 C234.62\nG93\n"
            "G1 X35.441 Y7.912 Z-5.349 A-18.876 C232.118 F314.369\n"
            "X35.315 Y8.13 Z-5.363 A-18.985 C229.523 F312.7383\n"
            "X35.093 Y8.442 Z-5.38 A-19.179 C224.079 F154.7611\n"
            "X34.914 Y8.626 Z-5.387 A-19.33 C218.477 F156.3022\n"
            "X34.758 Y8.749 Z-5.39 A-19.436 C212.174 F142.696\n"
            "X34.631 Y8.823 Z-5.396 A-19.473 C206.645 F164.8108\n"
            "X34.528 Y8.87 A-19.464 C202.386 F214.7329\nM2\n")
    rotary = (AxisLimits(90, 500, 10000, 1e6), AxisLimits(), AxisLimits(45, 300, 5000))
    samples, _ = _samples(text, Limits(rotary=rotary))
    jerk = np.abs(np.diff(samples.rotary, n=3, axis=0)).max(axis=0) / PERIOD ** 3
    assert jerk[2] <= 5000 * (1 + 1e-9) + _noise(samples.rotary, 3)
    assert jerk[0] <= 10000 * (1 + 1e-9) + _noise(samples.rotary, 3)


def test_between_pure_rotary_moves_a_turn_in_abc_counts_against_the_path_limits():
    first, second = gcode.parse_text("G1 A90 F600\nG1 B90\nM2\n").segments
    turn = math.sqrt(2.0)
    v = junction_feed(first, second, Limits(), PERIOD)
    # the velocity kick v turn / T within half the acceleration limit, the jerk kick
    # v turn / T^2 within half the jerk limit, the snap kick 2 v turn / T^3 within
    # KINK_SNAP_SHARE of the snap limit (``junction``)
    lim = Limits()
    assert v == pytest.approx(min(0.5 * lim.jerk * PERIOD ** 2, 0.5 * lim.accel * PERIOD,
                                  KINK_SNAP_SHARE * lim.snap * PERIOD ** 3 / 2) / turn,
                              rel=1e-12)


def test_corners_are_not_blended_where_a_rotary_axis_turns():
    # a corner of 10 degrees at 100 mm/s between 50 mm lines (on 10 mm ones stopping is as
    # fast and the blend is declined), the first line turning A in the second program
    corner = "G64 P0.1\nG1 X50 F6000\nG1 X99.240387650610 Y8.682408883347\nM2\n"
    turning = "G64 P0.1\nG1 X50 A10 F6000\nG1 X99.240387650610 Y8.682408883347\nM2\n"

    def blends(text):
        planned = plan(gcode.parse_text(text).segments, LIMITS, period=PERIOD)
        return sum(isinstance(s, Blend) for b in planned.blocks for s in b.segments)

    assert blends(corner) == 1
    assert blends(turning) == 0


# -- sampled motion -------------------------------------------------------------------------
@pytest.mark.parametrize("family", ["smooth", "scurve", "trapezoid"])
def test_every_sampled_rotary_axis_stays_within_its_limits(family):
    samples, _ = _samples(family=family)
    assert_rotary_within(samples, ROTARY, family, "")


def assert_rotary_within(samples, rotary, family: str, text: str) -> None:
    """Every rotary axis' sampled velocity, acceleration and (but for the trapezoid) jerk,
    from differences of its angles, within that axis' limits."""
    top = 2 if family == "trapezoid" else 3
    names = ("velocity", "acceleration", "jerk")
    for i, axis in enumerate(rotary):
        angles = samples.rotary[:, i]
        for order in range(1, top + 1):
            largest = float(np.abs(np.diff(angles, n=order)).max()) / PERIOD ** order
            limit = getattr(axis, names[order - 1])
            assert largest <= limit * (1 + 1e-9) + _noise(angles, order), \
                (text, family, "abc"[i], names[order - 1], largest, limit)


def test_the_rotary_limits_are_reached_where_they_bind():
    samples, _ = _samples()
    velocity = np.abs(np.diff(samples.rotary, axis=0)).max(axis=0) / PERIOD
    assert velocity[0] == pytest.approx(90.0, rel=1e-6)  # A90 at 3600 deg/min is capped
    assert velocity[2] == pytest.approx(45.0, rel=1e-6)  # C150 at 2400 deg/min likewise


def test_sampled_rotary_positions_end_exactly_where_the_program_puts_them():
    samples, program = _samples()
    turning = [s for s in program.segments if getattr(s, "rotary", None) is not None]
    assert samples.rotary[-1].tolist() == turning[-1].rotary[1].tolist() == [-45.0, 30.0, 150.0]
    assert samples.position[-1].tolist() == [0.0, 0.0, 0.0]


def test_rotary_positions_follow_the_path_parameter_of_a_mixed_move():
    # X10 A90: A = 9 x at every sample, whatever the profile does in time.
    samples, _ = _samples("G1 X10 A90 F600\nM2\n")
    assert np.allclose(samples.rotary[:, 0], 9.0 * samples.position[:, 0], rtol=0, atol=1e-9)


def test_a_pure_rotary_moves_duration_comes_from_its_axis_limits():
    # A360, complete smooth profile within A's limits (V 90, A 500, J 1e4, S 1e6; the path
    # limits are looser): T = L/V + V/A + A/J + J/S = 4 + 0.18 + 0.05 + 0.01 s. From rest to
    # rest the move keeps no snap for junctions (``planner.caps.rest_snap``).
    planned = plan(gcode.parse_text("G1 A360 F60000\nM2\n").segments, LIMITS, period=PERIOD)
    assert planned.duration == pytest.approx(4.24, rel=1e-9)
    assert planned.blocks[0].profile.case == "complete"


def test_a_dwell_and_xyz_moves_hold_the_rotary_axes():
    samples, _ = _samples("G0 A30\nG4 P0.5\nG1 X10 F600\nM2\n")
    after = samples.t > 1.0
    assert np.all(samples.rotary[after] == [30.0, 0.0, 0.0])


# -- outputs ----------------------------------------------------------------------------------
def run(*args):
    return CliRunner().invoke(jounce, list(map(str, args)), catch_exceptions=False)


@pytest.fixture(scope="module")
def machine_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("rotary") / "rotary.toml"
    path.write_text(MACHINE_TOML)
    return path


def test_setpoint_files_have_columns_for_the_rotary_axes_the_program_uses(tmp_path,
                                                                         machine_file):
    program = tmp_path / "ac.ngc"
    program.write_text("(a comment with b in it)\nG1 X10 A90 F600\nG1 C20\nM2\n")
    assert run("plan", program, "-o", tmp_path / "ac.csv", "--machine", machine_file,
               "-q").exit_code == 0
    header = (tmp_path / "ac.csv").read_text().splitlines()[0]
    assert header == "t,x,y,z,a,c,feed,accel,jerk,snap,line"
    assert run("plan", program, "-o", tmp_path / "ac.parquet", "--machine", machine_file,
               "-q").exit_code == 0
    table = pq.read_table(tmp_path / "ac.parquet")
    assert table.schema.names == header.split(",")
    assert table.column("a").to_numpy()[-1] == 90.0 and table.column("c").to_numpy()[-1] == 20.0
    plain = tmp_path / "plain.ngc"
    plain.write_text("G1 X10 F600\nM2\n")
    assert run("plan", plain, "-o", tmp_path / "plain.csv", "-q").exit_code == 0
    assert (tmp_path / "plain.csv").read_text().splitlines()[0] == \
        "t,x,y,z,feed,accel,jerk,snap,line"


def test_check_verifies_the_rotary_columns_against_their_limits(tmp_path, machine_file):
    program = tmp_path / "r.ngc"
    program.write_text(PROGRAM)
    out = tmp_path / "r.csv"
    assert run("plan", program, "-o", out, "--machine", machine_file, "-q").exit_code == 0
    result = run("check", out, "--machine", machine_file, "--json")
    assert result.exit_code == 0, result.stdout
    found = {f["quantity"]: f for f in json.loads(result.stdout)["findings"]}
    assert found["a velocity"]["largest"] == pytest.approx(90.0, rel=1e-6)
    assert found["c jerk"]["limit"] == 6000.0 and found["c jerk"]["unit"] == "deg/s^3"
    assert not found["feed column vs positions"]["violated"]
    # The same file against a slower A is caught, named and located.
    slower = tmp_path / "slow.toml"
    slower.write_text(MACHINE_TOML.replace("max_velocity = 90", "max_velocity = 80"))
    result = run("check", out, "--machine", slower)
    assert result.exit_code == EXIT_PROGRAM
    assert "a velocity" in result.stdout and "VIOLATION" in result.stdout


def test_the_recording_plots_the_rotary_axes_it_uses(tmp_path, machine_file):
    pytest.importorskip("rerun")
    from test_rerun_recording import column

    program = tmp_path / "r.ngc"
    program.write_text("G1 X10 A90 F600\nG1 C20\nM2\n")
    out, rrd = tmp_path / "r.csv", tmp_path / "r.rrd"
    assert run("plan", program, "-o", out, "--rrd", rrd, "--machine", machine_file,
               "-q").exit_code == 0
    _, values = column(rrd, "/rotary", "Scalars:scalars")
    _, names = column(rrd, "/rotary", "SeriesLines:names", static=True)
    assert names == [["a", "c"]]
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert np.allclose(np.array(values), rows[:, [4, 5]], rtol=0, atol=1e-9)


def test_rotary_axes_scan_reads_words_not_comments_and_follows_subroutine_files(tmp_path):
    assert gcode.rotary_axes(text="(abc)\nG0 X1 ; a b c\nM2\n") == ""
    assert gcode.rotary_axes(text="G0 C[1 + 2]\nG0 B#1\nM2\n") == "bc"
    (tmp_path / "turn.ngc").write_text("o<turn> sub\nG0 A#1\no<turn> endsub\nM2\n")
    main = tmp_path / "main.ngc"
    main.write_text("o<turn> call [5]\nM2\n")
    assert gcode.rotary_axes(main) == "a"


# -- seeded random programs -------------------------------------------------------------------
RANDOM_PROGRAMS = int(__import__("os").environ.get("JOUNCE_ROTARY_CASES", "24"))


def _random_program(rng: np.random.Generator) -> str:
    lines = ["G21 G90 G17 " + rng.choice(["G64", "G64 P0.05", "G61"])]
    x = y = 0.0
    for _ in range(int(rng.integers(3, 9))):
        kind = rng.choice(["mixed", "rotary", "xyz", "arc", "rapid"])
        words = []
        if kind in ("mixed", "xyz", "rapid"):
            x, y = (float(v) for v in rng.uniform(-20, 20, 2).round(3))
            words += [f"X{x}", f"Y{y}"]
        if kind in ("mixed", "rotary", "rapid", "arc"):
            for letter in rng.choice(["A", "B", "C", "AB", "AC", "ABC"]):
                words.append(f"{letter}{rng.uniform(-360, 360):.3f}")
        if kind == "arc":
            r = float(rng.uniform(1, 5))
            lines.append(f"G2 X{x + 2 * r:.6f} Y{y} I{r:.6f} J0 {' '.join(words)} "
                         f"F{rng.uniform(100, 3000):.0f}")
            x += round(2 * r, 6)
            continue
        code = "G0" if kind == "rapid" else "G1"
        feed = "" if kind == "rapid" else f" F{rng.uniform(100, 20000):.0f}"
        lines.append(f"{code} {' '.join(words)}{feed}")
    return "\n".join(lines) + "\nM2\n"


@pytest.mark.parametrize("seed", range(RANDOM_PROGRAMS))
def test_random_rotary_programs_keep_every_axis_within_its_limits_and_end_exactly(seed):
    rng = np.random.default_rng(seed)
    text = _random_program(rng)
    rotary = tuple(AxisLimits(*rng.uniform([20, 100, 2000, 1e5], [200, 2000, 40000, 2e6]))
                   for _ in range(3))
    limits = Limits(rotary=rotary)
    family = rng.choice(["smooth", "scurve", "trapezoid"])
    samples, program = _samples(text, limits, family)
    assert_rotary_within(samples, rotary, family, text)
    turning = [s for s in program.segments if getattr(s, "rotary", None) is not None]
    end = turning[-1].rotary[1].tolist() if turning else [0.0, 0.0, 0.0]
    assert samples.rotary[-1].tolist() == end, text
    assert samples.position[-1].tolist() == program.segments[-1].end.tolist(), text


def test_the_scan_for_axis_letters_finds_the_lines_a_search_per_line_finds(tmp_path,
                                                                           monkeypatch):
    import random

    from gcode import axes
    from gcode.source import FileLines, TextLines

    rng = random.Random(3)
    alphabet = "GXYZabcABCeE (;)\n\r\n 0123456789.-"
    for _ in range(2000):
        text = "".join(rng.choice(alphabet) for _ in range(rng.randint(0, 80)))
        for pattern in (axes._CANDIDATE, axes._CANDIDATE_E):
            want = [(n, t) for n, t in enumerate(TextLines(text), 1) if pattern.search(t)]
            assert list(axes._candidate_lines(TextLines(text), pattern)) == want
    # a file read in chunks of 64 bytes: the numbers go on across them
    monkeypatch.setattr(FileLines, "CHUNK", 64)
    program = tmp_path / "long.ngc"
    lines = [f"G1 X{i} Y{i}" if i % 7 else f"G1 X{i} A{i} (tilt b)" for i in range(1, 400)]
    program.write_text("\n".join(lines) + "\nG1 C5\n")
    found = list(axes._candidate_lines(FileLines(program), axes._CANDIDATE))
    assert found == [(i, lines[i - 1]) for i in range(7, 400, 7)] + [(400, "G1 C5")]
    assert gcode.rotary_axes(program) == "ac"
