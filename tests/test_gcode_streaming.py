"""Streaming: ``open_program(path).segments()`` in bounded memory, equal to ``parse_file``.

* The generator yields exactly the segments ``parse_file`` returns, in order, and then
  has the same ``warnings``, ``lines``, ``inch`` and ``end_line``.
* Iterating a 200,000-line program keeps the traced peak far below what a list of its
  segments takes (about 460 bytes each).
* An error surfaces as the same ``GCodeError`` (same diagnostics), after the segments
  before it.
* Line ends (LF, CRLF, lone CR), a byte-order mark, Latin-1 lines and chunk boundaries
  anywhere in the file give the same lines as reading the whole text.
"""

from __future__ import annotations

import random
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import gcode
from gcode.segments import Dwell, fields
from gcode.source import FileLines, split_lines

HERE = Path(__file__).resolve().parent
CASES = sorted((HERE / "gcode_cases" / "reference").glob("*.ngc"))


def _same_segments(a, b) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert type(x) is type(y) and x.line == y.line
        for name, value in fields(x).items():
            assert np.array_equal(value, getattr(y, name)), name


def _stream(path, **kwargs):
    reader = gcode.open_program(path, **kwargs)
    return list(reader.segments()), reader


def _cam_program(path: Path, lines: int, seed: int = 1) -> None:
    rng = random.Random(seed)
    with open(path, "w") as handle:
        handle.write("%\n(synthetic CAM program)\nG21 G90 G17\nG0 X0 Y0 Z5\nG1 Z-1 F600\n")
        for i in range(lines):
            if i % 997 == 0:
                handle.write(f"G2 X{rng.uniform(0, 100):.3f} Y{rng.uniform(0, 100):.3f} "
                             f"R80 (pass {i})\n")
            elif i % 7 == 0 or i % 997 == 1:
                handle.write(f"G1 X{rng.uniform(0, 100):.4f} Y{rng.uniform(0, 100):.4f} "
                             f"Z{rng.uniform(-2, 0):.3f}\n")
            else:
                handle.write(f"X{rng.uniform(0, 100):.3f} Y{rng.uniform(0, 100):.3f}\n")
        handle.write("M30\n%\n")


@pytest.mark.parametrize("path", CASES, ids=lambda p: p.name)
def test_streamed_segments_equal_parse_file_for_the_reference_cases(path):
    whole = gcode.parse_file(path)
    streamed, reader = _stream(path)
    _same_segments(streamed, whole.segments)
    assert (reader.warnings, reader.lines, reader.inch, reader.end_line) == (
        whole.warnings, whole.lines, whole.inch, whole.end_line)


def test_streamed_segments_equal_parse_file_across_many_batches(tmp_path):
    path = tmp_path / "cam.ngc"
    _cam_program(path, 5000)
    whole = gcode.parse_file(path)
    streamed, reader = _stream(path)
    _same_segments(streamed, whole.segments)
    assert reader.lines == whole.lines == 5000 + 7 and reader.end_line == 5000 + 6


def test_iterating_a_200k_line_program_keeps_memory_flat(tmp_path):
    path = tmp_path / "long.ngc"
    _cam_program(path, 200_000)
    # Tracing costs about five times the run time, so the second half is traced: a
    # reader that kept its segments would add 100,000 * 460 bytes = 46 MB in it.
    reader = gcode.open_program(path)
    count = 0
    try:
        for segment in reader.segments():
            count += 1
            if count == 100_000:
                tracemalloc.start()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert count == 200_000 + 2
    assert peak < 20e6, f"peak {peak / 1e6:.1f} MB"


def test_streamed_errors_carry_the_same_diagnostics_after_the_segments_before_them(tmp_path):
    text = ("G21\nG0 X1\nG1 X2 F100\nG1 X3\nG2 X4\nG1 X5\nG1 X$ (syntax error later)\n"
            "G1 Y&\nM2\n")
    path = tmp_path / "bad.ngc"
    path.write_text(text)
    with pytest.raises(gcode.GCodeError) as whole:
        gcode.parse_file(path)
    reader = gcode.open_program(path)
    seen = []
    with pytest.raises(gcode.GCodeError) as streamed:
        for segment in reader.segments():
            seen.append(segment)
    assert streamed.value.diagnostics == whole.value.diagnostics
    assert [d.code for d in streamed.value.diagnostics] == ["E401", "E102", "E102"]
    assert [s.line for s in seen] == [2, 3, 4]


