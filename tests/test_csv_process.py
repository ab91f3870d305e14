"""A long CSV file's text formatted in a second process (``cli.output.write_csv_file``):
the same bytes as on the writer thread, the process started only past the hand-over,
its errors raised in the main process, and nothing left running after an error or an
interrupt."""

from __future__ import annotations

import io
import multiprocessing
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import EXIT_INTERRUPTED, jounce
from cli.output import columns, write_csv, write_csv_file, write_parquet, write_parquet_file
from planner.samples import Samples
from test_output_formats import nasty_chunk

WRITER = "jounce-csv-writer"
PARQUET_WRITER = "jounce-parquet-writer"
EXE = Path(sys.executable).with_name("jounce")


def _chunks(count: int, rows: int = 1000):
    for i in range(count):
        k = np.arange(i * rows, (i + 1) * rows)
        x = np.sin(k * 1e-3) * 10.0
        yield Samples(k * 1e-3, np.column_stack([x, -x, x / 3.0]), x, 2 * x, 3 * x, 4 * x, k)


def _writers(name: str = WRITER) -> list[multiprocessing.Process]:
    return [p for p in multiprocessing.active_children() if p.name == name]


def _thread_bytes(chunks, rotary: str = "") -> bytes:
    out = io.BytesIO()
    write_csv(out, iter(chunks), rotary)
    return out.getvalue()


@pytest.mark.parametrize("hand_over", [None, 0, 1, 3, 10])
def test_the_file_has_the_same_bytes_whoever_formats_it(tmp_path, hand_over):
    rng = np.random.default_rng(11)
    chunks = [nasty_chunk(rng, n, rotary=True) for n in (4097, 1, 8192, 3000, 17)]
    target = tmp_path / "out.csv"
    assert write_csv_file(target, iter(chunks), "ac", hand_over) == 4097 + 1 + 8192 + 3000 + 17
    got = target.read_bytes()
    assert got == _thread_bytes(chunks, "ac")
    assert got.startswith((",".join(columns("ac")) + "\n").encode())
    assert got.count(b"\n") == 1 + 4097 + 1 + 8192 + 3000 + 17
    assert _writers() == []


def _parquet_bytes(path: Path, chunks) -> bytes:
    write_parquet(path, chunks)
    return path.read_bytes()


# each file writer function, its writer process's name, and the bytes of the writer thread
WRITERS = [(write_csv_file, WRITER, lambda path, chunks: _thread_bytes(chunks)),
           (write_parquet_file, PARQUET_WRITER, _parquet_bytes)]


@pytest.mark.parametrize("write, name, thread_bytes", WRITERS)
def test_the_writer_process_starts_only_past_the_first_chunk(tmp_path, write, name,
                                                             thread_bytes):
    seen = []

    def watched(count):
        for chunk in _chunks(count):
            seen.append(len(_writers(name)))
            yield chunk

    write(tmp_path / "short.out", watched(1))
    assert seen == [0]
    seen.clear()
    write(tmp_path / "long.out", watched(4))
    # chunk 0 read first, chunk 1 read before the process starts, then it runs
    assert seen == [0, 0, 1, 1]
    assert _writers(name) == []
    assert (tmp_path / "long.out").read_bytes() == thread_bytes(tmp_path / "t.out", _chunks(4))


def _broken(more: int = 0):
    """Two chunks, one whose line column cannot be written (no integers), ``more`` after."""
    yield from _chunks(2)
    bad = next(_chunks(1))
    bad.line = np.array(["x"] * len(bad.t))
    yield bad
    yield from _chunks(more)


def test_an_error_of_the_writer_process_is_raised_in_the_main_process(tmp_path):
    def broken():
        yield from _broken(50)

    with pytest.raises(ValueError, match="invalid literal"):
        write_csv_file(tmp_path / "out.csv", broken(), hand_over=1)
    assert _writers() == []


@pytest.mark.parametrize("write, name, thread_bytes", WRITERS)
def test_a_writer_process_that_dies_is_reported(tmp_path, write, name, thread_bytes):
    def killing():
        for i, chunk in enumerate(_chunks(40)):
            if i == 3:
                for writer in _writers(name):
                    writer.kill()
                    writer.join()
            yield chunk

    what = "CSV" if write is write_csv_file else "Parquet"
    with pytest.raises(RuntimeError, match=f"{what} writer process ended with exit code -9"):
        write(tmp_path / "out.file", killing(), hand_over=1)
    assert _writers(name) == []


@pytest.mark.parametrize("write, name, thread_bytes", WRITERS)
def test_an_interrupt_while_making_chunks_stops_the_writer_process(tmp_path, write, name,
                                                                   thread_bytes):
    def interrupted():
        yield from _chunks(4)
        assert len(_writers(name)) == 1
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write(tmp_path / "out.file", interrupted(), hand_over=1)
    assert _writers(name) == []


