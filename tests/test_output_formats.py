"""CSV text and Parquet values of ``cli.output``: the vectorised CSV formatter writes what a
plain per-value formatter writes (and what pyarrow's CSV writer wrote before it), on
random values chosen to hit every branch; Parquet gives the values back."""

from __future__ import annotations

import io
import math
from decimal import Decimal

import numpy as np
import pytest

from cli.output import (DERIVATIVE_DECIMALS, POSITION_DECIMALS, TIME_DECIMALS, columns, csv_rows,
                        write_csv, write_parquet)
from planner.samples import Samples

DECIMALS = {"t": TIME_DECIMALS, "x": POSITION_DECIMALS, "y": POSITION_DECIMALS,
            "z": POSITION_DECIMALS, "a": POSITION_DECIMALS, "b": POSITION_DECIMALS,
            "c": POSITION_DECIMALS, "feed": DERIVATIVE_DECIMALS, "accel": DERIVATIVE_DECIMALS,
            "jerk": DERIVATIVE_DECIMALS, "snap": DERIVATIVE_DECIMALS}


def shortest_text(value: float) -> str:
    """The float64 ``value`` as pyarrow writes it: the shortest digits that read back as
    ``value`` (Python's repr), in fixed notation when the decimal exponent is -6 .. 9,
    else as ``d.ddde+X`` / ``d.ddde-X``."""
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if value == 0:
        return "-0" if math.copysign(1.0, value) < 0 else "0"
    sign, digit_tuple, exponent = Decimal(repr(value)).as_tuple()
    digits = "".join(map(str, digit_tuple))
    exponent += len(digits) - len(digits.rstrip("0"))
    digits = digits.rstrip("0")
    point = len(digits) + exponent  # digits[:point] is the integer part
    minus = "-" if sign else ""
    if -6 <= point - 1 < 10:
        if point <= 0:
            return f"{minus}0.{'0' * -point}{digits}"
        if point >= len(digits):
            return minus + digits + "0" * (point - len(digits))
        return f"{minus}{digits[:point]}.{digits[point:]}"
    mantissa = digits[0] + ("." + digits[1:] if len(digits) > 1 else "")
    e = point - 1
    return f"{minus}{mantissa}e{'+' if e >= 0 else '-'}{abs(e)}"


def reference_csv(chunk: Samples, rotary: str = "") -> bytes:
    """One value at a time: numpy's rounding to the column's decimals (``+ 0.0`` turns -0.0
    into 0.0), then ``shortest_text``; the line as a Python int."""
    names = columns(rotary)
    values = {"t": chunk.t, "x": chunk.position[:, 0], "y": chunk.position[:, 1],
              "z": chunk.position[:, 2], "feed": chunk.feed, "accel": chunk.accel,
              "jerk": chunk.jerk, "snap": chunk.snap}
    for i, axis in enumerate("abc"):
        if axis in rotary:
            values[axis] = chunk.rotary[:, i]
    lines = []
    for row in range(len(chunk)):
        fields = [shortest_text(float(np.round(values[name][row], DECIMALS[name])) + 0.0)
                  for name in names[:-1]]
        lines.append(",".join(fields + [str(int(chunk.line[row]))]) + "\n")
    return "".join(lines).encode()


