"""The result of reading a part program, whole or as a stream.

What lives here: ``Program``, the record handed to the planner, and ``ProgramReader``,
which yields the same segments one at a time in bounded memory. What does not: how they
are produced (``runner``, ``parser``, ``interpreter``) or planned (``planner``).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

from .diagnostics import Diagnostic
from .segments import Segment


@dataclass
class Program:
    """A part program as segments in machine units (mm, mm/s, s).

    ``segments`` are in program order; ``warnings`` hold warning diagnostics; ``lines``
    is the number of source lines; ``inch`` is True if the program ever selected G20;
    ``end_line`` is the line of the M2 or M30 that ended it (None if it ran to the end
    of the file or to a closing ``%``).
    """

    filename: str
    segments: list[Segment] = field(default_factory=list)
    warnings: list[Diagnostic] = field(default_factory=list)
    lines: int = 0
    inch: bool = False
    end_line: int | None = None


class ProgramReader:
    """A part program being read: ``segments()`` yields its segments as they are made.

    Made by ``gcode.open_program`` (a file, read line by line) or ``gcode.read_text``.
    ``segments()`` may be iterated once; it raises ``GCodeError`` when it reaches the
    first error, after yielding every segment before it (the error carries the syntax
    errors of the whole file, as ``parse_file`` reports them). After it is exhausted (or
    has raised), ``warnings``, ``lines``, ``inch`` and ``end_line`` are those of the
    ``Program`` that ``parse_file`` would return. Use it as a context manager, or call
    ``close()``, to close the file early.
    """

    def __init__(self, run):
        self._run = run
        self._started = False
        self.filename: str = run.filename

    def segments(self) -> Iterator[Segment]:
        if self._started:
            raise RuntimeError("ProgramReader.segments() can be iterated only once")
        self._started = True
        for batch in self._run.batches():
            yield from batch

    def read(self) -> Program:
        """All the segments as a ``Program``; raises ``GCodeError``."""
        if self._started:
            raise RuntimeError("ProgramReader.read() after segments() was started")
        self._started = True
        segments: list[Segment] = []
        for batch in self._run.batches(own_consumer=True):
            segments.extend(batch)
        return Program(filename=self.filename, segments=segments, warnings=self.warnings,
                       lines=self.lines, inch=self.inch, end_line=self.end_line)

    @property
    def warnings(self) -> list[Diagnostic]:
        return self._run.warnings

    @property
    def lines(self) -> int:
        return self._run.lines

    @property
    def inch(self) -> bool:
        return self._run.inch

    @property
    def end_line(self) -> int | None:
        return self._run.end_line

    def close(self) -> None:
        self._run.source.lines.close()

    def __enter__(self) -> ProgramReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
