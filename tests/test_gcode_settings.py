"""Settings: offsets, stored positions and tool tables the program is read against.

Each expected point is derived in the comment next to it: machine = program * unit +
work offset + G92 offset + tool offset.
"""

from __future__ import annotations

import numpy as np
import pytest

import gcode
from gcode.segments import Line


def ends(text: str, **kwargs) -> list[list[float]]:
    program = gcode.parse_text(text, "t.ngc", gcode.Settings(**kwargs))
    return [list(map(float, s.end)) for s in program.segments if isinstance(s, Line)]


def test_work_offsets_from_settings_move_the_program_origin():
    # G55 origin (100, 50, -20): X1 Y2 Z3 is at (101, 52, -17).
    assert ends("G55 G0 X1 Y2 Z3\nM2\n", work_offsets={2: (100, 50, -20)}) == [[101, 52, -17]]


def test_the_starting_coordinate_system_and_g92_offset_come_from_settings():
    # G56 (3) origin (10, 0, 0) plus G92 offset (1, 1, 1): X0 Y0 Z0 is at (11, 1, 1).
    assert ends("G0 X0 Y0 Z0\nM2\n", work_offsets={3: (10, 0, 0)}, coordinate_system=3,
                g92_offset=(1, 1, 1)) == [[11, 1, 1]]


def test_g28_and_g30_go_to_the_positions_in_settings_through_the_intermediate_point():
    # G28 Z5: first to Z5 (program), then Z to the stored Z 40, X and Y staying.
    assert ends("G0 X1 Y2\nG28 Z5\nG30\nM2\n", g28_position=(0, 0, 40),
                g30_position=(-5, -6, 7)) == [[1, 2, 0], [1, 2, 5], [1, 2, 40], [1, 2, 40],
                                              [-5, -6, 7]]


def test_the_program_starts_where_settings_say_the_machine_is():
    program = gcode.parse_text("G91 G0 X1\nM2\n", settings=gcode.Settings(start=(5, 5, 5)))
    assert list(program.segments[0].start) == [5, 5, 5]
    assert list(program.segments[0].end) == [6, 5, 5]


def test_tool_length_offsets_come_from_the_tool_table(tmp_path):
    table = tmp_path / "tools.tbl"
    table.write_text("T1 P1 Z1.5 D0.25 ;quarter inch end mill\nT2 P2 X0.1 Z-2 D0.5\n\n")
    tools = gcode.read_tool_table(table, units="inch")
    assert tools[1].offset == (0.0, 0.0, pytest.approx(38.1)) and tools[1].diameter == \
        pytest.approx(6.35) and tools[1].comment == "quarter inch end mill"
    # T1 M6 G43: Z0 is at machine Z 38.1; G43 H2 then X offset 2.54, Z -50.8.
    assert ends("T1 M6 G43\nG0 Z0\nG43 H2\nG0 X0 Z0\nG49\nG0 Z0\nM2\n",
                tool_table=tools) == [[0, 0, pytest.approx(38.1)],
                                      [pytest.approx(2.54), 0, pytest.approx(-50.8)],
                                      [pytest.approx(2.54), 0, 0]]


def test_a_tool_table_in_the_wrong_format_names_the_line(tmp_path):
    table = tmp_path / "bad.tbl"
    table.write_text("T1 P1 Z1\nthis is not a tool\n")
    with pytest.raises(ValueError, match=r"bad.tbl:2: not a tool table entry"):
        gcode.read_tool_table(table)


def test_g43_without_a_tool_table_uses_zero_and_warns_once():
    program = gcode.parse_text("T3 M6 G43\nG0 Z1\nG43 H3\nG0 Z2\nM2\n")
    assert [list(s.end) for s in program.segments] == [[0, 0, 1], [0, 0, 2]]
    assert [w.code for w in program.warnings] == ["W105"]
    assert "tool 3" in program.warnings[0].message


def test_g43_with_a_tool_missing_from_the_table_warns():
    program = gcode.parse_text("G43 H7\nG0 Z1\nM2\n", settings=gcode.Settings(
        tool_table={1: gcode.ToolEntry(1, (0, 0, 5))}))
    assert [w.code for w in program.warnings] == ["W105"]
    assert "not in the tool table" in program.warnings[0].message


def test_g10_l1_writes_the_runs_own_copy_of_the_tool_table():
    tools = {1: gcode.ToolEntry(1, (0, 0, 5))}
    # G10 L1 P1 Z7 then G43 H1: Z0 at 7; the settings' table is unchanged.
    assert ends("G10 L1 P1 Z7\nG43 H1\nG0 Z0\nM2\n", tool_table=tools) == [[0, 0, 7]]
    assert tools[1].offset == (0, 0, 5)


def test_settings_are_validated_and_immutable():
    with pytest.raises(ValueError):
        gcode.Settings(coordinate_system=10)
    with pytest.raises(ValueError):
        gcode.Settings(work_offsets={0: (1, 2, 3)})
    settings = gcode.Settings(work_offsets={1: (1, 2, 3)})
    with pytest.raises(TypeError):
        settings.work_offsets[1] = (0, 0, 0)
    with pytest.raises(AttributeError):
        settings.tool = 3


def test_offsets_read_back_through_the_system_parameters():
    # #5221-#5223 hold the G54 origin in mm; #5420-#5422 the point in program units: after
    # G20, X#5420 names the current X in inches, so the machine stays at 20. (On the G20
    # line itself #5420 would still be read in mm, as LinuxCNC reads a line before it
    # runs it.)
    program = gcode.parse_text(
        "G10 L2 P1 X10 Y20 Z30\nG54 G0 X1 Y2 Z3\nG0 X#5221 Y#5420 Z[#5422 + #<_z>]\n"
        "G20\nG0 X#5420\nM2\n")
    assert [list(s.end) for s in program.segments] == [
        [11, 22, 33], [20, 21, 36], [pytest.approx(20), 21, 36]]


def test_the_streaming_reader_takes_settings_too(tmp_path):
    path = tmp_path / "p.ngc"
    path.write_text("G55 G0 X1\nM2\n")
    reader = gcode.open_program(path, gcode.Settings(work_offsets={2: (5, 0, 0)}))
    assert [list(s.end) for s in reader.segments()] == [[6, 0, 0]]
    assert np.isclose(gcode.parse_file(path, gcode.Settings(work_offsets={2: (5, 0, 0)})
                                       ).segments[0].end[0], 6)
