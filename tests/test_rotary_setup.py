"""What programs are read against: the machine file's [setup] and subroutine files.

The ``[setup]`` table fills ``gcode.Settings`` (offsets and positions of all six axes, the
coordinate system, the tool table, the subroutine search path); a call of a subroutine a
program does not define reads ``<name>.ngc`` from that path or the program's folder, as
LinuxCNC does, and agrees with rs274 where it is installed.
"""

from __future__ import annotations

import json
import shutil

import pytest
from click.testing import CliRunner

import gcode
from cli.main import jounce
from planner.limits import MachineFileError, load_machine

SQUARE = """(square of side #1 at the current point)
o<square> sub
  #<s> = #1
  o101 repeat [2]
    G91 G1 X#<s> F600
    G1 Y#<s>
    G1 X-#<s>
    G1 Y-#<s>
  o101 endrepeat
  G90
o<square> endsub [#<s> * 4]
M2
"""
CIRCLE = "o<circle> sub\nG2 X30 Y0 I5 J0 F600\nG1 X0 Y0 A90\no<circle> endsub\n"
MAIN = "G21 G90\nG0 X10 Y10\no<square> call [5]\nG0 X[#<_value>] Y0\no<circle> call\nM2\n"


def _library(tmp_path):
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "square.ngc").write_text(SQUARE)
    (lib / "circle.ngc").write_text(CIRCLE)
    main = tmp_path / "main.ngc"
    main.write_text(MAIN)
    return main, lib


def test_a_subroutine_in_its_own_file_is_found_on_the_search_path(tmp_path):
    main, lib = _library(tmp_path)
    program = gcode.parse_file(main, gcode.Settings(subroutine_path=(str(lib),)))
    assert len(program.segments) == 12
    # the square twice (its lines 5-8), the rapid to X = the returned 4 * 5, the circle
    assert [s.line for s in program.segments[1:9]] == [5, 6, 7, 8] * 2
    assert program.segments[9].end.tolist() == [20.0, 0.0, 0.0]
    assert program.segments[10].kind == "arc" and program.segments[10].line == 2
    assert program.segments[11].rotary[1].tolist() == [90.0, 0.0, 0.0]
    assert gcode.rotary_axes(main, search_path=(str(lib),)) == "a"


def test_without_the_file_the_call_names_the_folders_searched(tmp_path):
    main, lib = _library(tmp_path)
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_file(main)
    d = caught.value.diagnostics[0]
    assert (d.code, d.line) == ("E503", 3)
    assert "square.ngc" in d.message and str(tmp_path) in d.message


def test_an_error_in_a_subroutine_file_names_that_file_and_its_line(tmp_path):
    main, lib = _library(tmp_path)
    (lib / "circle.ngc").write_text(CIRCLE.replace("G2 X30 Y0 I5", "G2 X10 Y0 I5"))
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_file(main, gcode.Settings(subroutine_path=(str(lib),)))
    d = caught.value.diagnostics[0]
    assert (d.file, d.line, d.code) == (str(lib / "circle.ngc"), 2, "E407")
    assert d.source == "G2 X10 Y0 I5 J0 F600"
    (lib / "circle.ngc").write_text(CIRCLE.replace("G1 X0 Y0", "G1 X Y0"))
    with pytest.raises(gcode.GCodeError) as caught:
        gcode.parse_file(main, gcode.Settings(subroutine_path=(str(lib),)))
    d = caught.value.diagnostics[0]
    assert (d.file, d.line, d.col, d.code) == (str(lib / "circle.ngc"), 3, 4, "E102")


@pytest.mark.skipif(shutil.which("rs274") is None, reason="rs274 (LinuxCNC) not installed")
def test_subroutine_files_beside_the_program_agree_with_rs274(tmp_path):
    from test_gcode_corpus import compare_with_canon, rs274_events

    main, lib = _library(tmp_path)
    for name in ("square.ngc", "circle.ngc"):
        (tmp_path / name).write_text((lib / name).read_text())
    events = rs274_events(main)
    assert sum(1 for e in events if e[0] != "mode") == 12
    assert compare_with_canon(gcode.parse_file(main), events) == []


def test_the_machine_files_subroutine_path_reaches_plan(tmp_path):
    main, lib = _library(tmp_path)
    machine = tmp_path / "m.toml"
    machine.write_text('[setup]\nsubroutine_path = ["lib"]\n')
    out = plan_with_machine(main, machine)
    assert out.read_text().splitlines()[0] == "t,x,y,z,a,feed,accel,jerk,snap,line"
