"""``jounce plan`` on many programs: outputs per program, failures reported, clean interrupts."""

from __future__ import annotations

import io
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from cli.batch import Progress
from cli.main import EXIT_INTERRUPTED, EXIT_PROGRAM, EXIT_USAGE, jounce
from cli.output import COLUMNS, write_parquet
from planner.samples import Samples

SAMPLES = Path(__file__).resolve().parent.parent / "samples"
PROGRAMS = sorted(p.name for p in SAMPLES.iterdir() if p.suffix in (".ngc", ".nc"))
EXE = Path(sys.executable).with_name("jounce")


def run(*args):
    return CliRunner().invoke(jounce, list(map(str, args)), catch_exceptions=False)


@pytest.fixture()
def programs(tmp_path) -> Path:
    """The samples, plus one program with an error on line 3, in a directory."""
    src = tmp_path / "progs"
    shutil.copytree(SAMPLES, src, ignore=shutil.ignore_patterns("*.csv", "*.rrd", "*.toml", "*.parquet"))
    (src / "broken.ngc").write_text("G21\nG1 X1 F100\nG1 X Y10\nM2\n")
    return src


def test_a_batch_with_one_failing_program_writes_the_others_and_exits_1(tmp_path, programs):
    out = tmp_path / "out"
    result = run("plan", programs, "--out-dir", out)
    assert result.exit_code == EXIT_PROGRAM
    assert sorted(p.name for p in out.iterdir()) == sorted(str(Path(n).with_suffix(".csv")) for n in PROGRAMS)
    assert f"{programs / 'broken.ngc'}:3:4: error[E102]" in result.stderr
    table = result.stdout.splitlines()
    assert table[0].split() == ["program", "blocks", "cycle", "time", "(s)", "highest", "feed",
                                "(mm/s)", "warnings", "status"]
    broken = next(line for line in table if "broken.ngc" in line)
    assert "failed: line 3: error[E102]" in broken
    l2 = next(line for line in table if "paper_move_L2.ngc" in line).split()
    assert l2[1:3] == ["1", "0.672"] and l2[-1] == "ok"  # 2 mm at the default limits
    assert table[-1].startswith(f"{len(PROGRAMS) + 1} programs, 1 failed, total cycle time ")


def test_worker_processes_write_the_same_files_as_one_process(tmp_path, programs):
    serial, parallel = tmp_path / "serial", tmp_path / "parallel"
    assert run("plan", programs, "--out-dir", serial, "-q").exit_code == EXIT_PROGRAM
    result = run("plan", programs, "--out-dir", parallel, "-j", "3")
    assert result.exit_code == EXIT_PROGRAM
    names = sorted(p.name for p in serial.iterdir())
    assert names == sorted(p.name for p in parallel.iterdir()) and len(names) == len(PROGRAMS)
    for name in names:
        assert (serial / name).read_bytes() == (parallel / name).read_bytes(), name
    assert "broken.ngc" in result.stdout and "1 failed" in result.stdout


def test_recordings_flag_writes_one_rrd_beside_every_output(tmp_path, programs):
    out = tmp_path / "out"
    result = run("plan", programs / "paper_move_L1.ngc", programs / "paper_move_L2.ngc",
                 "--out-dir", out, "-r", "--format", "parquet")
    assert result.exit_code == 0
    assert sorted(p.name for p in out.iterdir()) == ["paper_move_L1.parquet", "paper_move_L1.rrd",
                                                    "paper_move_L2.parquet", "paper_move_L2.rrd"]
    assert all((out / n).stat().st_size > 1000 for n in ("paper_move_L1.rrd", "paper_move_L2.rrd"))


def test_a_quoted_glob_finds_programs_and_outputs_mirror_its_sub_directories(tmp_path, programs):
    (programs / "sub").mkdir()
    shutil.copy(programs / "paper_move_L1.ngc", programs / "sub" / "paper_move_L1.ngc")
    out = tmp_path / "out"
    result = run("plan", f"{programs}/**/paper_move_L1.ngc", "--out-dir", out)
    assert result.exit_code == 0, result.output
    assert (out / "paper_move_L1.csv").exists() and (out / "sub" / "paper_move_L1.csv").exists()
    assert "2 programs, 0 failed" in result.stdout


def test_several_programs_without_out_dir_write_beside_each_program(programs):
    result = run("plan", programs / "paper_move_L1.ngc", programs / "paper_move_L2.ngc")
    assert result.exit_code == 0
    assert (programs / "paper_move_L1.csv").exists() and (programs / "paper_move_L2.csv").exists()


@pytest.mark.parametrize("args,message", [
    (["-o", "x.csv"], "-o names one output"),
    (["--rrd", "x.rrd"], "use -r"),
])
def test_single_output_options_with_several_programs_are_usage_errors(programs, args, message):
    result = run("plan", programs / "paper_move_L1.ngc", programs / "paper_move_L2.ngc", *args)
    assert result.exit_code == EXIT_USAGE and message in result.stderr


