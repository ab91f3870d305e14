"""Machine files: the schema, precedence over defaults, and errors that point at the line."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from click.testing import CliRunner

from cli.main import EXIT_IO, EXIT_USAGE, jounce
from planner.limits import (DEFAULT_LIMITS, DEFAULT_MACHINE, AxisLimits, MachineFileError,
                            load_machine, parse_machine)

SAMPLES = Path(__file__).resolve().parent.parent / "samples"


def run(*args):
    return CliRunner().invoke(jounce, list(map(str, args)), catch_exceptions=False)


def error_of(text: str) -> MachineFileError:
    with pytest.raises(MachineFileError) as caught:
        parse_machine(text, "m.toml")
    return caught.value


def test_the_sample_machine_file_sets_path_and_axis_limits_in_mm_and_seconds():
    machine = load_machine(SAMPLES / "mill.toml")
    lim = machine.limits
    assert (lim.feed, lim.accel, lim.jerk, lim.snap, lim.rapid) == (150, 1500, 40000, 2e6, 250)
    assert lim.axes[0] == AxisLimits(200, 1200, 30000, 1.5e6)
    assert lim.axes[2].rapid_velocity == 60 and lim.axes[1].rapid_velocity == 200
    assert (machine.profile, machine.period, machine.name) == ("smooth", 0.001, "example 3-axis mill")
    assert (machine.tolerances.blend, machine.tolerances.chord) == (0.01, 0.001)


def test_an_empty_file_is_the_embedded_defaults_with_unlimited_axes():
    machine = parse_machine("", "empty.toml")
    assert machine.limits == DEFAULT_LIMITS and not machine.limits.has_axis_limits
    assert machine.source == "empty.toml" and machine.profile == "smooth"


def test_missing_path_keys_keep_their_defaults_and_missing_axis_keys_are_unlimited():
    machine = parse_machine("[path]\nmax_jerk = 5000\n[axis.y]\nmax_acceleration = 300\n")
    assert machine.limits.jerk == 5000 and machine.limits.accel == DEFAULT_LIMITS.accel
    y = machine.limits.axes[1]
    assert y.acceleration == 300 and math.isinf(y.velocity) and math.isinf(y.jerk)
    assert machine.limits.axes[0] == AxisLimits()


def test_rotary_axis_limits_reach_the_planner_apart_from_the_linear_ones():
    machine = parse_machine("[axis.a]\nmax_velocity = 3600\n")
    assert machine.rotary == {"a": AxisLimits(velocity=3600)}
    assert machine.limits.rotary == (AxisLimits(velocity=3600), AxisLimits(), AxisLimits())
    assert not machine.limits.has_axis_limits and machine.limits.has_rotary_limits


def test_a_toml_syntax_error_reports_tomllibs_line_and_column():
    error = error_of("[path]\nmax_jerk = = 3\n")
    assert (error.code, error.line, error.col) == ("E601", 2, 12)
    assert error.source == "max_jerk = = 3" and "invalid value" in error.message


def test_an_unknown_key_is_named_with_its_line_and_the_keys_expected():
    error = error_of("[machine]\nname = 'm'\n\n[axis.x]\nmax_velocity = 100\nmax_accel = 3\n")
    assert (error.code, error.line, error.col) == ("E602", 6, 1)
    assert "unknown key 'max_accel' in [axis.x]" in error.message
    assert "max_acceleration" in error.message


def test_an_unknown_table_and_an_unknown_axis_are_errors():
    assert error_of("[limits]\nfeed = 3\n").message.startswith("unknown table [limits]")
    error = error_of("[axis.q]\nmax_velocity = 3\n")
    assert error.line == 1 and "unknown axis 'q'" in error.message


@pytest.mark.parametrize("text,where", [("[path]\nmax_jerk = -3\n", "path.max_jerk"),
                                         ("[axis.z]\nmax_velocity = 0\n", "axis.z.max_velocity"),
                                         ("[machine]\nperiod = inf\n", "machine.period"),
                                         ("[tolerance]\nblend = nan\n", "tolerance.blend")])
def test_non_positive_or_non_finite_values_are_rejected_naming_the_key(text, where):
    error = error_of(text)
    assert error.code == "E604" and error.line == 2
    assert f"'{where}' must be a finite number greater than 0" in error.message


def test_a_string_where_a_number_belongs_is_a_type_error():
    error = error_of('[path]\nmax_snap = "big"\n')
    assert error.code == "E603" and "got the string 'big'" in error.message


def test_an_unknown_profile_lists_the_families():
    error = error_of('[machine]\nprofile = "cubic"\n')
    assert error.code == "E605" and "smooth, scurve, trapezoid" in error.message


def test_machine_prints_the_embedded_defaults_as_a_machine_file():
    result = run("machine")
    assert result.exit_code == 0
    assert "embedded defaults" in result.stdout
    assert parse_machine(result.stdout).limits == DEFAULT_LIMITS


def test_machine_output_reads_back_as_the_same_machine(tmp_path):
    result = run("machine", "--machine", SAMPLES / "mill.toml")
    assert result.exit_code == 0
    again = parse_machine(result.stdout)
    original = load_machine(SAMPLES / "mill.toml")
    assert again.limits == original.limits and again.tolerances == original.tolerances


def test_command_line_options_override_the_machine_file():
    result = run("machine", "--machine", SAMPLES / "mill.toml", "--json", "--max-feed", "6000",
                 "--max-accel", "800", "--profile", "scurve", "--period", "0.002")
    data = json.loads(result.stdout)
    assert data["path"]["max_velocity"] == 100.0 and data["path"]["max_acceleration"] == 800
    assert data["path"]["max_jerk"] == 40000  # from the file
    assert data["machine"] == {"name": "example 3-axis mill", "profile": "scurve", "period": 0.002}
    assert data["axis"]["z"]["rapid_velocity"] == 60
    assert data["source"].endswith("mill.toml")


def test_a_bad_machine_file_is_a_usage_error_with_file_line_and_caret(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[path]\nmax_acceleration = -1\n")
    result = run("plan", SAMPLES / "paper_move_L1.ngc", "-o", tmp_path / "x.csv", "--machine", bad)
    assert result.exit_code == EXIT_USAGE
    assert f"{bad}:2:1: error[E604]: 'path.max_acceleration'" in result.stderr
    assert " 2 | max_acceleration = -1\n   | ^\n" in result.stderr
    assert "Traceback" not in result.stderr and not (tmp_path / "x.csv").exists()


def test_a_missing_machine_file_is_an_io_error(tmp_path):
    result = run("machine", "--machine", tmp_path / "none.toml")
    assert result.exit_code == EXIT_IO and "cannot read machine file" in result.stderr


def test_the_machine_files_profile_and_period_are_used_by_plan(tmp_path):
    machine = tmp_path / "m.toml"
    machine.write_text('[machine]\nprofile = "trapezoid"\nperiod = 0.01\n'
                       "[path]\nmax_acceleration = 8\n")
    out = tmp_path / "x.csv"
    result = run("plan", SAMPLES / "paper_move_L1.ngc", "-o", out, "--machine", machine)
    assert result.exit_code == 0
    rows = out.read_text().splitlines()
    # trapezoid, L = 1 mm, A = 8: T = 2 sqrt(L / A) = 0.7071 s, sampled every 10 ms
    assert rows[1].startswith("0,") and rows[2].startswith("0.01,")
    assert float(rows[-1].split(",")[0]) == pytest.approx(0.71, abs=1e-9)


def test_the_default_machine_has_the_documented_values():
    d = DEFAULT_MACHINE.as_dict()
    assert d["path"] == {"max_velocity": 10000 / 60, "max_acceleration": 1000.0, "max_jerk": 30000.0,
                         "max_snap": 1e6, "rapid_velocity": 250.0}
    assert d["machine"]["period"] == 0.001 and d["source"] is None
