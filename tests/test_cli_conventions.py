"""Conventions every command follows: help, --version, --debug, NO_COLOR, exit codes; and the
Python API that the README shows."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import gcode
from cli.errors import Failure
from cli.main import EXIT_PROGRAM, jounce
from cli.render import render_diagnostic
from planner import api
from planner.limits import MachineFileError

SAMPLES = Path(__file__).resolve().parent.parent / "samples"
COMMANDS = ["plan", "info", "segments", "check", "machine", "view"]


def run(*args, **kwargs):
    return CliRunner().invoke(jounce, list(map(str, args)), catch_exceptions=False, **kwargs)


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help_naming_its_options(command):
    result = run(command, "--help")
    assert result.exit_code == 0 and f"Usage: jounce {command}" in result.stdout
    if command != "segments":
        assert "--machine FILE.toml" in result.stdout and "--max-accel MM_S2" in result.stdout


def test_the_group_help_lists_every_command():
    text = run("--help").stdout
    assert all(f"  {c} " in text for c in COMMANDS)
    assert "--version" in text and "--debug" in text


def test_version_matches_the_installed_package():
    from importlib.metadata import version

    from cli import output
    from planner.kernel import kernel

    built = {(True, True): "compiled planner kernel and CSV text",
             (True, False): "compiled planner kernel; CSV text with numpy",
             (False, True): "compiled CSV text; no compiled planner kernel: numpy alone, slower",
             (False, False): "no compiled planner kernel: numpy alone, slower"}[
        kernel is not None, output._csvtext is not None]
    assert run("--version").stdout == f"jounce, version {version('jounce')} ({built})\n"


def test_debug_shows_the_traceback_that_is_otherwise_hidden(tmp_path):
    bad = tmp_path / "bad.ngc"
    bad.write_text("G1 X Y\n")
    quiet = run("segments", bad)
    assert quiet.exit_code == EXIT_PROGRAM and "Traceback" not in quiet.stderr
    with pytest.raises(Failure) as raised:
        run("--debug", "segments", bad)
    assert raised.value.diagnostics[0].code == "E102"


def test_an_unexpected_error_is_one_line_without_a_traceback(tmp_path, monkeypatch):
    import planner.api

    def broken(*args, **kwargs):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(planner.api, "summary", broken)
    result = run("info", SAMPLES / "paper_move_L1.ngc")
    assert result.exit_code == EXIT_PROGRAM and "Traceback" not in result.stderr
    assert result.stderr == ("error: internal error: ZeroDivisionError: float division by zero "
                             "(run with --debug for the traceback)\n")


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_diagnostics_are_coloured_on_a_terminal_unless_no_color_is_set(monkeypatch):
    diag = gcode.Diagnostic("p.ngc", 2, 4, "E102", "word 'X' needs a number", "G1 X Y10", "error")
    monkeypatch.delenv("NO_COLOR", raising=False)
    coloured = render_diagnostic(diag, _Tty())
    assert "\x1b[1;31merror[E102]\x1b[0m" in coloured
    monkeypatch.setenv("NO_COLOR", "1")
    plain = render_diagnostic(diag, _Tty())
    assert plain == "p.ngc:2:4: error[E102]: word 'X' needs a number\n 2 | G1 X Y10\n   |    ^\n"


def test_a_machine_file_error_without_a_known_line_renders_without_one():
    error = MachineFileError("m.toml", 0, 0, "E601", "machine file is not UTF-8 text")
    assert render_diagnostic(error, io.StringIO()) == "m.toml: error[E601]: machine file is not UTF-8 text\n"


def test_the_python_api_reads_plans_and_samples_a_program_as_numpy_arrays():
    program = api.read(SAMPLES / "paper_move_L2.ngc")
    machine = api.machine(accel=8.0, jerk=40.0, snap=400.0)
    planned = api.plan(program, machine)
    s = api.setpoints(planned, machine.period)
    # the paper's 2 mm move: 1.34403 s (see test_cli_plan), the grid ends at 1.345 s
    assert planned.duration == pytest.approx(1.34403, abs=1e-5)
    assert isinstance(s.t, np.ndarray) and s.position.shape == (len(s.t), 3)
    assert s.t[-1] == pytest.approx(1.345) and s.position[-1, 0] == 2.0 and s.feed.max() == pytest.approx(2.976, abs=1e-3)


def test_the_python_api_reads_machine_files_with_overrides_per_second():
    machine = api.machine(SAMPLES / "mill.toml", feed=50.0, profile="scurve")
    assert machine.limits.feed == 50.0 and machine.limits.accel == 1500 and machine.profile == "scurve"
    assert machine.limits.axes[2].velocity == 80
    planned = api.plan(api.read_text("G1 Z-10 F6000\nM2\n"), machine)
    # straight down Z: z's 80 mm/s is above the override, so the feed is 50 mm/s
    assert planned.peak_feed == pytest.approx(50.0, rel=1e-9)


def test_the_python_api_summary_matches_jounce_info_json():
    import json

    program = api.read(SAMPLES / "part.ngc")
    from_api = api.summary(program)
    [from_cli] = json.loads(run("info", SAMPLES / "part.ngc", "--json").stdout)
    assert from_cli == json.loads(json.dumps(from_api))
    assert math.isclose(from_api["path_length"]["total"],
                        sum(r["length"] for r in api.segment_records(program.segments)))


def test_jounce_collects_its_garbage_rarely_in_every_process():
    # the main process (``cli.main.main``) and the helpers (``as_helper_process``: the
    # reader and the writers) set cli.process's thresholds and freeze what they have made
    import subprocess
    import sys

    from cli import process

    want = f"({process.YOUNG}, {process.MIDDLE}, {process.OLD}) True"
    code = ("import atexit, gc\n"
            "atexit.register(lambda: print(gc.get_threshold(), gc.get_freeze_count() > 0))\n"
            "from cli.main import main\n"
            "main()\n")
    got = subprocess.run([sys.executable, "-c", code, "--version"], capture_output=True,
                         text=True, check=True).stdout
    assert got.splitlines()[-1] == want
    code = ("import gc\n"
            "from cli.output import as_helper_process\n"
            "as_helper_process()\n"
            "print(gc.get_threshold(), gc.get_freeze_count() > 0)\n")
    got = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert got.strip() == want
    assert process.YOUNG > 700  # Python's default: the point of the setting