def test_two_programs_that_would_write_the_same_file_are_refused_before_anything_runs(tmp_path, programs):
    other = tmp_path / "other"
    other.mkdir()
    shutil.copy(programs / "paper_move_L1.ngc", other / "paper_move_L1.ngc")
    out = tmp_path / "out"
    result = run("plan", programs / "paper_move_L1.ngc", other / "paper_move_L1.ngc", "--out-dir", out)
    assert result.exit_code == EXIT_USAGE and "would both write" in result.stderr
    assert list(out.iterdir()) == []


def test_a_glob_that_matches_nothing_is_a_usage_error(tmp_path):
    result = run("plan", f"{tmp_path}/*.ngc")
    assert result.exit_code == EXIT_USAGE and "no files match" in result.stderr


def test_parquet_output_has_the_csv_columns_and_the_unrounded_values(tmp_path):
    csv_out, pq_out = tmp_path / "a.csv", tmp_path / "a.parquet"
    assert run("plan", SAMPLES / "part.ngc", "-o", csv_out).exit_code == 0
    assert run("plan", SAMPLES / "part.ngc", "-o", pq_out).exit_code == 0
    table = pq.read_table(pq_out)
    assert table.column_names == list(COLUMNS)
    assert pq.ParquetFile(pq_out).metadata.row_group(0).column(1).compression == "ZSTD"
    rows = np.loadtxt(csv_out, delimiter=",", skiprows=1)
    assert table.num_rows == len(rows)
    for i, name in enumerate(COLUMNS):
        values = table.column(name).to_numpy()
        assert np.max(np.abs(values - rows[:, i])) <= 5.1e-7, name  # CSV rounds to 1e-6 at most


def test_parquet_is_written_one_row_group_per_chunk(tmp_path):
    def chunk(k0, n):
        t = (k0 + np.arange(n)) * 1e-3
        z = np.zeros(n)
        return Samples(t, np.column_stack([t, z, z]), z + 1, z, z, z, np.full(n, 7))

    rows = write_parquet(tmp_path / "c.parquet", [chunk(0, 100), chunk(100, 100), chunk(200, 5)])
    meta = pq.ParquetFile(tmp_path / "c.parquet").metadata
    assert rows == 205 and meta.num_rows == 205 and meta.num_row_groups == 3
    assert pq.read_table(tmp_path / "c.parquet").column("x").to_numpy()[-1] == pytest.approx(0.204)


def test_the_progress_bar_draws_on_a_terminal_only_and_per_chunk():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty, pipe = Tty(), io.StringIO()
    for stream in (tty, pipe):
        bar = Progress(2, stream, rate_hz=1e9)
        bar.start(0, "a.ngc")
        bar.update(0, 50, 100)
        bar.finish(0)
        bar.clear()
    assert pipe.getvalue() == ""
    # each frame clears the line and redraws it; the last clears it for good
    assert tty.getvalue().split("\r\x1b[2K") == [
        "", "[........................] 0/2  a.ngc   0%", "[######..................] 0/2  a.ngc  50%",
        "[############............] 1/2", ""]


def test_a_batch_under_a_pipe_shows_no_progress_bar(programs, tmp_path):
    result = run("plan", programs / "paper_move_L1.ngc", programs / "paper_move_L2.ngc",
                 "--out-dir", tmp_path / "o")
    assert "\r" not in result.stderr and result.exit_code == 0


def _long_program(path: Path, moves: int = 3000) -> Path:
    path.write_text("G21 F600\n" + "".join(f"G1 X{i % 2} Y{(i // 2) % 2}\n" for i in range(1, moves))
                    + "M2\n")
    return path


@pytest.mark.parametrize("workers", ["1", "2"])
def test_sigterm_during_a_batch_leaves_no_partial_files(tmp_path, workers):
    if not EXE.exists():
        pytest.skip("console script not installed next to the interpreter")
    src = tmp_path / "src"
    src.mkdir()
    for name in ("a", "b", "c"):
        _long_program(src / f"{name}.ngc")
    out = tmp_path / "out"
    proc = subprocess.Popen([str(EXE), "plan", str(src), "--out-dir", str(out), "-j", workers,
                             "--period", "1e-4", "-r"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not (out.exists() and any(
            p.name.endswith(".part") for p in out.iterdir())):
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.skip("the batch finished before the signal")
    assert proc.returncode == EXIT_INTERRUPTED, err.decode()
    assert b"Traceback" not in err and b"interrupted" in err
    left = sorted(p.name for p in out.iterdir())
    assert not any(name.endswith(".part") for name in left), left
    # whatever was finished is complete: a CSV has its last row, at rest, at X0 or X1
    for name in left:
        if name.endswith(".csv"):
            last = (out / name).read_text().rstrip("\n").rsplit("\n", 1)[-1].split(",")
            assert last[4] == "0" and last[1] in ("0", "1")