def nasty_values(rng: np.random.Generator, n: int, decimals: int, top: float = 1e12) -> np.ndarray:
    """Values for a column of ``decimals`` places: ordinary ones of every magnitude and
    sign, and the edges: ties at the last place, carries into the integer part, tiny
    values that round to 0, +-1e-6 (where pyarrow's exponent notation starts), 1e8 and
    up (past the digit tables), -0.0, NaN, infinities, subnormals and huge values.
    ``top``: no value beyond it (1e4: only the narrow integer parts)."""
    v = rng.uniform(-1e3, 1e3, n)
    kind = rng.integers(0, 16, n)
    v[kind == 0] = (rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-13, 12, n))[kind == 0]
    step = 10.0 ** -decimals
    k = rng.integers(-10 ** 6, 10 ** 6, n)
    v[kind == 1] = ((k + 0.5) * step)[kind == 1]  # ties (as far as binary allows)
    v[kind == 2] = (k * step)[kind == 2]  # exact multiples
    v[kind == 3] = rng.choice([0.0, -0.0, 1e-6, -1e-6, 9.9e-7, 1.0000004e-6, 5e-7, -4.9e-11,
                               99999999.999999999, 1e8, -1e8, 9999.99999999999, 1e10, 1e15,
                               1.7e300, -1.7e300, 5e-324, np.nan, np.inf, -np.inf], n)[kind == 3]
    v[kind == 4] = (rng.integers(-10 ** 4, 10 ** 4, n) + rng.choice([0.9999999999995, 0.49999999999995,
                                                                       1e-11, 0.0], n))[kind == 4]
    v[kind == 5] = rng.uniform(-1e4, 1e4, n)[kind == 5]
    v[kind == 6] = rng.uniform(-1e8, 1e8, n)[kind == 6]
    v[kind == 7] = rng.uniform(-1e-4, 1e-4, n)[kind == 7]
    v[~(np.abs(v) < top)] = 0.5
    return v


def nasty_chunk(rng: np.random.Generator, n: int, rotary: bool = False, top: float = 1e12) -> Samples:
    lines = rng.integers(0, min(10 ** 5, int(top)), n)
    edges = rng.random(n) < 0.05
    lines[edges] = rng.choice([0, 9999, 10 ** 4, 10 ** 8 - 1, 10 ** 8, 2 ** 62, -2 ** 63, -1, -10 ** 5],
                              int(edges.sum()))
    lines[~(np.abs(lines) < top)] = 1

    def column(decimals):
        return nasty_values(rng, n, decimals, top)

    return Samples(
        t=column(TIME_DECIMALS),
        position=np.column_stack([column(POSITION_DECIMALS) for _ in range(3)]),
        feed=column(DERIVATIVE_DECIMALS), accel=column(DERIVATIVE_DECIMALS),
        jerk=column(DERIVATIVE_DECIMALS), snap=column(DERIVATIVE_DECIMALS), line=lines,
        rotary=np.column_stack([column(POSITION_DECIMALS) for _ in range(3)]) if rotary else None)


def csv_text(chunk: Samples, rotary: str = "") -> bytes:
    return b"".join(bytes(buffer) for buffer in csv_rows(chunk, rotary))


def test_shortest_text_matches_pyarrows_own_text_of_float64():
    import pyarrow as pa
    import pyarrow.compute as pc

    rng = np.random.default_rng(5)
    values = np.concatenate([nasty_values(rng, 20_000, d) for d in (6, 9, 10)])
    values = np.concatenate([values, np.round(values, 6), np.round(values, 10)])
    got = [shortest_text(float(v)) for v in values]
    assert got == pc.cast(pa.array(values), pa.string()).to_pylist()


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("top", [1e4, 1e12])
def test_csv_rows_equal_a_plain_per_value_formatter_on_nasty_values(seed, top):
    rng = np.random.default_rng(seed)
    chunk = nasty_chunk(rng, 12_000, top=top)  # more than one block of rows
    assert csv_text(chunk) == reference_csv(chunk)


def test_csv_rows_with_rotary_columns_equal_the_plain_formatter():
    rng = np.random.default_rng(11)
    chunk = nasty_chunk(rng, 3000, rotary=True)
    for rotary in ("a", "bc", "abc"):
        assert csv_text(chunk, rotary) == reference_csv(chunk, rotary)


def test_csv_of_ordinary_values_reads_back_as_numpys_rounding():
    rng = np.random.default_rng(2)
    n = 20_000
    chunk = Samples(np.arange(n) * 1e-3, rng.uniform(-500, 500, (n, 3)), rng.uniform(0, 300, n),
                    rng.normal(0, 3000, n), rng.normal(0, 1e5, n), rng.normal(0, 1e7, n),
                    rng.integers(1, 10 ** 6, n))
    text = csv_text(chunk)
    assert text == reference_csv(chunk)
    got = np.loadtxt(io.StringIO(text.decode()), delimiter=",")
    want = np.column_stack([np.round(chunk.t, TIME_DECIMALS),
                            np.round(chunk.position, POSITION_DECIMALS),
                            np.round(np.column_stack([chunk.feed, chunk.accel, chunk.jerk, chunk.snap]),
                                     DERIVATIVE_DECIMALS), chunk.line])
    assert np.array_equal(got, want)
    # the bytes a fixed-point formatter with the column's decimals writes, less trailing zeros
    row = text.split(b"\n")[7].decode().split(",")
    assert row[1] == f"{np.round(chunk.position[7, 0], POSITION_DECIMALS):.10f}".rstrip("0").rstrip(".")


