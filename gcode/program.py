"""The result of reading a part program.

What lives here: ``Program``, the record handed to the planner. What does not: how it
is produced (``parser`` and ``interpreter``) or planned (``planner``).
"""

from __future__ import annotations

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
