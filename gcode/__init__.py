"""G-code front end: RS274NGC part programs to path segments in mm.

Public API::

    parse_file(path, settings=None) -> Program
    parse_text(text, filename="<string>", settings=None) -> Program
    open_program(path, settings=None) -> ProgramReader   (streaming, bounded memory)
    read_text(text, filename="<string>", settings=None) -> ProgramReader
    Settings     (work offsets, G92, G28/G30 positions, tool table, ...: ``settings``)
    ToolEntry, read_tool_table(path, units="mm")
    rotary_axes(path) -> "", "a", "ac", ...: the rotary axes a program names
    Program      (filename, segments, warnings, lines, inch, end_line)
    ProgramReader (.segments() generator; then warnings, lines, inch, end_line)
    GCodeError   (.diagnostics: list[Diagnostic], at least one error)
    Diagnostic   (file, line, col, code, message, source, severity; caret_col)
    CODES        (every diagnostic code with its one-line meaning)

Reading goes ``source`` lines -> ``parser`` (which uses ``lexer`` and ``expr``) ->
blocks -> ``interpreter`` (with ``params`` and ``cycles``) -> ``segments``, driven by
``runner`` one line at a time, except that runs of plain CAM lines (G0/G1 X Y Z F) are
recognised by ``bulk`` and executed together by ``Interpreter.run_cam``, with the same
result; ``control`` runs o-word subroutines and loops, keeping only the lines they come
back to, so a plain CAM program streams in constant memory.
Syntax errors are collected over the whole file (one per line, up to
``parser.MAX_ERRORS``); the interpreter stops at the first semantic error. All of them
are raised together, in source order, as one ``GCodeError`` (a stream raises it when it
reaches the first error, after yielding the segments before it).

Segments are in machine coordinates: the work, G92 and tool offsets are applied, with
their initial values from ``Settings`` (all zero by default, as in LinuxCNC with an
empty parameter file).

What this package does not do: format diagnostics for people (``cli``), or anything
with time, speed limits or sampling (``planner``). See ``interpreter`` for exactly which
codes are supported; everything else is an error that names the construct.
"""

from __future__ import annotations

import os

from .axes import rotary_axes
from .diagnostics import CODES, Diagnostic, GCodeError
from .interpreter import Interpreter
from .parser import Parser, split_lines  # noqa: F401 - used by tests and tools
from .program import Program, ProgramReader
from .runner import Run
from .settings import Settings, ToolEntry, read_tool_table
from .source import FileLines, TextLines

__all__ = ["CODES", "Diagnostic", "GCodeError", "Program", "ProgramReader", "Settings",
           "ToolEntry", "open_program", "parse_file", "parse_text", "read_text",
           "read_tool_table", "rotary_axes"]


def _run(lines, filename: str, settings: Settings | None) -> Run:
    settings = settings if settings is not None else Settings()
    return Run(lines, filename, Interpreter(filename, settings=settings),
               max_iterations=settings.max_loop_iterations)


def open_program(path: str | os.PathLike, settings: Settings | None = None) -> ProgramReader:
    """Start reading the part program at ``path``, line by line; raises ``OSError``.

    Each line is decoded as UTF-8, or as Latin-1 if it is not valid UTF-8 (older CAM
    posts write Latin-1 comments); a byte-order mark is ignored. Memory stays bounded
    whatever the length of the file: iterate over ``.segments()``.
    """
    return ProgramReader(_run(FileLines(path), os.fspath(path), settings))


def read_text(text: str, filename: str = "<string>",
              settings: Settings | None = None) -> ProgramReader:
    """Start reading a part program held in ``text`` (see ``open_program``)."""
    return ProgramReader(_run(TextLines(text), filename, settings))


def parse_text(text: str, filename: str = "<string>",
               settings: Settings | None = None) -> Program:
    """Read a whole part program from ``text``; raises ``GCodeError``."""
    return read_text(text, filename, settings).read()


def parse_file(path: str | os.PathLike, settings: Settings | None = None) -> Program:
    """Read the whole part program at ``path``; raises ``GCodeError`` or ``OSError``.

    Decoding as in ``open_program``; ``settings`` as in ``gcode.settings``.
    """
    with open_program(path, settings) as reader:
        return reader.read()
