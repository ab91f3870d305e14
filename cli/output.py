"""Setpoint files: CSV and Parquet (and the atomic-write helper every output uses).

What lives here: the column set and the CSV and Parquet writers, and ``atomic_output``,
which writes to a temporary file beside the target and renames it into place only when
writing finished, so that a failure or an interrupt never leaves a half-written file
(``partial_files`` finds what an interrupted writer in another process left).
What does not: planning or sampling.

Both formats have the same columns (``COLUMNS``, with ``a``, ``b``, ``c`` after ``z`` for
the rotary axes a program uses, and ``e`` for the extruder axis: ``columns``). CSV rounds them (``*_DECIMALS``);
Parquet keeps the float64 values as computed, zstd-compressed, one row group per chunk
so that memory stays bounded (``write_parquet`` says which encodings).

CSV text: a value is rounded as ``numpy.round(v, decimals)`` does (``rint(v * 10**d)``,
then divided by ``10**d``) and written as the shortest decimal that reads back as that
double, in fixed notation from 1e-6 up to 1e10 and in exponent notation (``1.5e-7``)
outside, as pyarrow's CSV writer writes float64 (these are its bytes). ``csv_rows`` makes
that text with numpy, a block of rows at a time, without per-value Python work: with
``k = rint(v * 10**d)`` an integer below 1e15, the decimal ``k / 10**d`` has at most 15
significant digits, so no other decimal of that length or shorter reads back as the same
double, and the shortest text is ``k``'s digits with the point put in and trailing zeros
dropped. Each value becomes a few 4-byte words of text looked up in digit tables (its
separator and sign, its integer part without leading zeros, the point and its fraction
without trailing zeros), NUL bytes where a word has fewer characters; a row is its
values' words side by side, and one filter over the block's bytes drops the NULs. The
few values outside that range (nonzero below 1e-6, an integer part of 1e8 or more or
positions of 1e5 mm or more, where 15 digits run out, NaN and infinities) are written by
pyarrow's own cast to text.
"""

from __future__ import annotations

import contextlib
import functools
import itertools
import os
import queue
import tempfile
import threading
from pathlib import Path
from typing import BinaryIO, Callable, Iterable, Iterator

import numpy as np

from planner.kernel import wanted as kernel_wanted
from planner.samples import Samples

from .process import collect_rarely

if not kernel_wanted():
    _csvtext = None
else:
    try:
        from . import _csvtext  # cli/_csvtext.c, built at install where a C compiler is
    except ImportError:
        _csvtext = None

COLUMNS = ("t", "x", "y", "z", "feed", "accel", "jerk", "snap", "line")
# Decimal places written per column: positions to 1e-10 mm, time to 1e-9 s, the
# tangential quantities to 1e-6 of their unit.
POSITION_DECIMALS = 10
TIME_DECIMALS = 9
DERIVATIVE_DECIMALS = 6


FORMATS = ("csv", "parquet")
ROTARY_COLUMNS = ("a", "b", "c")
EXTRUDER_COLUMN = "e"
AXIS_COLUMNS = ROTARY_COLUMNS + (EXTRUDER_COLUMN,)


def columns(rotary: str = "") -> tuple[str, ...]:
    """The column names of a setpoint file whose program uses the auxiliary axes
    ``rotary`` (a string of ``a``, ``b``, ``c``, and ``e`` for the extruder axis): their
    positions (degrees; E in mm) follow ``z``."""
    return COLUMNS[:4] + tuple(c for c in AXIS_COLUMNS if c in rotary) + COLUMNS[4:]


def _rotary_columns(chunk: Samples, rotary: str, convert) -> dict:
    if not rotary:
        return {}
    out = {}
    if any(c in rotary for c in ROTARY_COLUMNS):
        values = chunk.rotary if chunk.rotary is not None else np.zeros((len(chunk), 3))
        out = {c: convert(values[:, i]) for i, c in enumerate(ROTARY_COLUMNS) if c in rotary}
    if EXTRUDER_COLUMN in rotary:
        out[EXTRUDER_COLUMN] = convert(chunk.extrude if chunk.extrude is not None else
                                       np.zeros(len(chunk)))
    return out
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


# ------------------------------------------------------------------------ CSV text

# Rows formatted together: a block's arrays stay in the core's cache.
_BLOCK_ROWS = 4096
_U32 = np.dtype("<u4")  # little-endian words: the first character at the lowest address