@pytest.mark.parametrize("hand_over", [None, 0, 1, 3])
def test_a_parquet_file_has_the_same_bytes_whoever_writes_it(tmp_path, hand_over):
    import gcode
    from planner.limits import DEFAULT_LIMITS
    from planner.trajectory import PackedSamples, plan_blocks, sample_blocks

    text = "G21 G90 F3000\n" + "".join(f"G1 X{i % 7} Y{(i * 3) % 5} Z{i % 2}\n"
                                         for i in range(300)) + "G4 P0.5\nG1 X20\nM2\n"
    blocks = list(plan_blocks(gcode.parse_text(text).segments, DEFAULT_LIMITS, "smooth"))
    packed = list(sample_blocks(blocks, 0.001, chunk_rows=1000, packed=True))
    plain = list(sample_blocks(blocks, 0.001, chunk_rows=1000))
    kinds = [isinstance(c, PackedSamples) for c in packed]
    assert sum(kinds) > 5 and not all(kinds) and kinds[-1]  # the dwell's chunk is made here
    rng = np.random.default_rng(5)
    nasty = [nasty_chunk(rng, n, rotary=True) for n in (40_000, 1, 8192)]
    for name, chunks, rotary in (("packed", packed, ""), ("nasty", nasty, "ac")):
        want, got = tmp_path / f"{name}-thread.parquet", tmp_path / f"{name}.parquet"
        rows = write_parquet(want, iter(plain if name == "packed" else nasty), rotary)
        assert write_parquet_file(got, iter(chunks), rotary, hand_over) == rows
        assert got.read_bytes() == want.read_bytes(), name
        assert _writers(PARQUET_WRITER) == []
    # the row groups are the chunks (a chunk of Samples goes to the process in slices)
    import pyarrow.parquet as pq

    meta = pq.ParquetFile(tmp_path / "nasty.parquet").metadata
    assert [meta.row_group(i).num_rows for i in range(meta.num_row_groups)] == [40_000, 1, 8192]


def test_the_parquet_writer_process_reports_the_writers_error(tmp_path):
    broken = _broken
    # the error the writer thread of a short file raises, raised here from the process
    with pytest.raises(Exception) as on_thread:
        write_parquet(tmp_path / "thread.parquet", broken())
    with pytest.raises(type(on_thread.value), match="NumPy type not implemented") as got:
        write_parquet_file(tmp_path / "broken.parquet", broken())
    assert str(got.value) == str(on_thread.value)
    assert _writers(PARQUET_WRITER) == []


def _long_program(path: Path, seconds: int = 300) -> Path:
    # one slow move: `seconds` s of motion, more rows than one chunk at 1 ms
    path.write_text(f"G21 G90\nG1 X{seconds} F60\nM2\n")
    return path


def test_jounce_plan_writes_a_long_file_through_the_process_as_it_writes_stdout(tmp_path):
    program = _long_program(tmp_path / "slow.ngc")
    target = tmp_path / "slow.csv"
    runner = CliRunner()
    made = runner.invoke(jounce, ["plan", str(program), "-q", "-o", str(target)],
                         catch_exceptions=False)
    assert made.exit_code == 0, made.output
    shown = runner.invoke(jounce, ["plan", str(program), "-q", "-o", "-"], catch_exceptions=False)
    assert shown.exit_code == 0
    text = target.read_bytes()
    assert text == shown.stdout_bytes
    rows = text.rstrip(b"\n").split(b"\n")
    assert len(rows) - 1 > 262_144  # past the first chunk: the second process wrote the rest
    last = rows[-1].split(b",")
    assert last[1] == b"300" and last[4] == b"0"  # at X300, at rest
    assert _writers() == []


def test_jounce_plan_writes_a_long_parquet_file_through_the_process(tmp_path):
    import pyarrow.parquet as pq

    import gcode
    from planner import api
    from planner.trajectory import plan_blocks, sample_blocks

    program = _long_program(tmp_path / "slow.ngc")
    target = tmp_path / "slow.parquet"
    made = CliRunner().invoke(jounce, ["plan", str(program), "-q", "-o", str(target)],
                              catch_exceptions=False)
    assert made.exit_code == 0, made.output
    machine = api.machine(None)
    blocks = plan_blocks(gcode.parse_file(program).segments, machine.limits, machine.profile,
                         **machine.planning())
    want = tmp_path / "thread.parquet"
    rows = write_parquet(want, sample_blocks(blocks, machine.period))
    assert rows > 262_144  # past the first chunk: the second process wrote the file
    assert target.read_bytes() == want.read_bytes()
    table = pq.read_table(target)
    assert table.column("x").to_numpy()[-1] == 300.0 and table.column("feed").to_numpy()[-1] == 0
    assert _writers(PARQUET_WRITER) == []


def descendants(pid: int) -> list[str]:
    """The pids of ``pid``'s children, theirs, and so on."""
    out = []
    for child in subprocess.run(["pgrep", "-P", str(pid)], capture_output=True,
                                text=True).stdout.split():
        out += [child, *descendants(int(child))]
    return out


