"""Setpoint files: CSV (and the atomic-write helper every output uses).

What lives here: the CSV column set and writer, and ``atomic_output``, which writes to a
temporary file beside the target and renames it into place only when writing finished,
so that a failure or an interrupt never leaves a half-written file.
What does not: planning or sampling.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import BinaryIO, Iterable, Iterator

import numpy as np

from planner.samples import Samples

COLUMNS = ("t", "x", "y", "z", "feed", "accel", "jerk", "snap", "line")
# Decimal places written per column: positions to 1e-10 mm, time to 1e-9 s, the
# tangential quantities to 1e-6 of their unit.
POSITION_DECIMALS = 10
TIME_DECIMALS = 9
DERIVATIVE_DECIMALS = 6


@contextlib.contextmanager
def atomic_output(path: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` on success."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent or ".")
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


def _table(chunk: Samples):
    import pyarrow as pa
    import pyarrow.compute as pc

    def rounded(values: np.ndarray, decimals: int):
        # Adding 0.0 turns the -0.0 that rounding leaves from tiny negatives into 0.0.
        return pc.add(pc.round(pa.array(values, type=pa.float64()), decimals), 0.0)

    return pa.table({
        "t": rounded(chunk.t, TIME_DECIMALS),
        "x": rounded(chunk.position[:, 0], POSITION_DECIMALS),
        "y": rounded(chunk.position[:, 1], POSITION_DECIMALS),
        "z": rounded(chunk.position[:, 2], POSITION_DECIMALS),
        "feed": rounded(chunk.feed, DERIVATIVE_DECIMALS),
        "accel": rounded(chunk.accel, DERIVATIVE_DECIMALS),
        "jerk": rounded(chunk.jerk, DERIVATIVE_DECIMALS),
        "snap": rounded(chunk.snap, DERIVATIVE_DECIMALS),
        "line": pa.array(chunk.line, type=pa.int64()),
    })


def write_csv(stream: BinaryIO, chunks: Iterable[Samples]) -> int:
    """Write a header and every chunk's rows to ``stream``; return the row count."""
    import pyarrow.csv as pacsv

    stream.write((",".join(COLUMNS) + "\n").encode())
    options = pacsv.WriteOptions(include_header=False, quoting_header="none")
    rows = 0
    for chunk in chunks:
        pacsv.write_csv(_table(chunk), stream, options)
        rows += len(chunk)
    return rows
