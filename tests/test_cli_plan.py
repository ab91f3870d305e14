"""The ``jounce`` command as users run it: outputs, exit codes, errors, no leftovers."""

from __future__ import annotations

import csv
import io
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import EXIT_IO, EXIT_PROGRAM, EXIT_USAGE, jounce
from cli.output import COLUMNS

SAMPLES = Path(__file__).resolve().parent.parent / "samples"
PAPER = ["--max-accel", "8", "--max-jerk", "40", "--max-snap", "400"]


def run(*args, **kwargs):
    return CliRunner().invoke(jounce, list(map(str, args)), catch_exceptions=False, **kwargs)


def read_csv(path_or_text) -> tuple[list[str], np.ndarray]:
    text = Path(path_or_text).read_text() if isinstance(path_or_text, Path) else path_or_text
    reader = csv.reader(io.StringIO(text))
    header = next(reader)
    return header, np.array([[float(x) for x in row] for row in reader])


@pytest.mark.parametrize("command", [[], ["plan"]])
def test_help_is_available_for_every_command(command):
    result = run(*command, "--help")
    assert result.exit_code == 0
    assert "Usage:" in result.output


def test_version_is_printed():
    result = run("--version")
    assert result.exit_code == 0 and result.output.startswith("jounce, version ")


@pytest.mark.parametrize("name", sorted(p.name for p in SAMPLES.iterdir()
                                         if p.suffix in (".ngc", ".nc")))
def test_every_sample_runs_end_to_end_and_writes_a_csv_and_a_recording(tmp_path, name):
    src = tmp_path / name
    shutil.copy(SAMPLES / name, src)
    result = run("plan", src, "--rrd", tmp_path / "out.rrd")
    assert result.exit_code == 0, result.output
    header, rows = read_csv(src.with_suffix(".csv"))
    assert header == list(COLUMNS)
    assert len(rows) > 10
    assert rows[0, 0] == 0.0 and np.all(rows[:, 4] >= 0)
    assert (tmp_path / "out.rrd").stat().st_size > 1000
    assert "cycle time" in result.stderr
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".part")] == []


def test_paper_move_of_2_mm_takes_the_papers_1344_ms_with_its_limits(tmp_path):
    out = tmp_path / "l2.csv"
    result = run("plan", SAMPLES / "paper_move_L2.ngc", "-o", out, *PAPER)
    assert result.exit_code == 0, result.output
    _, rows = read_csv(out)
    # Exact: T = 2 (vp/A + A/J + J/S), vp = A(-Tr + sqrt(Tr^2 + 4L/A))/2, Tr = 0.3 s,
    # which is 1.34403 s; the last row is the first grid point at or after it.
    assert rows[-1, 0] == pytest.approx(1.345, abs=1e-9)
    assert rows[-1, 1] == 2.0 and rows[-1, 4] == 0.0
    assert "cycle time 1.344 s" in result.stderr
    assert rows[:, 4].max() == pytest.approx(2.976, abs=1e-3)


def test_output_dash_writes_the_csv_to_stdout(tmp_path):
    result = run("plan", SAMPLES / "paper_move_L0_3.ngc", "-o", "-", *PAPER)
    assert result.exit_code == 0
    header, rows = read_csv(result.stdout)
    assert header == list(COLUMNS)
    assert rows[-1, 1] == 0.3


@pytest.mark.parametrize("family", ["smooth", "scurve", "trapezoid"])
def test_profile_families_order_the_cycle_times_trapezoid_scurve_smooth(tmp_path, family):
    out = tmp_path / f"{family}.csv"
    result = run("plan", SAMPLES / "paper_move_L1.ngc", "-o", out, "--profile", family, *PAPER)
    assert result.exit_code == 0
    _, rows = read_csv(out)
    # Rest to rest, L = 1: trapezoid 2 sqrt(L/A) = 0.7071 s; scurve 0.934 s (paper);
    # smooth 1.0826 s (paper: 1084 ms).
    expected = {"trapezoid": 0.7071, "scurve": 0.934, "smooth": 1.0826}[family]
    assert rows[-1, 0] == pytest.approx(expected, abs=2e-3)


