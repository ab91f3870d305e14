"""Which rotary axes (and the extruder axis) a program names, read ahead of running it.

What lives here: ``rotary_axes``, the letters ``a``, ``b``, ``c`` of the rotary axis words
(and ``e`` of the extruder axis, where it is enabled) a part program contains (in its own lines and in the subroutine files it calls), so that
a streaming writer can put their columns in its header before the first move is planned.
What does not: what the words mean (``interpreter``).

A line is parsed only if it holds one of the letters A, B, C at all (most CAM lines do
not), so a scan costs a small part of reading the program. A word counts wherever it
is, even in a branch that never runs: its column is then constant.
"""

from __future__ import annotations

import os
import re

from .parser import Block, LineParser
from .source import FileLines, Lines, TextLines

_CANDIDATE = re.compile(r"[abcABC]")
_CANDIDATE_E = re.compile(r"[abceABCE]")
_CALL = re.compile(r"^\s*o\s*<([^>]*)>\s*call", re.IGNORECASE)
_ROTARY = "ABC"


def _letters(lines: Lines, filename: str, found: set[str], calls: set[str],
             letters: str = _ROTARY) -> None:
    parser = LineParser(filename)
    candidate = _CANDIDATE_E if "E" in letters else _CANDIDATE
    for number, text in _candidate_lines(lines, candidate):
        call = _CALL.match(text)
        if call:
            calls.add(call[1].replace(" ", "").lower())
        block = parser.parse(text, number)
        if not isinstance(block, Block):
            continue
        found.update(c for c in letters if c in block.words)
        for item in block.dynamic or ():
            letter = getattr(item, "letter", None)
            if letter is not None and letter in letters:
                found.add(letter)


def _candidate_lines(lines: Lines, candidate: re.Pattern):
    """(number from 1, text) of the lines holding a match of ``candidate``, in order: one
    search over each chunk joined (most lines of a CAM program hold none of the letters,
    and a search per line cost most of the scan)."""
    before = 0  # lines in the chunks before this one
    while (chunk := lines.chunk()) is not None:
        text = "\n".join(chunk)
        index = start = 0  # a line of the chunk, and where it starts in ``text``
        while (match := candidate.search(text, start)) is not None:
            at = match.start()
            index += text.count("\n", start, at)
            yield before + index + 1, chunk[index]
            start = text.find("\n", at) + 1
            if start == 0:
                break
            index += 1
        before += len(chunk)


def rotary_axes(path: str | os.PathLike | None = None, text: str | None = None,
                search_path: tuple[str, ...] = (), extruder: bool = False) -> str:
    """The rotary axes (``"a"``, ``"b"``, ``"c"``, in that order) whose words appear in
    the program at ``path`` (or in ``text``), or in the subroutine files ``<name>.ngc``
    it calls from ``search_path`` (and its own directory); with ``extruder``, then
    ``"e"`` if E words appear. Raises ``OSError``."""
    letters = _ROTARY + "E" if extruder else _ROTARY
    found: set[str] = set()
    calls: set[str] = set()
    if text is not None:
        _letters(TextLines(text), "<string>", found, calls, letters)
        folders = list(search_path)
    else:
        lines = FileLines(path)
        try:
            _letters(lines, os.fspath(path), found, calls, letters)
        finally:
            lines.close()
        folders = list(search_path) + [os.path.dirname(os.fspath(path)) or "."]
    done: set[str] = set()
    while calls - done:
        name = min(calls - done)
        done.add(name)
        for folder in folders:
            candidate = os.path.join(folder, name + ".ngc")
            if os.path.isfile(candidate):
                lines = FileLines(candidate)
                try:
                    _letters(lines, candidate, found, calls, letters)
                finally:
                    lines.close()
                break
    return "".join(c.lower() for c in letters if c in found)