def assert_ended(pids: list[str], at_least: int) -> None:
    """That ``pids`` (at least ``at_least`` of them) all end within 10 s."""
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(Path(f"/proc/{c}").exists() for c in pids):
        time.sleep(0.05)
    assert len(pids) >= at_least and not any(Path(f"/proc/{c}").exists() for c in pids)


# a Parquet file of one slow move grows by about 50 kB a chunk: a longer move, a smaller size
@pytest.mark.parametrize("suffix, grown, seconds", [("csv", 40_000_000, 3000),
                                                    ("parquet", 1_000_000, 30_000)])
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_while_the_process_writes_leaves_no_file_and_no_process(tmp_path, sig, suffix,
                                                                         grown, seconds):
    if not EXE.exists():
        pytest.skip("console script not installed next to the interpreter")
    program = _long_program(tmp_path / "slow.ngc", seconds=seconds)
    target = tmp_path / f"slow.{suffix}"
    proc = subprocess.Popen([str(EXE), "plan", str(program), "-q", "-o", str(target)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=default_sigint)
    parts = []
    deadline = time.monotonic() + 60
    # wait until the writer process has appended to the temporary file
    while time.monotonic() < deadline and proc.poll() is None:
        parts = [p for p in tmp_path.iterdir() if p.name.endswith(".part")]
        if parts and parts[0].stat().st_size > grown:
            break
        time.sleep(0.05)
    # the forkserver and the writer it forked end with the command
    interrupt(proc, sig, descendants(proc.pid), 2, tmp_path, ["slow.ngc"])


def default_sigint() -> None:
    """In the child before it runs: Ctrl-C's default action. A test suite started in the
    background of a shell without job control inherits SIGINT ignored, and so would
    ``jounce``, which then could not be interrupted."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def interrupt(proc, sig, children: list[str], at_least: int, folder: Path, left: list[str]):
    """Send ``sig`` to a running ``jounce plan``: it exits 130 without a traceback, leaves
    only ``left`` in ``folder``, and its ``children`` (at least ``at_least``) end too."""
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.skip("the run finished before the signal")
    assert proc.returncode == EXIT_INTERRUPTED, err.decode()
    assert b"Traceback" not in err and b"interrupted" in err
    assert sorted(p.name for p in folder.iterdir()) == left
    assert_ended(children, at_least)


_BLOCKED_SIGTERM = r"""
import signal, sys
import numpy as np
sys.path[:0] = [sys.argv[1], sys.argv[2]]
from cli.output import write_csv_file
from cli.stages import PreparedElsewhere
from planner.limits import Machine
from planner.samples import Samples

if __name__ == "__main__":
    # a batch with two workers first: cli.batch holds SIGINT and SIGTERM back while it
    # starts them, so the forkserver starts with that mask, and every process it forks
    # later inherits it
    from click.testing import CliRunner
    from cli.main import jounce

    for name in "ab":
        with open(f"{sys.argv[3]}/{name}.ngc", "w") as f:
            f.write("G1 X1 F600\nM2\n")
    batch = CliRunner().invoke(jounce, ["plan", f"{sys.argv[3]}/a.ngc", f"{sys.argv[3]}/b.ngc",
                                        "-j", "2", "-q", "--out-dir", f"{sys.argv[3]}/out"])
    print("batch", batch.exit_code)

    def interrupted():
        for i in range(4):
            k = np.arange(i * 1000, (i + 1) * 1000)
            x = np.sin(k * 1e-3)
            yield Samples(k * 1e-3, np.column_stack([x, x, x]), x, x, x, x, k)
        raise KeyboardInterrupt

    try:
        write_csv_file(sys.argv[3] + "/out.csv", interrupted(), hand_over=1)
    except KeyboardInterrupt:
        print("writer stopped")
    m = Machine()
    far = PreparedElsewhere(sys.argv[4], m.settings, m.limits, m.profile, m.planning())
    next(iter(far))
    far.close()
    print("reader stopped", far._process.exitcode)
"""


def test_helper_processes_stop_even_if_the_forkserver_started_with_sigterm_held_back(tmp_path):
    program = tmp_path / "long.ngc"
    program.write_text("G21 G61 F600\n" + "".join(f"G1 X{i % 2} Y{(i // 2) % 2}\n"
                                                   for i in range(1, 200_000)) + "M2\n")
    here = Path(__file__).resolve().parent
    done = subprocess.run([sys.executable, "-c", _BLOCKED_SIGTERM, str(here.parent), str(here),
                           str(tmp_path), str(program)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    # stopped by SIGTERM (exit code -15), not by the SIGKILL of the 5 s grace
    assert done.stdout.split("\n")[:3] == ["batch 0", "writer stopped", "reader stopped -15"], \
        done.stderr
