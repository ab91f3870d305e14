"""Setpoint files: CSV and Parquet (and the atomic-write helper every output uses).

What lives here: the column set and the CSV and Parquet writers, and ``atomic_output``,
which writes to a temporary file beside the target and renames it into place only when
writing finished, so that a failure or an interrupt never leaves a half-written file
(``partial_files`` finds what an interrupted writer in another process left).
What does not: planning or sampling.

Both formats have the same columns (``COLUMNS``, with ``a``, ``b``, ``c`` after ``z`` for
the rotary axes a program uses: ``columns``). CSV rounds them (``*_DECIMALS``);
Parquet keeps the float64 values as computed, zstd-compressed, one row group per chunk
so that memory stays bounded.
"""

from __future__ import annotations

import contextlib
import os
import queue
import tempfile
import threading
from pathlib import Path
from typing import BinaryIO, Callable, Iterable, Iterator

import numpy as np

from planner.samples import Samples

COLUMNS = ("t", "x", "y", "z", "feed", "accel", "jerk", "snap", "line")
# Decimal places written per column: positions to 1e-10 mm, time to 1e-9 s, the
# tangential quantities to 1e-6 of their unit.
POSITION_DECIMALS = 10
TIME_DECIMALS = 9
DERIVATIVE_DECIMALS = 6


FORMATS = ("csv", "parquet")
ROTARY_COLUMNS = ("a", "b", "c")


def columns(rotary: str = "") -> tuple[str, ...]:
    """The column names of a setpoint file whose program uses the rotary axes ``rotary``
    (a string of ``a``, ``b``, ``c``): their positions (degrees) follow ``z``."""
    return COLUMNS[:4] + tuple(c for c in ROTARY_COLUMNS if c in rotary) + COLUMNS[4:]


def _rotary_columns(chunk: Samples, rotary: str, convert) -> dict:
    if not rotary:
        return {}
    values = chunk.rotary if chunk.rotary is not None else np.zeros((len(chunk), 3))
    return {c: convert(values[:, i]) for i, c in enumerate(ROTARY_COLUMNS) if c in rotary}
# Chunks handed to the writer thread and not yet written, at most.
_DEPTH = 2


def format_of(path: str | Path, default: str = "csv") -> str:
    """``parquet`` for a ``.parquet`` / ``.pq`` file name, else ``default``."""
    return "parquet" if Path(str(path)).suffix.lower() in (".parquet", ".pq") else default


def _part_prefix(path: Path) -> str:
    return f".{path.name}."


