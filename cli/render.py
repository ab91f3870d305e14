"""Diagnostics to text for people: ``file:line:col: error[CODE]: message``.

What lives here: rendering of ``gcode.Diagnostic`` records (with the source line and a
caret under the offending column) and of plain error messages, honouring NO_COLOR.
What does not: detecting errors (the gcode package does that and hands over data).
"""

from __future__ import annotations

import os
import sys
from typing import TextIO


def _use_colour(stream: TextIO) -> bool:
    if "NO_COLOR" in os.environ:
        return False
    return hasattr(stream, "isatty") and stream.isatty()


def _style(text: str, code: str, colour: bool) -> str:
    return f"\x1b[{code}m{text}\x1b[0m" if colour else text


def render_diagnostic(diag, stream: TextIO | None = None) -> str:
    """Text for one diagnostic, ending in a newline.

    The caret line repeats the source line's leading tabs so that the caret sits under
    the offending column in any tab width.
    """
    colour = _use_colour(stream or sys.stderr)
    severity = getattr(diag, "severity", "error")
    head_colour = "1;31" if severity == "error" else "1;33"
    head = _style(f"{severity}[{diag.code}]", head_colour, colour)
    # line or column 0: not known (a machine file problem tomllib does not place)
    where = diag.file + (f":{diag.line}" if diag.line else "") + (
        f":{diag.col}" if diag.line and diag.col else "")
    text = f"{where}: {head}: {diag.message}\n"
    source = getattr(diag, "source", None)
    if source is not None and diag.line:
        number = str(diag.line)
        gutter = " " * len(number)
        text += f" {number} | {source}\n"
        if diag.col:
            prefix = "".join(c if c == "\t" else " " for c in source[: max(diag.col - 1, 0)])
            text += f" {gutter} | {prefix}{_style('^', '1;32', colour)}\n"
    return text


def render_error(message: str, stream: TextIO | None = None) -> str:
    """Text for an error that has no source position (bad option, unreadable file)."""
    colour = _use_colour(stream or sys.stderr)
    return f"{_style('error', '1;31', colour)}: {message}\n"
