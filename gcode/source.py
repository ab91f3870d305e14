"""Source lines: a part program's text, one line at a time, without holding it all.

What lives here: splitting text or a file into lines (at ``\\n``, ``\\r\\n`` or a lone
``\\r``, as editors count them), decoding a file's bytes line by line, and counting the
lines left unread. What does not: what is on a line (``lexer``, ``parser``).

A file is read in buffered binary lines and each line is decoded on its own: as UTF-8,
or as Latin-1 if it is not valid UTF-8 (older CAM posts write Latin-1 comments). A
byte-order mark at the start of the file is dropped. Memory does not grow with the
length of the file.
"""

from __future__ import annotations

import os
from collections.abc import Iterator


def split_lines(text: str) -> list[str]:
    """Source lines without their line ends; a final line end does not start a line.

    Lines end at ``\\n``, ``\\r\\n`` or a lone ``\\r``, as editors count them (form
    feeds and the other characters ``str.splitlines`` also breaks at do not end a line).
    A byte-order mark at the start is dropped.
    """
    if text.startswith("\ufeff"):
        text = text[1:]
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return lines


def _count_line_ends(data: bytes) -> int:
    return data.count(b"\n") + data.count(b"\r") - data.count(b"\r\n")


class Lines:
    """Source lines in chunks: ``chunk()`` gives the next list of lines, None at the end.

    Lines come without their line ends. ``count_rest()`` consumes the lines not yet
    given and returns how many there were.
    """

    def chunk(self) -> list[str] | None:  # pragma: no cover - abstract
        raise NotImplementedError

    def count_rest(self) -> int:  # pragma: no cover - abstract
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __iter__(self) -> Iterator[str]:
        while (lines := self.chunk()) is not None:
            yield from lines


class TextLines(Lines):
    """The lines of a string (``split_lines``), as one chunk."""

    def __init__(self, text: str):
        self._lines: list[str] | None = split_lines(text)

    def chunk(self) -> list[str] | None:
        lines, self._lines = self._lines, None
        return lines

    def count_rest(self) -> int:
        lines, self._lines = self._lines, None
        return len(lines) if lines is not None else 0


class FileLines(Lines):
    """The lines of the file at ``path``, read about a megabyte at a time.

    A chunk always ends just after a ``\n``, so that no line end (``\r\n``) and no
    UTF-8 character is cut in two.
    """

    CHUNK = 1 << 20

    def __init__(self, path: str | os.PathLike):
        self._handle = open(path, "rb")  # noqa: SIM115 - closed by close() or at the end
        self._carry = b""  # the start of a line whose end has not been read yet
        if self._handle.read(3) != b"\xef\xbb\xbf":
            self._handle.seek(0)

    def chunk(self) -> list[str] | None:
        handle = self._handle
        if handle is None:
            return None
        data = self._carry
        while True:
            more = handle.read(self.CHUNK)
            data += more
            cut = data.rfind(b"\n") + 1
            if cut or not more:
                break
        if more:
            data, self._carry = data[:cut], data[cut:]
        else:
            self._carry = b""
            self.close()
            if not data:
                return None
        try:
            return split_lines(data.decode("utf-8"))
        except UnicodeDecodeError:
            return [_decode(line) for line in _split_bytes(data)]

    def count_rest(self) -> int:
        handle = self._handle
        if handle is None:
            return 0
        data = self._carry
        self._carry = b""
        count = 0
        last = b""
        while True:
            more = handle.read(self.CHUNK)
            data += more
            if not data:
                break
            # Hold back a final CR: it may be the first half of a CRLF.
            keep = data[-1:] == b"\r" and bool(more)
            body, data = (data[:-1], b"\r") if keep else (data, b"")
            count += _count_line_ends(body)
            last = body[-1:] or last
            if not more:
                break
        if last not in (b"", b"\n", b"\r"):
            count += 1  # a last line with no line end
        self.close()
        return count

    def close(self) -> None:
        if self._handle is not None:
            self._handle.close()
            self._handle = None


def _decode(data: bytes) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def _split_bytes(data: bytes) -> list[bytes]:
    """``split_lines`` for bytes."""
    if b"\r" in data:
        data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    lines = data.split(b"\n")
    if lines and lines[-1] == b"":
        lines.pop()
    return lines
