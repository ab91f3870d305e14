"""G-code front end: RS274NGC part programs to path segments in mm.

Public API::

    parse_file(path) -> Program
    parse_text(text, filename="<string>") -> Program
    Program      (filename, segments, warnings, lines, inch, end_line)
    GCodeError   (.diagnostics: list[Diagnostic], at least one error)
    Diagnostic   (file, line, col, code, message, source, severity; caret_col)
    CODES        (every diagnostic code with its one-line meaning)

Reading goes text -> ``parser`` (which uses ``lexer``) -> blocks -> ``interpreter`` ->
``segments``. Syntax errors are collected over the whole file (one per line, up to
``parser.MAX_ERRORS``); the interpreter stops at the first semantic error. All of them
are raised together, in source order, as one ``GCodeError``.

What this package does not do: format diagnostics for people (``cli``), or anything
with time, speed limits or sampling (``planner``). See ``interpreter`` for exactly which
codes are supported; everything else is an error that names the construct.
"""

from __future__ import annotations

import gc
import os

from .diagnostics import CODES, Diagnostic, GCodeError
from .diagnostics import make as _make
from .interpreter import Interpreter, SemanticError, ends_program
from .parser import Parser, split_lines
from .program import Program

__all__ = ["CODES", "Diagnostic", "GCodeError", "Program", "parse_file", "parse_text"]


def parse_text(text: str, filename: str = "<string>") -> Program:
    """Read a whole part program from ``text``; raises ``GCodeError``.

    The cyclic garbage collector is paused while reading: a large program creates
    millions of objects, none of them in reference cycles, and the collector's passes
    over them would otherwise cost about a seventh of the time.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        return _parse(text, filename)
    finally:
        if enabled:
            gc.enable()


def _parse(text: str, filename: str) -> Program:
    lines = split_lines(text)
    parser = Parser(lines, filename)
    interp = Interpreter(filename)
    errors: list[Diagnostic] = []
    alive = True
    execute = interp.execute
    for block in parser:
        if block is None:
            alive = False
            continue
        if alive:
            try:
                execute(block)
            except SemanticError as error:
                errors.append(error.diagnostic)
                alive = False
            if interp.end_line is not None:
                break
        elif ends_program(block):
            break
    parse_errors = [d for d in parser.diagnostics if d.is_error]
    warnings = [d for d in parser.diagnostics if not d.is_error] + interp.warnings
    if errors or parse_errors:
        everything = sorted(errors + parse_errors, key=lambda d: (d.line, d.col))
        raise GCodeError(everything)
    if interp.end_line is None and parser.percent_end is None and lines:
        last = len(lines)
        warnings.append(_make(filename, last, 1, "W103", "program has no M2 or M30: it ends "
                              "at the end of the file (LinuxCNC requires one)", lines[-1],
                              severity="warning"))
    warnings.sort(key=lambda d: (d.line, d.col))
    return Program(filename=filename, segments=interp.segments, warnings=warnings,
                   lines=len(lines), inch=interp.inch_used, end_line=interp.end_line)


def parse_file(path: str | os.PathLike) -> Program:
    """Read the part program at ``path``; raises ``GCodeError`` or ``OSError``.

    The file is decoded as UTF-8, or as Latin-1 if it is not valid UTF-8 (older CAM
    posts write Latin-1 comments); a byte-order mark is ignored.
    """
    with open(path, "rb") as handle:
        data = handle.read()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    return parse_text(text, os.fspath(path))