def test_bad_gcode_reports_file_line_col_with_caret_and_leaves_no_output(tmp_path):
    src = tmp_path / "bad.ngc"
    src.write_text("G21\nG1 X Y10 F600\nM2\n")
    result = run("plan", src, "--rrd", tmp_path / "bad.rrd")
    assert result.exit_code == EXIT_PROGRAM
    assert f"{src}:2:4: error[" in result.stderr
    assert " 2 | G1 X Y10 F600\n" in result.stderr
    assert "   |    ^\n" in result.stderr
    assert "Traceback" not in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.ngc"]


def test_unsupported_code_is_an_error_naming_it(tmp_path):
    src = tmp_path / "ccomp.ngc"
    src.write_text("G21\nG41 D1\nG1 X1 F100\nM2\n")
    result = run("plan", src)
    assert result.exit_code == EXIT_PROGRAM
    assert f"{src}:2:1: error[" in result.stderr and "G41" in result.stderr
    assert not src.with_suffix(".csv").exists()


@pytest.mark.parametrize("option,value", [("--period", "0"), ("--max-accel", "-5"),
                                          ("--max-feed", "nan"), ("--max-jerk", "fast"),
                                          ("--profile", "cubic"), ("--rapid", "inf")])
def test_bad_option_values_exit_with_usage_error(tmp_path, option, value):
    result = run("plan", SAMPLES / "paper_move_L1.ngc", "-o", tmp_path / "x.csv", option, value)
    assert result.exit_code == EXIT_USAGE
    assert "Traceback" not in result.output
    assert not (tmp_path / "x.csv").exists()


def test_numbers_in_exponent_form_are_accepted(tmp_path):
    out = tmp_path / "x.csv"
    result = run("plan", SAMPLES / "paper_move_L1.ngc", "-o", out, "--max-snap", "4e2",
                 "--max-accel", "8e0", "--max-jerk", "4.0e1", "--period", "1e-3")
    assert result.exit_code == 0
    _, rows = read_csv(out)
    assert rows[-1, 0] == pytest.approx(1.0826, abs=2e-3)


def test_missing_program_is_a_usage_error():
    result = run("plan", "/nonexistent/prog.ngc")
    assert result.exit_code == EXIT_USAGE
    assert "does not exist" in result.output


def test_unwritable_output_is_an_io_error_without_traceback(tmp_path):
    result = run("plan", SAMPLES / "paper_move_L1.ngc", "-o", tmp_path / "no" / "dir.csv")
    assert result.exit_code == EXIT_IO
    assert "cannot write output" in result.stderr and "Traceback" not in result.stderr


def test_binary_input_is_a_clean_error(tmp_path):
    src = tmp_path / "blob.ngc"
    src.write_bytes(bytes(range(256)) * 4)
    result = run("plan", src)
    assert result.exit_code in (EXIT_PROGRAM, EXIT_IO)
    assert "Traceback" not in result.stderr and "error" in result.stderr


def test_console_script_runs_as_a_real_process_and_an_interrupt_leaves_no_file(tmp_path):
    exe = Path(sys.executable).with_name("jounce")
    if not exe.exists():
        pytest.skip("console script not installed next to the interpreter")
    src = tmp_path / "long.ngc"
    # A long program: 2000 moves of 1 mm back and forth.
    src.write_text("G21 F600\n" + "".join(f"G1 X{i % 2}\n" for i in range(1, 2001)) + "M2\n")
    # SIGINT's default action in the child: a suite started in the background of a shell
    # without job control inherits it ignored
    proc = subprocess.Popen([str(exe), "plan", str(src), "--period", "1e-4"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    import time

    # Interrupt once the output is being written (start-up takes seconds on a loaded machine).
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and proc.poll() is None and not any(
            p.name.endswith(".part") for p in tmp_path.iterdir()):
        time.sleep(0.02)
    proc.send_signal(2)  # SIGINT, as Ctrl-C
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.skip("the program finished before the interrupt")
    assert proc.returncode == 130, err.decode()
    assert b"Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.ngc"]