def _pack(chars: np.ndarray) -> np.ndarray:
    """(m, 4) byte values -> uint32 words holding them, the first at the lowest address."""
    return (chars.astype(_U32) << np.array([0, 8, 16, 24], _U32)).sum(axis=1, dtype=_U32)


@functools.cache
def _digit_tables() -> dict:
    """Text words indexed by a number, NUL bytes where nothing is written (the NULs are
    dropped at the end, so a value's bytes may have NULs between them).

    ``digits[g]``: g < 10**4 as 4 digits; ``lead[g]``: without its leading zeros (``0``
    for 0); ``upper[g]``: the same, nothing for 0; ``low[f * 10**4 + g]``: ``lead[g]`` for
    f = 0, ``digits[g]`` for f = 1 (digits come before); ``last[g]``: without its trailing
    zeros; ``frac[f * 10**4 + g]``: ``last[g]`` for f = 0, ``digits[g]`` for f = 1 (digits
    follow); ``dot[f * 1000 + h]``: ``.`` and h < 1000 as 3 digits, trailing zeros dropped
    for f = 0 (nothing at all for h = 0); ``sign[sep]``: the words (plus, minus) before a
    number, ``,`` first if sep.
    """
    g = np.arange(10_000)
    digits = np.stack([g // 1000, g // 100 % 10, g // 10 % 10, g % 10], axis=1) + ord("0")
    zeros = sum((g % 10 ** k == 0).astype(int) for k in (1, 2, 3, 4))
    width = 1 + (g >= 10) + (g >= 100) + (g >= 1000)
    lead = np.where(np.arange(4) >= (4 - width)[:, None], digits, 0)
    last = np.where(np.arange(4) < (4 - zeros)[:, None], digits, 0)
    h = np.arange(1000)
    dot = np.column_stack([np.full(1000, ord(".")), digits[h * 10, :3]])
    dot_last = np.where((np.arange(4) < (5 - zeros[h * 10])[:, None]) & (h > 0)[:, None], dot, 0)
    sign = {sep: tuple(_pack(np.array([list((text + "\0\0\0\0")[:4].encode())]))[0]
                       for text in (("," if sep else "") + "", ("," if sep else "") + "-"))
            for sep in (False, True)}
    return {"digits": _pack(digits), "lead": _pack(lead), "upper": _pack(lead * (g > 0)[:, None]),
            "low": np.concatenate([_pack(lead), _pack(digits)]), "last": _pack(last),
            "frac": np.concatenate([_pack(last), _pack(digits)]),
            "dot": np.concatenate([_pack(dot_last), _pack(dot)]), "sign": sign}


def _head_words(ip: np.ndarray, neg: np.ndarray, sep: bool, wide: bool) -> list[np.ndarray]:
    """Words of the separator, the sign and the integer parts ``ip`` (< 10**8; < 10**4
    unless ``wide``)."""
    tables = _digit_tables()
    plus, minus = tables["sign"][sep]
    words = [np.where(neg, minus, plus)] if sep or neg.any() else []
    if not wide:
        return words + [tables["lead"][ip]]
    top = ip // 10_000
    low = ip - top * 10_000
    return words + [tables["upper"][top], tables["low"][np.minimum(top, 1) * 10_000 + low]]


def _fraction_words(fp: np.ndarray, decimals: int) -> list[np.ndarray]:
    """Words of ``.`` and the fractions ``fp / 10**decimals`` without trailing zeros
    (nothing for 0): the point and 3 digits, then 4 digits a word."""
    tables = _digit_tables()
    groups = max(-(-(decimals - 3) // 4), 0)  # 4-digit words after the first
    q = fp * 10 ** (3 + 4 * groups - decimals)
    words = []  # np.minimum(q, 1): whether digits follow
    for k in range(groups, 0, -1):
        head = q // 10 ** (4 * k)
        q = q - head * 10 ** (4 * k)  # the digits after this word
        if k == groups:
            words.append(tables["dot"][np.minimum(q, 1) * 1000 + head])
        else:
            words.append(tables["frac"][np.minimum(q, 1) * 10_000 + head])
    words.append(tables["last"][q] if groups else tables["dot"][q])
    return words


def _fallback_texts(values: np.ndarray, decimals: int | None, sep: bool) -> list[bytes]:
    """Text of values outside ``_value_words``'s range, by pyarrow's cast (its CSV text)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    if decimals is None:
        array = pa.array(values, type=pa.int64())
    else:
        # + 0.0 turns the -0.0 that rounding leaves from tiny negatives into 0.0
        with np.errstate(over="ignore", invalid="ignore"):
            array = pa.array(np.round(values, decimals) + 0.0)
    prefix = "," if sep else ""
    return [(prefix + text).encode() for text in pc.cast(array, pa.string()).to_pylist()]


def _value_words(values: np.ndarray, decimals: int | None, sep: bool):
    """The words of an (n, c) block of columns written with ``decimals`` places (None:
    integers), each preceded by ``,`` if ``sep``: (words, [(column, rows, texts)]), the
    second for the values written by ``_fallback_texts`` instead."""
    fallback = None
    if decimals is None:
        a = np.abs(values)
        neg = values < 0
        if a.size and (a.max() >= 10 ** 8 or a.min() < 0):  # abs(-2**63) < 0
            fallback = (a >= 10 ** 8) | (a < 0)
    else:
        with np.errstate(over="ignore", invalid="ignore"):  # inf and NaN: by pyarrow below
            scaled = np.rint(values * 10.0 ** decimals)  # numpy.round's first step
        ay = np.abs(scaled)
        neg = scaled < 0
        upper = 10.0 ** min(15, decimals + 8)
        tiny = 10 ** (decimals - 6)  # 1e-6: pyarrow's exponent notation below
        if ay.size and not ay.max() < upper:  # also NaN
            fallback = ~((ay < upper) & ((ay >= tiny) | (ay == 0)))
            ay = np.where(fallback, 0.0, ay)
        a = ay.astype(np.int64)
        # nonzero below ``tiny``: a - 1 wraps round for 0
        if decimals > 6 and ((a - 1).view(np.uint64) < tiny - 1).any():
            fallback = (a > 0) & (a < tiny) if fallback is None else fallback | ((a > 0) & (a < tiny))
    if fallback is not None:
        a = np.where(fallback, 0, a)
    if decimals:
        ip = a // 10 ** decimals
        words = _head_words(ip, neg, sep, ip.size > 0 and ip.max() >= 10_000)
        words += _fraction_words(a - ip * 10 ** decimals, decimals)
    else:
        words = _head_words(a, neg, sep, a.size > 0 and a.max() >= 10_000)
    patches = []
    if fallback is not None:
        for column in range(values.shape[1]):
            rows = np.flatnonzero(fallback[:, column])
            if len(rows):
                patches.append((column, rows, _fallback_texts(values[rows, column], decimals, sep)))
    return words, patches


def _block_text(groups: list[tuple[np.ndarray, int | None]]):
    """The CSV rows of one block: ``groups`` are (n, c) arrays of consecutive columns and
    their decimals; bytes from the compiled twin (``_csvtext.rows``) where it is built and
    every value lies in its fixed-point range, else a pyarrow buffer (``_numpy_block_text``),
    the same bytes."""
    if _csvtext is not None:
        text = _csvtext.rows([(np.ascontiguousarray(values), decimals)
                              for values, decimals in groups])
        if text is not None:
            return text
    return _numpy_block_text(groups)


def _numpy_block_text(groups: list[tuple[np.ndarray, int | None]]):
    """``_block_text`` with numpy and pyarrow alone."""
    import pyarrow as pa
    import pyarrow.compute as pc

    n = len(groups[0][0])
    layout = []
    width = 0
    for i, (values, decimals) in enumerate(groups):
        words, patches = _value_words(values, decimals, i > 0)
        longest = max((len(t) for _, _, texts in patches for t in texts), default=0)
        size = max(len(words), -(-longest // 4))  # words per value
        layout.append((width, size, words, patches))
        width += values.shape[1] * size
    grid = np.zeros((n, width + 1), dtype=_U32)
    for start, size, words, patches in layout:
        count = words[0].shape[1]
        first = start + size - len(words)
        for k, word in enumerate(words):
            grid[:, first + k:start + size * count:size] = word
        for column, rows, texts in patches:
            at = start + column * size
            text = np.array(texts, dtype=f"S{4 * size}").view(_U32).reshape(len(rows), size)
            grid[rows, at:at + size] = text
    grid[:, -1] = ord("\n")
    text = grid.view(np.uint8).reshape(-1)
    keep = np.packbits(text != 0, bitorder="little")
    mask = pa.BooleanArray.from_buffers(pa.bool_(), len(text), [None, pa.py_buffer(keep)])
    return pc.filter(pa.array(text), mask).buffers()[1]


def _made(chunk) -> Samples:
    """A chunk's rows: ``Samples`` as they are, ``planner.trajectory.PackedSamples`` made."""
    if isinstance(chunk, Samples):
        return chunk
    return chunk.sample()


def _csv_columns(chunk: Samples, rotary: str) -> list[tuple[np.ndarray, int | None]]:
    """The columns of ``columns(rotary)`` as (n, c) groups of equal decimals."""
    positions = chunk.position
    if rotary:
        positions = np.column_stack([positions, *_rotary_columns(chunk, rotary, np.asarray).values()])
    derivatives = np.column_stack([chunk.feed, chunk.accel, chunk.jerk, chunk.snap])
    return [(np.asarray(chunk.t, dtype=np.float64)[:, None], TIME_DECIMALS),
            (np.asarray(positions, dtype=np.float64), POSITION_DECIMALS),
            (derivatives.astype(np.float64, copy=False), DERIVATIVE_DECIMALS),
            (np.asarray(chunk.line, dtype=np.int64)[:, None], None)]


def csv_rows(chunk: Samples, rotary: str = "") -> Iterator:
    """The CSV text of ``chunk``'s rows (no header), as buffers to write in turn."""
    groups = _csv_columns(chunk, rotary)
    for lo in range(0, len(chunk), _BLOCK_ROWS):
        yield _block_text([(values[lo:lo + _BLOCK_ROWS], decimals) for values, decimals in groups])


def _write_behind(chunks: Iterable[Samples], write: Callable[[Samples], None]) -> int:
    """``write(chunk)`` for every chunk on a second thread while this one makes the next
    chunk; returns the row count.

    Formatting (numpy's array operations and pyarrow's filter for CSV, Parquet's encoder
    and compressor) releases the GIL for most of its time, so on a machine with two cores writing overlaps planning and sampling. At most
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
    stream.write((",".join(columns(rotary)) + "\n").encode())
    return _write_behind(chunks, _csv_writer(stream, rotary))


def _csv_writer(stream: BinaryIO, rotary: str) -> Callable[[Samples], None]:
    def write(chunk) -> None:  # Samples, or PackedSamples to make here
        for text in csv_rows(_made(chunk), rotary):
            stream.write(text)

    return write


# Chunks a CSV file's first rows take before the rest is formatted in a second process
# (``write_csv_file``).
HAND_OVER_CHUNKS = 1


def write_csv_file(path: str | Path, chunks: Iterable[Samples], rotary: str = "",
                   hand_over: int | None = HAND_OVER_CHUNKS) -> int:
    """``write_csv`` to a new file ``path``; return the row count.

    Formatting CSV text holds the interpreter lock for most of its time, so on the writer
    thread of ``write_csv`` it hardly overlaps planning and sampling. Past its first
    ``hand_over`` chunks (None: never) the file is therefore written by a second process
    (``_csv_process``): the chunks' arrays go to it through a queue, it formats them and
    appends them to the file, on the machine's other core. A short program (262 s of
    motion or less at 1 ms with the default chunk) never starts it. The bytes are the
    same either way. ``chunks`` may hold ``planner.trajectory.PackedSamples``: their rows
    are made where they are written, by that process past the first ones.
    """
    chunks = iter(chunks)
    with open(path, "wb") as stream:
        stream.write((",".join(columns(rotary)) + "\n").encode())
        rows = _write_behind(itertools.islice(chunks, hand_over) if hand_over is not None
                             else chunks, _csv_writer(stream, rotary))
        following = next(chunks, None) if hand_over is not None else None
    if following is None:
        return rows
    return rows + _csv_process(path, itertools.chain([following], chunks), rotary)


# The writer process takes a chunk in slices of this many rows (2.4 MB without rotary axes),
# at most this many waiting.
_SLICE_ROWS = 32_768
_SLICES_WAITING = 8


def _csv_process(path: str | Path, chunks: Iterator[Samples], rotary: str) -> int:
    """Append the CSV rows of ``chunks`` to the file ``path`` from a second process (started
    from the forkserver, as ``jounce plan``'s batch workers are); return the row count.

    The chunks go in slices of ``_SLICE_ROWS`` rows (packed ones whole: the writer makes
    their rows), at most ``_SLICES_WAITING`` of them in its queue (the feeder thread of
    ``multiprocessing.Queue`` sends them while this process samples the next). An error
    of the writer process is raised here; if it dies, a ``RuntimeError`` is; an error or
    interrupt here stops it and leaves the file to its caller (``atomic_output``)."""
    return _process_writer(_append_csv, "CSV", path, chunks, rotary)


def _process_writer(target, what: str, path: str | Path, chunks: Iterator, rotary: str) -> int:
    """``_csv_process`` with the writer process's function ``target(path, rotary, tasks,
    results)``; ``what`` names the format in its errors. After each chunk handed in
    slices, ``_CHUNK_END``."""
    import multiprocessing

    context = multiprocessing.get_context("forkserver")
    tasks = context.Queue(maxsize=_SLICES_WAITING)
    results = context.Queue()
    writer = context.Process(target=target, args=(str(path), rotary, tasks, results),
                             name=f"jounce-{what.lower()}-writer", daemon=True)
    writer.start()

    def hand(item) -> bool:  # False: the writer has ended (its outcome says why)
        while writer.is_alive():
            try:
                tasks.put(item, timeout=0.5)
                return True
            except queue.Full:
                pass
        return False

    rows = 0
    try:
        for chunk in chunks:
            # in slices: the pickles in flight, and the writer's copies, stay small (rows
            # still packed are small already: the writer makes them)
            if isinstance(chunk, Samples):
                if not (all(hand(chunk.rows(lo, lo + _SLICE_ROWS))
                            for lo in range(0, len(chunk), _SLICE_ROWS)) and hand(_CHUNK_END)):
                    break
            elif not hand(chunk):
                break
            rows += len(chunk)
        else:
            hand(None)
        outcome = None
        while outcome is None:
            try:
                outcome = results.get(timeout=0.5)
            except queue.Empty:
                if not writer.is_alive():
                    try:  # it may have reported just before it ended
                        outcome = results.get(timeout=0.5)
                    except queue.Empty:
                        outcome = ("died", writer.exitcode)
        writer.join()
    except BaseException:
        stop_process(writer)
        raise
    finally:
        tasks.cancel_join_thread()  # chunks never taken are dropped, not waited for
        tasks.close()
        results.close()
    kind, value = outcome
    if kind == "error":
        raise value
    if kind == "died":
        raise RuntimeError(f"the {what} writer process ended with exit code {value}")
    if value != rows:
        raise RuntimeError(f"the {what} writer process wrote {value} rows of {rows}")
    return rows


# What follows the slices of a chunk handed to a writer process (a Parquet row group is a
# chunk, whatever its slices).
_CHUNK_END = "chunk end"


def stop_process(process, grace: float = 5.0) -> None:
    """Stop a helper process: SIGTERM, then SIGKILL if it has not ended within ``grace`` s."""
    if process.is_alive():
        process.terminate()
        process.join(grace)
        if process.is_alive():
            process.kill()
    process.join()


def as_helper_process() -> None:
    """Signals in a helper process of ``jounce plan`` (the CSV writer, ``cli.stages``'s
    reader): Ctrl-C reaches the whole process group, and the main process decides and
    stops the helper with SIGTERM, which ends it at once. The forkserver it comes from may
    have been started while the main process held SIGTERM back (``cli.batch``), and the
    mask is inherited: it is lifted here. Its garbage is collected rarely, as the main
    process's (``cli.process``)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})
    collect_rarely()


def _append_csv(path: str, rotary: str, tasks, results) -> None:
    """The CSV writer process: append the rows of every chunk from ``tasks`` until
    ``None``; report ``("done", rows)`` or ``("error", exception)`` to ``results``."""
    def write(items) -> int:
        rows = 0
        with open(path, "ab") as stream:
            append = _csv_writer(stream, rotary)
            for chunk in items:
                if not isinstance(chunk, str):  # _CHUNK_END
                    append(chunk)
                    rows += len(chunk)
        return rows

    _serve(write, tasks, results)


def _write_parquet_rows(path: str, rotary: str, tasks, results) -> None:
    """The Parquet writer process: ``write_parquet`` of the chunks from ``tasks`` until
    ``None`` (a chunk's slices joined into its row group); reports as ``_append_csv``."""
    def write(items) -> int:
        def chunks():
            pending: list[Samples] = []
            for item in items:
                if isinstance(item, str):  # _CHUNK_END (a copy: it came through a pipe)
                    yield Samples.concat(pending)
                    pending = []
                elif isinstance(item, Samples):
                    pending.append(item)
                else:
                    yield item

        return _parquet_rows(path, chunks(), rotary, behind=False)

    _serve(write, tasks, results)


def _serve(write: Callable[[Iterator], int], tasks, results) -> None:
    """A writer process's loop: ``write(items)`` of the items from ``tasks`` until None;
    ``("done", rows)`` or ``("error", exception)`` to ``results``. It ends quietly if the
    main process is gone (nobody waits for the file)."""
    as_helper_process()
    import multiprocessing

    main = multiprocessing.parent_process()

    class Gone(Exception):
        pass

    def items():
        while True:
            try:
                item = tasks.get(timeout=1.0)
            except queue.Empty:
                if main is not None and not main.is_alive():
                    raise Gone from None
                continue
            if item is None:
                return
            yield item

    try:
        rows = write(items())
    except Gone:
        return
    except Exception as error:  # noqa: BLE001 -- raised again in the main process
        results.put(("error", error))
        return
    results.put(("done", rows))


def _raw_table(chunk: Samples, rotary: str = ""):
    import pyarrow as pa

    # one copy makes the three position columns contiguous; pyarrow then takes every
    # float64 column without copying it
    x, y, z = np.ascontiguousarray(np.asarray(chunk.position, dtype=np.float64).T)
    return pa.table({
        "t": pa.array(chunk.t, type=pa.float64()),
        "x": pa.array(x, type=pa.float64()),
        "y": pa.array(y, type=pa.float64()),
        "z": pa.array(z, type=pa.float64()),
        **_rotary_columns(chunk, rotary, lambda v: pa.array(v, type=pa.float64())),
        "feed": pa.array(chunk.feed, type=pa.float64()),
        "accel": pa.array(chunk.accel, type=pa.float64()),
        "jerk": pa.array(chunk.jerk, type=pa.float64()),
        "snap": pa.array(chunk.snap, type=pa.float64()),
        "line": pa.array(chunk.line, type=pa.int64()),
    })


def write_parquet(path: str | Path, chunks: Iterable[Samples], rotary: str = "") -> int:
    """Write every chunk to the Parquet file ``path`` (one row group each); the row count.
    ``rotary``: the rotary axes whose columns to write (see ``columns``).

    Settings (bench/README.md has the measurements): zstd at level 1; the float columns
    BYTE_STREAM_SPLIT-encoded (their bytes regrouped by significance, which zstd compresses
    a third smaller than the plain values) and never dictionary-encoded (setpoints hardly
    repeat: pyarrow's dictionary attempt cost three quarters of the writing time before
    falling back); ``line``, which repeats for every sample of a block, keeps its dictionary.
    """
    return _parquet_rows(path, chunks, rotary, behind=True)


def write_parquet_file(path: str | Path, chunks: Iterable[Samples], rotary: str = "",
                       hand_over: int | None = HAND_OVER_CHUNKS) -> int:
    """``write_parquet``; past ``hand_over`` chunks (None: never) a second process writes
    the whole file (``_write_parquet_rows``, as ``write_csv_file`` hands a CSV file's
    text over), the first chunks included: the file has one writer. The same bytes either
    way. ``chunks`` may hold ``planner.trajectory.PackedSamples``: that process makes
    their rows."""
    if hand_over is None:
        return write_parquet(path, chunks, rotary)
    chunks = iter(chunks)
    first = list(itertools.islice(chunks, hand_over))
    following = next(chunks, None)
    if following is None:
        return write_parquet(path, first, rotary)
    return _process_writer(_write_parquet_rows, "Parquet", path,
                           itertools.chain(first, [following], chunks), rotary)


def _parquet_rows(path: str | Path, chunks: Iterable, rotary: str, behind: bool) -> int:
    """``write_parquet``: each chunk's table written on a second thread (``_write_behind``)
    or, ``behind`` False, here."""
    import pyarrow.parquet as pq

    writer = None
    floats = [name for name in columns(rotary) if name != "line"]

    def write(chunk) -> None:
        nonlocal writer
        table = _raw_table(_made(chunk), rotary)
        if writer is None:
            writer = pq.ParquetWriter(str(path), table.schema, compression="zstd",
                                      compression_level=1, use_dictionary=["line"],
                                      use_byte_stream_split=floats)
        writer.write_table(table)

    try:
        if behind:
            return _write_behind(chunks, write)
        rows = 0
        for chunk in chunks:
            write(chunk)
            rows += len(chunk)
        return rows
    finally:
        if writer is not None:
            writer.close()
