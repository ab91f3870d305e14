"""Exit codes and ``Failure``, the exception every command raises to stop with a message.

What lives here: the documented exit codes and ``Failure``. What does not: turning a
``Failure`` into text and an exit status (``main``). Kept apart from ``main`` so that the
modules ``main`` registers (and worker processes) can import it without a cycle.
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_PROGRAM = 1
EXIT_USAGE = 2
EXIT_IO = 3
EXIT_INTERRUPTED = 130


class Failure(Exception):
    """A failure to report without a traceback: a message and an exit code.

    ``diagnostics`` are records with ``file``, ``line``, ``col``, ``code``, ``message``
    and ``source`` (``gcode.Diagnostic``, ``planner.limits.MachineFileError``), rendered
    with the source line and a caret.
    """

    def __init__(self, message: str, code: int = EXIT_PROGRAM, diagnostics=()):
        super().__init__(message)
        self.code = code
        self.diagnostics = list(diagnostics)
