"""``jounce check``: clean setpoints pass; corrupted ones are caught, with where."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from cli.check import _decimals
from cli.main import EXIT_IO, EXIT_PROGRAM, jounce

SAMPLES = Path(__file__).resolve().parent.parent / "samples"


def run(*args):
    return CliRunner().invoke(jounce, list(map(str, args)), catch_exceptions=False)


def findings(result) -> dict[str, dict]:
    return {f["quantity"]: f for f in json.loads(result.stdout)["findings"]}


@pytest.fixture(scope="module")
def part_csv(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("check") / "part.csv"
    assert run("plan", SAMPLES / "part.ngc", "-o", out).exit_code == 0
    return out


def _rewrite(src: Path, dst: Path, edit) -> Path:
    lines = src.read_text().splitlines(keepends=True)
    dst.write_text("".join(edit(lines)))
    return dst


def test_setpoints_from_plan_pass_the_check_with_the_same_limits(part_csv):
    result = run("check", part_csv)
    assert result.exit_code == 0, result.stdout
    assert result.stdout.splitlines()[-1] == "result: ok, every checked quantity within its limit"
    f = findings(run("check", part_csv, "--json"))
    # part.ngc reaches the default path limits: the check measures them from the positions
    assert f["path acceleration"]["largest"] == pytest.approx(1000, rel=1e-4)
    assert 0.99 * 30000 <= f["jerk column"]["largest"] <= 30000 * (1 + 1e-9)
    assert f["time step deviation"]["largest"] < 1e-12


def test_a_position_moved_by_a_hundredth_of_a_millimetre_is_caught_at_its_row(part_csv, tmp_path):
    row = 5000  # 0-based data row: the file's line row + 2 (1-based), after the header
    def edit(lines):
        cells = lines[row + 1].split(",")
        cells[1] = f"{float(cells[1]) + 0.01:.10f}"
        lines[row + 1] = ",".join(cells)
        return lines

    bad = _rewrite(part_csv, tmp_path / "bad.csv", edit)
    result = run("check", bad)
    assert result.exit_code == EXIT_PROGRAM
    assert "VIOLATION" in result.stdout and "result: " in result.stdout
    f = findings(run("check", bad, "--json"))
    jerk = f["path jerk"]
    # reported rows are 1-based and name the first row a difference spans
    assert jerk["violated"] and jerk["row"] in (row - 2, row - 1, row, row + 1)
    # a 0.01 mm step seen by the third difference: 3 * 0.01 / h^3 = 3e7 mm/s^3
    assert jerk["largest"] == pytest.approx(3e7, rel=0.01)
    assert f["feed column vs positions"]["violated"]


def test_a_missing_row_breaks_the_time_grid(part_csv, tmp_path):
    bad = _rewrite(part_csv, tmp_path / "gap.csv", lambda lines: lines[:2000] + lines[2001:])
    f = findings(run("check", bad, "--json"))
    assert f["time step deviation"]["violated"]
    assert f["time step deviation"]["largest"] == pytest.approx(0.001, rel=1e-6)
    assert f["time step deviation"]["row"] == 1999  # the step from data row 1999 to the next


def test_a_nan_is_reported_as_a_violation(part_csv, tmp_path):
    def edit(lines):
        cells = lines[100].split(",")
        cells[5] = "nan"
        lines[100] = ",".join(cells)
        return lines

    result = run("check", _rewrite(part_csv, tmp_path / "nan.csv", edit))
    assert result.exit_code == EXIT_PROGRAM and "non-finite accel" in result.stdout


def test_the_machine_files_axis_limits_are_checked_per_axis(part_csv):
    result = run("check", part_csv, "--machine", SAMPLES / "mill.toml", "--json")
    assert result.exit_code == EXIT_PROGRAM  # planned without the machine file
    f = findings(result)
    assert f["z acceleration"]["limit"] == 500 and f["z acceleration"]["violated"]
    assert f["z acceleration"]["largest"] == pytest.approx(1000, rel=1e-4)
    assert f["x velocity"]["limit"] == 200 and not f["x velocity"]["violated"]


def test_setpoints_planned_with_exact_stops_pass_the_per_axis_check(tmp_path):
    # exact stop at every block: the per-axis caps alone decide (junction feeds aside)
    src = tmp_path / "stops.ngc"
    src.write_text("G21 G90 G61\nG0 Z5\nG1 X30 Y20 Z-2 F6000\nG2 X50 Y20 I10 F3000\n"
                   "G18 G3 X30 Z-2 I-10 K0\nG0 Z5\nM2\n")
    out = tmp_path / "stops.parquet"
    assert run("plan", src, "-o", out, "--machine", SAMPLES / "mill.toml").exit_code == 0
    result = run("check", out, "--machine", SAMPLES / "mill.toml", "--json")
    f = findings(result)
    assert result.exit_code == 0, [q for q, v in f.items() if v["violated"]]
    assert max(f[f"{a} jerk"]["largest"] / f[f"{a} jerk"]["limit"] for a in "xyz") > 0.99


def test_the_trapezoid_family_has_no_jerk_limit_to_check(tmp_path):
    out = tmp_path / "t.csv"
    assert run("plan", SAMPLES / "paper_move_L1.ngc", "-o", out, "--profile", "trapezoid").exit_code == 0
    result = run("check", out, "--profile", "trapezoid", "--json")
    f = findings(result)
    assert result.exit_code == 0
    assert f["path jerk"]["limit"] is None and f["path acceleration"]["limit"] == 1000
    # the smooth family's check flags the trapezoid's jerk steps
    assert run("check", out).exit_code == EXIT_PROGRAM


def test_a_file_from_another_tool_with_only_t_x_y_z_and_3_decimals_is_checked(tmp_path):
    # x = 10 sin(t) for 2 s at 1 kHz, written with 3 decimals: v <= 10, a <= 10, j <= 10
    t = np.arange(2001) * 1e-3
    text = "t,x,y,z\n" + "".join(f"{ti:.3f},{10 * math.sin(ti):.3f},0,0\n" for ti in t)
    (tmp_path / "other.csv").write_text(text)
    result = run("check", tmp_path / "other.csv", "--json")
    f = findings(result)
    assert result.exit_code == 0
    assert f["x velocity"]["largest"] == pytest.approx(10, abs=1.0)
    # rounding to 1e-3 mm allows 4e-3 / h^3 = 4e6 mm/s^3 of third-difference noise
    assert f["x jerk"]["allowance"] == pytest.approx(4e6, rel=1e-6)
    assert "feed column" not in f


def test_a_parquet_file_is_checked_like_a_csv(tmp_path):
    n = 1001
    t = np.arange(n) * 1e-3
    x = 0.5 * 100 * t**2  # constant acceleration 100 mm/s^2
    pq.write_table(pa.table({"t": t, "x": x, "y": np.zeros(n), "z": np.zeros(n)}), tmp_path / "a.parquet")
    f = findings(run("check", tmp_path / "a.parquet", "--json", "--max-accel", "99"))
    assert f["x acceleration"]["limit"] is None
    assert f["path acceleration"]["violated"] and f["path acceleration"]["largest"] == pytest.approx(100)


def test_a_file_without_the_time_and_position_columns_is_an_input_error(tmp_path):
    (tmp_path / "x.csv").write_text("a,b\n1,2\n3,4\n")
    result = run("check", tmp_path / "x.csv")
    assert result.exit_code == EXIT_IO
    assert "no columns t, x, y, z" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.parametrize("cell,places", [("1.250", 3), ("7", 0), ("-5.643e-7", 10),
                                         ("1.2345E-06", 10), ("3e2", 0), ("0.1234567891", 10)])
def test_decimal_places_are_read_from_plain_and_exponent_notation(cell, places):
    assert _decimals(cell) == places


def test_the_path_snap_is_held_against_the_embedded_default_limit(part_csv, tmp_path):
    f = findings(run("check", part_csv, "--json"))
    # jounce's own plan keeps the resultant snap within S (planner.junction, planner.caps)
    assert f["path snap"]["limit"] == 1e6 and not f["path snap"]["violated"]
    assert f["path snap"]["largest"] > 0.99e6
    # no machine file: no axis limits, as for the acceleration and jerk
    assert f["x snap"]["limit"] is None and f["x acceleration"]["limit"] is None
    row = 5000

    def edit(lines):
        cells = lines[row + 1].split(",")
        cells[2] = f"{float(cells[2]) + 1e-6:.10f}"
        lines[row + 1] = ",".join(cells)
        return lines

    f = findings(run("check", _rewrite(part_csv, tmp_path / "snap.csv", edit), "--json"))
    # a 1e-6 mm step seen by the fourth difference: 6e-6 / h^4 = 6e6 mm/s^4
    assert f["path snap"]["violated"]
    assert f["path snap"]["largest"] == pytest.approx(6e6, rel=0.2)
    assert not f["path acceleration"]["violated"]
    # the family that does not limit the snap does not hold it
    assert run("check", part_csv, "--profile", "scurve", "--json").exit_code == 0


def _reversal_csv(path: Path, bump: float = 0.0) -> Path:
    """A trapezoid stop at a reversal half-way between two samples: x = -A/2 (t - ts)^2,
    feed A |t - ts|, tangential acceleration -A then +A, A = 1000, h = 1 ms, ts = 2.5 h.
    The feed of rows 2 and 3 is A h / 2 each while the positions there are equal."""
    A, h, ts = 1000.0, 1e-3, 2.5e-3
    rows = ["t,x,y,z,feed,accel"]
    for k in range(7):
        t = k * h
        feed = A * abs(t - ts) + (bump if k == 3 else 0.0)
        rows.append(f"{t:.12f},{-0.5 * A * (t - ts) ** 2:.12f},0,0,{feed:.12f},"
                    f"{-A if t < ts else A:.12f}")
    path.write_text("\n".join(rows) + "\n")
    return path


def test_a_trapezoid_stop_at_a_corner_between_samples_is_within_the_feed_allowance(tmp_path):
    # mean feed A h / 2 over the period of the stop, chord 0: the gap is A h / 2 = 0.5 mm/s,
    # twice the A h / 4 that the trapezoid rule alone may be off by (cli.check._feed_gap)
    result = run("check", _reversal_csv(tmp_path / "rev.csv"), "--profile", "trapezoid",
                 "--json")
    f = findings(result)
    assert result.exit_code == 0, [q for q, v in f.items() if v["violated"]]
    gap = f["feed column vs positions"]
    assert gap["largest"] == pytest.approx(0.5, rel=1e-9)
    assert gap["limit"] == pytest.approx(0.5, rel=1e-6)
    # a feed column off by 0.1 mm/s more there is caught; the continuous families keep
    # A h / 4
    bumped = _reversal_csv(tmp_path / "bump.csv", bump=0.1)
    assert findings(run("check", bumped, "--profile", "trapezoid", "--json"))[
        "feed column vs positions"]["violated"]
    smooth = findings(run("check", tmp_path / "rev.csv", "--profile", "scurve", "--json"))
    assert smooth["feed column vs positions"]["violated"]
