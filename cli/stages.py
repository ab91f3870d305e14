"""Reading a program and its first planning stages in a second process, for ``jounce plan``.

What lives here: ``prepared_elsewhere``, which streams what ``planner.lookahead.prepare``
makes of a program (read, interpreted, NURBS split, lines fitted to arcs, CAM noise
merged) from a second process started from the forkserver, so that on a machine with two
cores those stages run beside the corner blending, lookahead and sampling of the main
process. The stages depend on the segments alone, so the plan is the same either way
(bit for bit: the items cross as pickles of the very floats). The corners' candidate
blends (``planner.blend.corner_candidates``) are found by whichever process has time:
here while the main process is behind, else by the main process itself.
What does not: planning itself, or writing.

A long CAM program spends about half of its planning time in those stages.
A short program is read in the main process: starting the second one (about 0.3 s) would
cost it more than it gains (``ELSEWHERE_BYTES``).
"""

from __future__ import annotations

import os
import pickle
import queue
from pathlib import Path
from typing import Iterator

from .output import stop_process

# Programs of at least this size (bytes, about 10,000 lines) are read in a second process.
ELSEWHERE_BYTES = 256 * 1024
# Items per message, and messages waiting, at most (memory stays bounded).
_BATCH = 64
_DEPTH = 8


class PreparedElsewhere:
    """Iterate over ``prepare``'s items for ``program``, made in a second process.

    ``warnings`` holds the reader's warnings once the items are exhausted. An error of
    the reader or of the stages (``GCodeError`` with its diagnostics, ``OSError``, ...) is
    raised here at the point of the stream where it arose; if the process dies, a
    ``RuntimeError`` is. ``close`` (or leaving the iteration early) stops the process.
    """

    def __init__(self, program: Path, settings, limits, family: str, planning: dict):
        import multiprocessing

        context = multiprocessing.get_context("forkserver")
        self._items = context.Queue(maxsize=_DEPTH)
        self._process = context.Process(
            target=_prepare, args=(str(program), settings, limits, family, planning, self._items),
            name="jounce-reader", daemon=True)
        self._process.start()
        self.warnings: list = []

    def __iter__(self) -> Iterator:
        try:
            while True:
                kind, value = self._next()
                if kind == "items":
                    yield from value
                elif kind == "end":
                    self.warnings = value
                    return
                else:
                    raise value
        finally:
            self.close()

    def _next(self):
        while True:
            try:
                return self._items.get(timeout=0.5)
            except queue.Empty:
                if not self._process.is_alive():
                    try:  # it may have reported just before it ended
                        return self._items.get(timeout=0.5)
                    except queue.Empty:
                        return "error", RuntimeError(
                            f"the reading process ended with exit code {self._process.exitcode}")

    def close(self) -> None:
        stop_process(self._process)
        self._items.close()


def prepared_elsewhere(program: Path, settings, limits, family: str, planning: dict):
    """A ``PreparedElsewhere`` for a long ``program`` (``ELSEWHERE_BYTES``), else None."""
    try:
        if os.path.getsize(program) < ELSEWHERE_BYTES:
            return None
    except OSError:
        return None  # the main process reports it
    return PreparedElsewhere(program, settings, limits, family, planning)


def _prepare(program: str, settings, limits, family: str, planning: dict, items) -> None:
    """The second process: stream ``prepare``'s items to ``items`` in batches, then
    ``("end", warnings)``, or the batch before an error and ``("error", exception)``."""
    import gcode
    from planner.lookahead import prepare

    from .output import as_helper_process

    as_helper_process()
    batch: list = []
    try:
        with gcode.open_program(program, settings) as reader:
            # Corners' candidates are found here while the main process is behind (two
            # batches or more wait for it), else left to it: the two share that work.
            def now() -> bool:
                return items.qsize() >= 2

            for item in prepare(reader.segments(), limits, family, now=now, **planning):
                batch.append(item)
                if len(batch) >= _BATCH:
                    items.put(("items", batch))
                    batch = []
            items.put(("items", batch))
            items.put(("end", list(reader.warnings)))
    except Exception as error:  # noqa: BLE001 -- raised again in the main process
        items.put(("items", batch))
        try:
            pickle.dumps(error)
        except Exception:  # noqa: BLE001 -- an exception that cannot cross: its text does
            error = RuntimeError(f"{type(error).__name__}: {error}")
        items.put(("error", error))