def partial_files(path: Path) -> list[Path]:
    """Temporary files ``atomic_output`` may have left beside ``path`` (an interrupted run)."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        return []
    prefix = _part_prefix(path)
    return [p for p in parent.iterdir() if p.name.startswith(prefix) and p.name.endswith(".part")]


@contextlib.contextmanager
def atomic_output(path: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` on success."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=_part_prefix(path), suffix=".part", dir=path.parent or ".")
    os.close(fd)
    tmp_path = Path(tmp)
    # mkstemp creates the file private (0600); give it the mode a plain open() would.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp_path, 0o666 & ~umask)
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def _table(chunk: Samples, rotary: str = ""):
    import pyarrow as pa

    def rounded(values: np.ndarray, decimals: int):
        # numpy's round gives the double nearest to the decimal (10.415 for 10415 * 0.001,
        # which pyarrow's round leaves as 10.415000000000001); adding 0.0 turns the -0.0
        # that rounding leaves from tiny negatives into 0.0.
        return pa.array(np.round(np.asarray(values, dtype=np.float64), decimals) + 0.0)

    return pa.table({
        "t": rounded(chunk.t, TIME_DECIMALS),
        "x": rounded(chunk.position[:, 0], POSITION_DECIMALS),
        "y": rounded(chunk.position[:, 1], POSITION_DECIMALS),
        "z": rounded(chunk.position[:, 2], POSITION_DECIMALS),
        **_rotary_columns(chunk, rotary, lambda v: rounded(v, POSITION_DECIMALS)),
        "feed": rounded(chunk.feed, DERIVATIVE_DECIMALS),
        "accel": rounded(chunk.accel, DERIVATIVE_DECIMALS),
        "jerk": rounded(chunk.jerk, DERIVATIVE_DECIMALS),
        "snap": rounded(chunk.snap, DERIVATIVE_DECIMALS),
        "line": pa.array(chunk.line, type=pa.int64()),
    })


def _write_behind(chunks: Iterable[Samples], write: Callable[[Samples], None]) -> int:
    """``write(chunk)`` for every chunk on a second thread while this one makes the next
    chunk; returns the row count.

    Formatting (pyarrow's CSV writer, Parquet's encoder and compressor) releases the GIL,
    so on a machine with two cores writing overlaps planning and sampling. At most
    ``_DEPTH`` chunks wait, so memory stays bounded. An error of the writer is raised
    here once the thread has stopped; an error or interrupt while making chunks stops the
    thread after the chunks already handed over.
    """
    pending: queue.Queue = queue.Queue(maxsize=_DEPTH)
    failed: list[BaseException] = []

    def work() -> None:
        try:
            while (chunk := pending.get()) is not None:
                write(chunk)
        except BaseException as error:  # noqa: BLE001 -- raised again in the caller
            failed.append(error)
            while pending.get() is not None:
                pass

    worker = threading.Thread(target=work, name="jounce-writer", daemon=True)
    worker.start()
    rows = 0
    try:
        for chunk in chunks:
            if failed:
                break
            pending.put(chunk)
            rows += len(chunk)
    finally:
        pending.put(None)
        worker.join()
    if failed:
        raise failed[0]
    return rows


def write_csv(stream: BinaryIO, chunks: Iterable[Samples], rotary: str = "") -> int:
    """Write a header and every chunk's rows to ``stream``; return the row count.
    ``rotary``: the rotary axes whose columns to write (see ``columns``)."""
    import pyarrow.csv as pacsv

    stream.write((",".join(columns(rotary)) + "\n").encode())
    options = pacsv.WriteOptions(include_header=False, quoting_header="none")
    return _write_behind(chunks, lambda chunk: pacsv.write_csv(_table(chunk, rotary), stream,
                                                               options))


def _raw_table(chunk: Samples, rotary: str = ""):
    import pyarrow as pa

    return pa.table({
        "t": pa.array(chunk.t, type=pa.float64()),
        "x": pa.array(chunk.position[:, 0], type=pa.float64()),
        "y": pa.array(chunk.position[:, 1], type=pa.float64()),
        "z": pa.array(chunk.position[:, 2], type=pa.float64()),
        **_rotary_columns(chunk, rotary, lambda v: pa.array(v, type=pa.float64())),
        "feed": pa.array(chunk.feed, type=pa.float64()),
        "accel": pa.array(chunk.accel, type=pa.float64()),
        "jerk": pa.array(chunk.jerk, type=pa.float64()),
        "snap": pa.array(chunk.snap, type=pa.float64()),
        "line": pa.array(chunk.line, type=pa.int64()),
    })


def write_parquet(path: str | Path, chunks: Iterable[Samples], rotary: str = "") -> int:
    """Write every chunk to the Parquet file ``path`` (one row group each); the row count.
    ``rotary``: the rotary axes whose columns to write (see ``columns``)."""
    import pyarrow.parquet as pq

    writer = None

    def write(chunk: Samples) -> None:
        nonlocal writer
        table = _raw_table(chunk, rotary)
        if writer is None:
            writer = pq.ParquetWriter(str(path), table.schema, compression="zstd")
        writer.write_table(table)

    try:
        return _write_behind(chunks, write)
    finally:
        if writer is not None:
            writer.close()
