"""``jounce info`` and ``jounce segments``: counts, times, lengths and geometry of a program."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from click.testing import CliRunner

from cli.main import EXIT_PROGRAM, jounce

SAMPLES = Path(__file__).resolve().parent.parent / "samples"
PAPER = ["--max-accel", "8", "--max-jerk", "40", "--max-snap", "400"]

# A square pocket corner: a rapid, a plunge, a line, a quarter arc, a dwell, a rapid.
PROGRAM = """G21 G90 G17
G0 X0 Y0 Z5
G1 Z-1 F300
G1 X20
G3 X30 Y10 I0 J10 F600
G4 P0.5
G0 Z5
M2
"""


def run(*args):
    return CliRunner().invoke(jounce, list(map(str, args)), catch_exceptions=False)


@pytest.fixture()
def program(tmp_path) -> Path:
    path = tmp_path / "corner.ngc"
    path.write_text(PROGRAM)
    return path


def test_info_json_counts_segments_by_type_and_measures_the_path(program):
    result = run("info", program, "--json")
    assert result.exit_code == 0
    [info] = json.loads(result.stdout)
    assert info["segments"] == {"rapid": 2, "line": 2, "arc": 1, "dwell": 1, "nurbs": 0}
    quarter = math.pi * 10 / 2
    assert info["path_length"]["feed"] == pytest.approx(6 + 20 + quarter, rel=1e-12)
    # rapids: (0,0,0) -> (0,0,5), then (30,10,-1) -> (30,10,5)
    assert info["path_length"]["rapid"] == pytest.approx(5 + 6, rel=1e-12)
    # the arc bulges to x = 30 at its end and stays within y 0..10
    assert info["bounding_box"] == {"min": [0.0, 0.0, -1.0], "max": [30.0, 10.0, 5.0]}
    assert info["dwell_time"] == 0.5 and info["family"] == "smooth"
    assert info["cycle_time"] == info["cycle_times"]["smooth"]
    assert sum(info["cases"].values()) == sum(info["case_groups"].values()) == info["blocks"] - 1


def test_info_orders_the_three_families_cycle_times_like_the_paper(tmp_path):
    result = run("info", SAMPLES / "paper_move_L1.ngc", "--json", *PAPER)
    [info] = json.loads(result.stdout)
    times = info["cycle_times"]
    # rest to rest, L = 1 mm (see test_cli_plan): 0.7071 s, 0.934 s, 1.0826 s
    assert times["trapezoid"] == pytest.approx(0.7071, abs=1e-3)
    assert times["scurve"] == pytest.approx(0.934, abs=2e-3)
    assert times["smooth"] == pytest.approx(1.0826, abs=2e-3)
    # 1 mm is too short to reach the acceleration limit: the paper's case 2
    assert info["case_groups"] == {"complete": 0, "paper-1": 0, "paper-2": 1, "paper-3": 0, "other": 0}


def test_info_prints_a_readable_summary_with_every_figure(program):
    result = run("info", program)
    assert result.exit_code == 0
    text = result.stdout
    assert "segments       6: 2 rapid, 2 line, 1 arc, 1 dwell\n" in text
    assert "bounding box   min 0.0000 0.0000 -1.0000  max 30.0000 10.0000 5.0000 mm\n" in text
    assert "families       smooth " in text and " scurve " in text and " trapezoid " in text
    assert "dwell          0.500 s\n" in text


def test_info_on_several_programs_reports_a_bad_one_and_goes_on(program, tmp_path):
    bad = tmp_path / "bad.ngc"
    bad.write_text("G1 X1\n")
    result = run("info", program, bad, "--json")
    assert result.exit_code == EXIT_PROGRAM
    assert [i["program"] for i in json.loads(result.stdout)] == [str(program)]
    assert f"{bad}:1:1: error[E305]" in result.stderr


def test_info_uses_the_machine_files_profile(program):
    result = run("info", program, "--json", "--machine", SAMPLES / "mill.toml", "--profile", "scurve")
    [info] = json.loads(result.stdout)
    assert info["family"] == "scurve" and info["cycle_time"] == info["cycle_times"]["scurve"]


def test_segments_json_lists_line_type_positions_center_length_and_feed(program):
    result = run("segments", program, "--json")
    assert result.exit_code == 0
    records = json.loads(result.stdout)
    assert [(r["line"], r["type"]) for r in records] == [
        (2, "rapid"), (3, "line"), (4, "line"), (5, "arc"), (6, "dwell"), (7, "rapid")]
    rapid, plunge, _, arc, dwell, _ = records
    assert rapid == {"line": 2, "type": "rapid", "start": [0, 0, 0], "end": [0, 0, 5],
                     "length": 5.0, "feed": None}
    assert plunge["feed"] == 5.0  # F300 mm/min
    assert arc["center"] == [20.0, 10.0, -1.0] and arc["feed"] == 10.0
    assert arc["length"] == pytest.approx(5 * math.pi, rel=1e-12)
    assert arc["plane"] == 17 and arc["sweep"] == pytest.approx(math.pi / 2) and arc["radius"] == 10
    assert dwell["seconds"] == 0.5 and dwell["start"] == dwell["end"] == [30, 10, -1]


def test_segments_prints_a_table_with_one_row_per_segment(program):
    lines = run("segments", program).stdout.splitlines()
    assert lines[0].split() == ["line", "type", "start", "x", "y", "z", "end", "x", "y", "z",
                                "center", "x", "y", "z", "length", "feed"]
    assert len(lines) == 7
    assert lines[4].split() == ["5", "arc", "20.0000", "0.0000", "-1.0000", "30.0000", "10.0000",
                                "-1.0000", "20.0000", "10.0000", "-1.0000", "15.7080", "10.0000"]
    assert lines[5].split()[-2:] == ["0.5", "s"]


def test_segments_of_a_bad_program_is_an_error_with_a_caret(tmp_path):
    bad = tmp_path / "bad.ngc"
    bad.write_text("G21\nG1 X Y10 F600\nM2\n")
    result = run("segments", bad)
    assert result.exit_code == EXIT_PROGRAM
    assert f"{bad}:2:4: error[E102]" in result.stderr and "   |    ^\n" in result.stderr
