"""NURBS programs end to end through the command line: ``jounce plan`` writes setpoints and a
recording that follow the curve, ``jounce check`` finds them within the limits, and ``info``
and ``segments`` show the curve."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import gcode
from cli.main import jounce
from cli.output import COLUMNS
from gcode.nurbs import Nurbs

PROGRAMS = Path("/work/shared/reference/nurbs/programs")
SAMPLES = Path(__file__).resolve().parent.parent / "samples"
BUTTERFLIES = [(PROGRAMS / "butterfly_fanuc_g06_2.nc", 8), (PROGRAMS / "butterfly_linuxcnc_g6_2.ngc", 7),
               (SAMPLES / "butterfly_g06_2.nc", 5), (SAMPLES / "omega_g5_2.ngc", 6)]


def run(*args):
    return CliRunner().invoke(jounce, list(map(str, args)), catch_exceptions=False)


@pytest.mark.parametrize("path,first_line", BUTTERFLIES, ids=lambda p: getattr(p, "name", p))
def test_plan_writes_setpoints_on_the_curve_with_the_sequences_first_line(tmp_path, path,
                                                                          first_line):
    if not path.exists():
        pytest.skip(f"{path} not found")
    out, rrd = tmp_path / "out.csv", tmp_path / "out.rrd"
    result = run("plan", path, "-o", out, "--rrd", rrd)
    assert result.exit_code == 0, result.output
    assert rrd.stat().st_size > 1000
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert out.read_text().splitlines()[0].split(",") == list(COLUMNS)
    [seg] = [s for s in gcode.parse_file(path).segments if isinstance(s, Nurbs)]
    assert seg.line == first_line
    on_curve = rows[rows[:, -1] == first_line]
    assert len(on_curve) > 100
    # every row of the curve is a point of it (10 decimals in the file): within 1e-8 mm of
    # the curve's nearest point, from a dense sampling refined by Newton steps on
    # (C(u) - p) . C'(u) = 0
    u = np.linspace(*seg.curve.domain, 200_001)
    dense = seg.curve.points(u)
    p = on_curve[::25, 1:4]
    u = u[[np.argmin(np.sum((dense - q) ** 2, axis=1)) for q in p]]
    for _ in range(6):
        d = seg.curve.derivatives(u, 2)
        diff = d[0] - p
        u = np.clip(u - np.sum(diff * d[1], axis=1) /
                    (np.sum(d[1] ** 2, axis=1) + np.sum(diff * d[2], axis=1)), *seg.curve.domain)
    assert np.max(np.linalg.norm(seg.curve.points(u) - p, axis=1)) < 1e-8
    assert np.array_equal(rows[-1, 1:4], np.round(gcode.parse_file(path).segments[-1].end, 10))
    checked = run("check", out)
    assert checked.exit_code == 0, checked.output


def test_info_and_segments_show_the_curve():
    path = SAMPLES / "butterfly_g06_2.nc"
    result = run("info", path, "--json")
    assert result.exit_code == 0, result.output
    [info] = json.loads(result.stdout)
    assert info["segments"]["nurbs"] == 1
    assert info["path_length"]["feed"] == pytest.approx(382.859558, abs=1e-6)
    result = run("segments", path, "--json")
    records = json.loads(result.stdout)
    [curve] = [r for r in records if r["type"] == "nurbs"]
    assert curve["line"] == 5 and curve["degree"] == 3 and len(curve["control_points"]) == 51
    assert len(curve["knots"]) == 55 and curve["weights"][3] == 1.2
    assert curve["feed"] == pytest.approx(100.0)
    table = run("segments", path).stdout
    assert "degree 3, 51 points" in table