def test_csv_text_equals_pyarrows_csv_writer_of_the_rounded_table():
    import pyarrow as pa
    import pyarrow.csv as pacsv

    rng = np.random.default_rng(8)
    chunk = nasty_chunk(rng, 9000, rotary=True)

    def rounded(v, d):
        return pa.array(np.round(v, d) + 0.0)

    table = pa.table({"t": rounded(chunk.t, TIME_DECIMALS),
                      **{c: rounded(chunk.position[:, i], POSITION_DECIMALS) for i, c in enumerate("xyz")},
                      "b": rounded(chunk.rotary[:, 1], POSITION_DECIMALS),
                      **{c: rounded(getattr(chunk, c), DERIVATIVE_DECIMALS)
                         for c in ("feed", "accel", "jerk", "snap")},
                      "line": pa.array(chunk.line, type=pa.int64())})
    want = io.BytesIO()
    pacsv.write_csv(table, want, pacsv.WriteOptions(include_header=False))
    assert csv_text(chunk, "b") == want.getvalue()


def test_write_csv_writes_the_header_and_every_chunk_in_order():
    rng = np.random.default_rng(4)
    chunks = [nasty_chunk(rng, n) for n in (1, 8191, 8192, 8193, 17)]
    out = io.BytesIO()
    assert write_csv(out, iter(chunks)) == sum(len(c) for c in chunks)
    want = (",".join(columns("")) + "\n").encode() + b"".join(reference_csv(c) for c in chunks)
    assert out.getvalue() == want


def test_parquet_gives_back_every_value_bit_for_bit(tmp_path):
    import pyarrow.parquet as pq

    rng = np.random.default_rng(6)
    chunks = [nasty_chunk(rng, n, rotary=True) for n in (5000, 1, 3000)]
    target = tmp_path / "out.parquet"
    assert write_parquet(target, iter(chunks), rotary="ac") == 8001
    table = pq.read_table(target)
    assert table.column_names == list(columns("ac"))
    got = {name: table.column(name).to_numpy() for name in table.column_names}
    whole = Samples.concat(chunks)
    want = {"t": whole.t, "x": whole.position[:, 0], "y": whole.position[:, 1],
            "z": whole.position[:, 2], "a": whole.rotary[:, 0], "c": whole.rotary[:, 2],
            "feed": whole.feed, "accel": whole.accel, "jerk": whole.jerk, "snap": whole.snap}
    for name, values in want.items():
        assert got[name].dtype == np.float64
        assert np.array_equal(got[name].view(np.uint64), values.view(np.uint64)), name
    assert got["line"].tolist() == whole.line.tolist()
    assert pq.ParquetFile(target).metadata.num_row_groups == 3


# ------------------------------------------------------- the compiled twin (cli/_csvtext.c)

def in_range(values: np.ndarray, decimals: int) -> np.ndarray:
    """``values`` with those the fixed-point text leaves to the numpy code (NaN,
    infinities, k = rint(v * 10**d) of 10**min(15, d + 8) or more, nonzero k below
    10**(d - 6)) replaced by ordinary ones, so that the compiled formatter writes them all."""
    with np.errstate(over="ignore", invalid="ignore"):
        k = np.abs(np.rint(values * 10.0 ** decimals))
    out = ~(k < 10.0 ** min(15, decimals + 8))
    if decimals > 6:
        out |= (k > 0) & (k < 10.0 ** (decimals - 6))
    return np.where(out, 0.25, values)


