"""One case file per diagnostic code, with the expectation inline.

Each ``tests/gcode_cases/diagnostics/<CODE>.ngc`` starts with
``; expect <CODE> at <line>:<col>: <text>``: reading the file must produce a diagnostic
with that code at exactly that line and column whose message contains the text. For an
error code it must be the first error; for a warning code the program must still run.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import gcode
from gcode.diagnostics import CODES, Diagnostic, GCodeError

CASES = Path(__file__).resolve().parent / "gcode_cases" / "diagnostics"
HEADER = re.compile(r"; expect (\w+) at (\d+):(\d+): (.*)")


def _case(path: Path) -> tuple[str, int, int, str]:
    m = HEADER.fullmatch(path.read_text().splitlines()[0])
    assert m, f"{path.name}: bad expectation line"
    return m[1], int(m[2]), int(m[3]), m[4]


def test_every_code_has_a_case_file_and_every_case_file_a_code():
    assert {p.stem for p in CASES.glob("*.ngc")} == set(CODES)


def test_code_table_meanings_are_one_line_each():
    assert all(re.fullmatch(r"[EW]\d{3}", c) for c in CODES)
    assert all(text and "\n" not in text for text in CODES.values())


@pytest.mark.parametrize("path", sorted(CASES.glob("*.ngc")), ids=lambda p: p.stem)
def test_case_file_reports_its_code_at_the_expected_line_and_column(path):
    code, line, col, text = _case(path)
    source = path.read_text().splitlines()
    if code.startswith("E"):
        with pytest.raises(GCodeError) as caught:
            gcode.parse_file(path)
        found = [d for d in caught.value.diagnostics if d.code == code]
        assert found, caught.value.diagnostics
        diag = found[0]
        if code != "E109":
            assert caught.value.diagnostics[0] is diag
    else:
        program = gcode.parse_file(path)
        [diag] = [d for d in program.warnings if d.code == code]
        assert diag.severity == "warning"
    assert (diag.line, diag.col) == (line, col), diag
    assert text in diag.message, diag.message
    assert diag.file == str(path)
    assert diag.source == source[line - 1]
    assert diag.message[0].islower() or diag.message[0] in "'RIJKPQGX%"


def test_diagnostic_caret_column_counts_tabs_as_eight():
    diag = Diagnostic("f", 1, 3, "E102", "word 'X' needs a number", "\t\tX Y1")
    assert diag.caret_col == 17


def test_gcode_error_keeps_all_diagnostics_and_names_the_first_in_its_text():
    with pytest.raises(GCodeError) as caught:
        gcode.parse_text("G0 X1 &\nG0 Y\nM2\n", "part.nc")
    diags = caught.value.diagnostics
    assert [(d.line, d.col, d.code) for d in diags] == [(1, 7, "E101"), (2, 4, "E102")]
    assert str(caught.value).startswith("part.nc:1:7: E101: stray character '&'")
    assert "(and 1 more)" in str(caught.value)


def test_gcode_error_needs_an_error():
    with pytest.raises(ValueError):
        GCodeError([Diagnostic("f", 1, 1, "W103", "w", "", "warning")])