def test_the_machine_files_setup_gives_offsets_positions_and_the_tool_table(tmp_path):
    (tmp_path / "tools.tbl").write_text("T1 P1 Z10 D6 ;ten\n")
    machine_file = tmp_path / "m.toml"
    machine_file.write_text('[setup]\ncoordinate_system = "G55"\n'
                            "g55 = [100, 50, -20, 90, 0, 0]\ng28 = [0, 0, 50]\n"
                            'tool_table = "tools.tbl"\ntool = 1\n')
    settings = load_machine(machine_file).settings
    assert settings.coordinate_system == 2 and settings.tool == 1
    assert settings.work_offsets[2] == (100.0, 50.0, -20.0, 90.0, 0.0, 0.0)
    assert settings.tool_table[1].offset == (0.0, 0.0, 10.0)
    program = tmp_path / "p.ngc"
    program.write_text("G43\nG0 X1 Y2 Z3 A0\nG28\nM2\n")
    result = CliRunner().invoke(jounce, ["segments", str(program), "--json", "--machine",
                                         str(machine_file)], catch_exceptions=False)
    first, _, home = json.loads(result.stdout)
    # program (1, 2, 3) + G55 (100, 50, -20) + tool 1's Z 10; A 0 + 90
    assert first["end"] == [101.0, 52.0, -7.0] and first["rotary"][1] == [90.0, 0.0, 0.0]
    assert home["end"] == [0.0, 0.0, 50.0] and home["rotary"][1] == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("text,code,message", [
    ('tool_table = "missing.tbl"', "E606", "cannot read the tool table"),
    ("g54 = [1, 2]", "E603", "'setup.g54' must be an array of 3 numbers"),
    ('coordinate_system = "G60"', "E603", "one of G54, G55"),
    ("offsets = 1", "E602", "unknown key 'offsets' in [setup]"),
])
def test_a_bad_setup_value_is_a_machine_file_error_at_its_key(tmp_path, text, code, message):
    path = tmp_path / "m.toml"
    path.write_text(f"[setup]\n{text}\n")
    with pytest.raises(MachineFileError) as caught:
        load_machine(path)
    error = caught.value
    assert (error.code, error.line, error.col) == (code, 2, 1)
    assert message in error.message


def plan_with_machine(program, machine):
    """``jounce plan PROGRAM -o PROGRAM.csv --machine MACHINE``, which must succeed: the CSV."""
    out = program.with_suffix(".csv")
    result = CliRunner().invoke(jounce, ["plan", str(program), "-o", str(out), "--machine",
                                         str(machine), "-q"], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return out


def test_the_rotary_axes_start_where_the_setup_puts_them(tmp_path):
    machine = tmp_path / "m.toml"
    machine.write_text("[setup]\nstart = [0, 0, 0, 10, 0, 0]\n")
    program = tmp_path / "p.ngc"
    program.write_text("G1 X10 F600\nG1 A20\nM2\n")
    out = plan_with_machine(program, machine)
    rows = [line.split(",") for line in out.read_text().splitlines()]
    assert rows[0][4] == "a" and rows[1][4] == "10" and rows[-1][4] == "20"


def test_a_subroutine_file_comes_before_a_definition_later_in_the_program(tmp_path):
    # rs274 runs sq.ngc's X111, not the program's own o<sq> further on
    (tmp_path / "sq.ngc").write_text("o<sq> sub\nG0 X111\no<sq> endsub\nM2\n")
    main = tmp_path / "main.ngc"
    main.write_text("G0 X1\no<sq> call\nG0 X2\nM2\no<sq> sub\nG0 X222\no<sq> endsub\n")
    assert [s.end[0] for s in gcode.parse_file(main).segments] == [1.0, 111.0, 2.0]


def test_jounce_machine_prints_the_setup_as_a_machine_file_that_reads_back(tmp_path):
    from cli.machine import render_toml
    from planner.limits import parse_machine

    path = tmp_path / "m.toml"
    path.write_text('[setup]\ncoordinate_system = "G59.3"\ng59_3 = [1, 2, 3, 4, 5, 6]\n'
                    'g30 = [0, 0, 25]\nsubroutine_path = ["subs"]\n[axis.a]\n'
                    "max_velocity = 90\n")
    machine = load_machine(path)
    again = parse_machine(render_toml(machine), str(path))
    assert again.settings == machine.settings
    assert again.settings.coordinate_system == 9
    assert again.settings.work_offsets[9] == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    assert again.settings.subroutine_path == (str(tmp_path / "subs"),)
    assert again.limits.rotary == machine.limits.rotary