def in_range_chunk(rng: np.random.Generator, n: int) -> Samples:
    chunk = nasty_chunk(rng, n, top=1e12)
    line = np.where((chunk.line > -10 ** 8) & (chunk.line < 10 ** 8), chunk.line, 7)
    return Samples(in_range(chunk.t, TIME_DECIMALS), in_range(chunk.position, POSITION_DECIMALS),
                   *(in_range(v, DERIVATIVE_DECIMALS)
                     for v in (chunk.feed, chunk.accel, chunk.jerk, chunk.snap)), line)


def compiled_rows():
    from cli import output

    if output._csvtext is None:
        pytest.skip("cli/_csvtext.c is not built (or JOUNCE_KERNEL=numpy)")
    return output._csvtext.rows


@pytest.mark.parametrize("seed", range(3))
def test_compiled_csv_text_is_the_numpy_formatters_bytes(seed):
    from cli.output import _csv_columns, _numpy_block_text

    rows = compiled_rows()
    rng = np.random.default_rng(100 + seed)
    chunk = in_range_chunk(rng, 4000)
    groups = _csv_columns(chunk, "")
    text = rows([(np.ascontiguousarray(v), d) for v, d in groups])
    assert text is not None  # every value in range: the compiled code wrote them all
    assert text == bytes(_numpy_block_text(groups))
    assert text == reference_csv(chunk)
    # the edges of the range are among them: -0.0 and tiny negatives written as 0, 1e-6,
    # negative values, integer parts of 1e4 and up
    fields = text.replace(b"\n", b",").split(b",")
    assert b"0" in fields and b"0.000001" in fields and b"-0" not in fields
    assert sum(f.startswith(b"-") for f in fields) > 1000
    assert sum(len(f.split(b".")[0].lstrip(b"-")) >= 5 for f in fields) > 100


@pytest.mark.parametrize("value, decimals", [
    (math.nan, 6), (math.inf, 9), (-math.inf, 10), (1e8, 6), (-1e8, 6), (1e5, 10),
    (1e6, 9), (9.9e-7, 9), (-4e-7, 10), (1e15, 0)])
def test_compiled_csv_text_leaves_values_outside_its_range_to_numpy(value, decimals):
    rows = compiled_rows()
    column = np.array([[1.0], [value], [-2.0]])
    assert rows([(column, decimals)]) is None
    # the block then goes to the numpy code, which writes pyarrow's text for it
    from cli.output import _block_text

    text = bytes(_block_text([(column, decimals)]))
    assert text.split(b"\n")[0] == b"1" and text.split(b"\n")[2] == b"-2"
    assert text.split(b"\n")[1].decode() == shortest_text(float(np.round(value, decimals)) + 0.0)


def test_compiled_csv_text_at_the_edges_of_its_range():
    rows = compiled_rows()
    got = rows([(np.array([[99999999.9999994], [-0.0], [-4e-7], [5e-7], [1e-6], [0.1234565]]), 6),
                (np.array([[7], [-99999999], [0], [99999999], [-1], [10 ** 4]], dtype=np.int64), None)])
    # 5e-7 is a tie at six places that rounds to even (0); 0.1234565 lies just below its tie
    assert got == (b"99999999.999999,7\n0,-99999999\n0,0\n0,99999999\n0.000001,-1\n"
                   b"0.123456,10000\n")
    assert rows([(np.array([[0.0]]), 6), (np.array([[10 ** 8]], dtype=np.int64), None)]) is None


def test_compiled_csv_text_refuses_what_it_cannot_read():
    rows = compiled_rows()
    with pytest.raises(TypeError, match="2-d contiguous array of float64"):
        rows([(np.zeros((3, 2), dtype=np.float32), 6)])
    with pytest.raises(TypeError, match="2-d contiguous array of int64"):
        rows([(np.zeros((3, 1)), None)])
    with pytest.raises(ValueError, match="different row counts"):
        rows([(np.zeros((3, 1)), 6), (np.zeros((2, 1)), 6)])
    with pytest.raises(ValueError, match="decimals must lie in 0..15, got 16"):
        rows([(np.zeros((3, 1)), 16)])
    with pytest.raises(ValueError, match="not C-contiguous"):
        rows([(np.zeros((3, 2))[:, :1], 6)])  # not contiguous