def test_a_syntax_error_stops_the_stream_where_it_is_reached(tmp_path):
    path = tmp_path / "bad.ngc"
    path.write_text("G0 X1\nG0 X2\nG0 X3 X4\nG0 X5\nM2\n")
    reader = gcode.open_program(path)
    seen = []
    with pytest.raises(gcode.GCodeError) as caught:
        for segment in reader.segments():
            seen.append(segment.line)
    assert seen == [1, 2]
    assert [(d.code, d.line) for d in caught.value.diagnostics] == [("E106", 3)]


@pytest.mark.parametrize("ending", [b"\n", b"\r\n", b"\r"])
@pytest.mark.parametrize("chunk", [1, 7, 64, 1 << 20])
def test_line_ends_bom_latin1_and_chunk_boundaries_give_the_lines_of_the_whole_text(
        tmp_path, monkeypatch, ending, chunk):
    monkeypatch.setattr(FileLines, "CHUNK", chunk)
    body = [b"%", b"(caf\xe9 latin-1)", b"G21 G1 X1 F100 (\xc3\xa9 utf-8)", b"", b"G4 P1",
            b"M2", b"%", b"tail"]
    data = b"\xef\xbb\xbf" + ending.join(body) + ending
    path = tmp_path / "ends.ngc"
    path.write_bytes(data)
    lines = list(FileLines(path))
    assert len(lines) == len(body) and lines[1] == "(caf\xe9 latin-1)"
    assert lines[2] == "G21 G1 X1 F100 (\xe9 utf-8)"
    expected = gcode.parse_text("\n".join(lines) + "\n", str(path))
    streamed, reader = _stream(path)
    _same_segments(streamed, expected.segments)
    assert reader.lines == len(body) and reader.warnings == expected.warnings


@pytest.mark.parametrize("data,count", [
    (b"", 0), (b"\n", 1), (b"a", 1), (b"a\n", 1), (b"a\r", 1), (b"a\r\n", 1), (b"a\r\r\n", 2),
    (b"a\n\rb", 3), (b"\r\r", 2), (b"a\r\nb", 2)])
def test_counting_the_unread_lines_agrees_with_splitting_them(tmp_path, monkeypatch, data,
                                                               count):
    path = tmp_path / "count.ngc"
    path.write_bytes(data)
    assert len(split_lines(data.decode())) == count
    for chunk in (1, 2, 3, 1 << 20):
        monkeypatch.setattr(FileLines, "CHUNK", chunk)
        assert FileLines(path).count_rest() == count
        assert len(list(FileLines(path))) == count


def test_lines_after_the_program_end_are_counted_not_read(tmp_path):
    path = tmp_path / "end.ngc"
    path.write_text("G0 X1\nM2\nthis is not G-code at all $$$\n" + "G0 X9\n" * 10)
    streamed, reader = _stream(path)
    assert [s.line for s in streamed] == [1] and reader.end_line == 2 and reader.lines == 13


def test_segments_can_be_iterated_only_once_and_the_reader_closes_its_file(tmp_path):
    path = tmp_path / "once.ngc"
    path.write_text("G0 X1\nG4 P0.5\nM2\n")
    with gcode.open_program(path) as reader:
        segments = list(reader.segments())
        assert isinstance(segments[1], Dwell)
        with pytest.raises(RuntimeError):
            list(reader.segments())
    early = gcode.open_program(path)
    next(iter(early.segments()))
    early.close()


def test_read_text_streams_a_string_like_parse_text():
    text = "G21\nG1 X1 F60\nG2 X3 R1\nM2\n"
    reader = gcode.read_text(text, "s.ngc")
    _same_segments(list(reader.segments()), gcode.parse_text(text, "s.ngc").segments)
