"""G-code front end: RS274NGC part programs to path segments in mm.

Public API::

    parse_file(path) -> Program
    parse_text(text, filename="<string>") -> Program
    open_program(path) -> ProgramReader            (streaming, bounded memory)
    read_text(text, filename="<string>") -> ProgramReader
    Program      (filename, segments, warnings, lines, inch, end_line)
    ProgramReader (.segments() generator; then warnings, lines, inch, end_line)
    GCodeError   (.diagnostics: list[Diagnostic], at least one error)
    Diagnostic   (file, line, col, code, message, source, severity; caret_col)
    CODES        (every diagnostic code with its one-line meaning)

Reading goes ``source`` lines -> ``parser`` (which uses ``lexer``) -> blocks ->
``interpreter`` -> ``segments``, driven by ``runner`` one line at a time. Syntax errors are collected over the whole file (one per line, up to
``parser.MAX_ERRORS``); the interpreter stops at the first semantic error. All of them
are raised together, in source order, as one ``GCodeError``.

What this package does not do: format diagnostics for people (``cli``), or anything
with time, speed limits or sampling (``planner``). See ``interpreter`` for exactly which
codes are supported; everything else is an error that names the construct.
"""

from __future__ import annotations

import os

from .diagnostics import CODES, Diagnostic, GCodeError
from .interpreter import Interpreter
from .parser import Parser, split_lines  # noqa: F401 - used by tests and tools
from .program import Program, ProgramReader
from .runner import Run
from .source import FileLines, TextLines

__all__ = ["CODES", "Diagnostic", "GCodeError", "Program", "ProgramReader", "open_program",
           "parse_file", "parse_text", "read_text"]


def open_program(path: str | os.PathLike) -> ProgramReader:
    """Start reading the part program at ``path``, line by line; raises ``OSError``.

    Each line is decoded as UTF-8, or as Latin-1 if it is not valid UTF-8 (older CAM
    posts write Latin-1 comments); a byte-order mark is ignored. Memory stays bounded
    whatever the length of the file: iterate over ``.segments()``.
    """
    filename = os.fspath(path)
    return ProgramReader(Run(FileLines(path), filename, Interpreter(filename)))


def read_text(text: str, filename: str = "<string>") -> ProgramReader:
    """Start reading a part program held in ``text`` (see ``open_program``)."""
    return ProgramReader(Run(TextLines(text), filename, Interpreter(filename)))


def parse_text(text: str, filename: str = "<string>") -> Program:
    """Read a whole part program from ``text``; raises ``GCodeError``."""
    return read_text(text, filename).read()


def parse_file(path: str | os.PathLike) -> Program:
    """Read the whole part program at ``path``; raises ``GCodeError`` or ``OSError``.

    Decoding as in ``open_program``.
    """
    with open_program(path) as reader:
        return reader.read()
