"""Running a program: source lines through the parser and the interpreter, in batches.

What lives here: ``Run``, one reading of one program. It pulls lines from a
``source.Lines`` as it needs them, parses each line once, hands blocks to the
``interpreter`` and yields the segments it emits in batches, so that a program of any
length goes through in bounded memory. Where it reads straight on, it scans windows of
lines with ``bulk.CamScan`` and hands runs of plain CAM lines to
``Interpreter.run_cam`` whole; a line a run stops at, and every other line, goes through
the parser and ``Interpreter.execute`` (so every diagnostic is the per-line path's). After the first error it keeps reading the rest of
the file for syntax errors only (as ``parse_file`` always has) and raises them all
together as one ``GCodeError``. What does not live here: the meaning of words and codes
(``interpreter``), the syntax of a line (``parser``).
"""

from __future__ import annotations

import gc
from collections import deque
from collections.abc import Iterator
from itertools import islice
from operator import length_hint

from .diagnostics import Diagnostic, GCodeError
from .diagnostics import make as _make
from . import parser as parser_module
from .bulk import CamScan, Shapes
from .interpreter import Interpreter, SemanticError, ends_program
from .control import EOF, Flow, Halt
from .parser import END, ERROR, Block, Control, LineParser, Subprogram
from .source import Lines

#: Segments per batch: large enough that the per-batch cost vanishes, small enough that
#: a batch is a few hundred kilobytes.
BATCH = 512


#: Runs of plain CAM lines (``bulk``) are read together: in windows of this many lines,
#: runs of at least ``MIN_RUN`` lines (shorter ones cost more in numpy than line by line).
#: ``BULK`` False reads every line on its own (tests compare the two).
BULK = True
WINDOW = 8192
MIN_RUN = 16
#: While the interpreter is not ready for bulk runs, lines between two checks.
READY_CHECK = 32
#: A window with fewer than one line in this many for bulk runs is not worth its scan:
#: the next this-many windows' worth of lines go one by one.
SPARSE = 8

_MISSING = object()


class Source:
    """Parsed source lines by number, read from ``lines`` as they are first asked for.

    ``get(n)`` returns the parsed item of line ``n`` (see ``parser.LineParser.parse``) or
    ``EOF``. Lines are asked for in order, except that control flow goes back to lines it
    asked to keep: subroutine bodies (``perm``, for the whole run) and, while
    ``keeping`` is above zero, every line read (``kept``: the lines of open loops, and
    lines read ahead while searching for a subroutine). A kept line is dropped once it
    has been given out with nothing keeping it, so a program without loops holds no
    lines at all.
    """

    def __init__(self, lines: Lines, parser: LineParser):
        self.lines = lines
        self.parse = parser.parse
        self.next = 1  # the next line number to read from ``lines``
        self.keeping = 0
        self.kept: dict[int, object] = {}
        self.perm: dict[int, object] = {}
        self.last_text = ""  # the text of the last line read
        self._list: list[str] = []  # the current chunk
        self._iter: Iterator[str] = iter(())  # the rest of it
        self._next_text = self._iter.__next__

    def release(self, upto: int) -> None:
        """One keeper less; with none left, drop the kept lines before line ``upto``."""
        self.keeping -= 1
        if not self.keeping and self.kept:
            for n in [n for n in self.kept if n < upto]:
                del self.kept[n]

    def text(self) -> str | None:
        """The text of line ``next``, unparsed, and move on (None at the end of the file)."""
        try:
            text = self._next_text()
        except StopIteration:
            text = self._refill()
            if text is None:
                return None
        self.next += 1
        self.last_text = text
        return text

    def _refill(self) -> str | None:
        it = self.chunk()
        return None if it is None else self._next_text()

    def chunk(self) -> Iterator[str] | None:
        """The iterator over the unread lines of the current chunk, from line ``next``.

        Reads the next chunk when this one is done; None at the end of the file. Whoever
        takes lines from it directly must update ``next`` and ``last_text``.
        """
        it = self._iter
        if length_hint(it):
            return it
        while (lines := self.lines.chunk()) is not None:
            if lines:
                self._list = lines
                self._iter = it = iter(lines)
                self._next_text = it.__next__
                return it
        self._iter = iter(())
        self._next_text = self._iter.__next__
        return None

    def pending(self) -> tuple[list[str], int] | None:
        """The current chunk and the index in it of line ``next`` (see ``chunk``)."""
        it = self.chunk()
        if it is None:
            return None
        lines = self._list
        return lines, len(lines) - length_hint(it)

    def skip(self, count: int) -> None:
        """Drop ``count`` lines of the current chunk, taken directly (see ``chunk``)."""
        deque(islice(self._iter, count), maxlen=0)

    def get(self, n: int):
        if n == self.next:
            try:
                text = self._next_text()
            except StopIteration:
                text = self._refill()
                if text is None:
                    return EOF
            self.next = n + 1
            self.last_text = text
            item = self.parse(text, n)
            if self.keeping:
                self.kept[n] = item
            return item
        if n > self.next:
            return self._skip_to(n)
        item = self.perm.get(n, _MISSING)
        if item is not _MISSING:
            return item
        return self.kept.get(n, EOF) if self.keeping else self.kept.pop(n, EOF)

    def count_rest(self) -> int:
        """Consume the lines not yet read; returns how many there were."""
        rest = sum(1 for _ in self._iter)
        return rest + self.lines.count_rest()

    def _skip_to(self, n: int):
        item = EOF
        while self.next <= n:
            item = self.get(self.next)
            if item is EOF:
                break
        return item


class Run:
    """One reading of a program from ``lines``; iterate over ``batches()`` once.

    After the batches are exhausted: ``warnings`` (sorted), ``lines`` (source lines in
    the file), ``inch``, ``end_line``. ``batches()`` raises ``GCodeError`` after yielding
    the segments that came before the first error.
    """

    def __init__(self, lines: Lines, filename: str, interpreter: Interpreter | None = None,
                 max_iterations: int = 1_000_000):
        self.filename = filename
        self.parser = LineParser(filename)
        self.source = Source(lines, self.parser)
        self.interp = interpreter if interpreter is not None else Interpreter(filename)
        self.flow = Flow(self, max_iterations)
        self.warnings: list[Diagnostic] = []
        self.lines = 0

    @property
    def inch(self) -> bool:
        return self.interp.inch_used

    @property
    def end_line(self) -> int | None:
        return self.interp.end_line

    def batches(self, own_consumer: bool = False) -> Iterator[list]:
        """Lists of segments in order. ``own_consumer``: the caller only collects them
        (``ProgramReader.read``), so the garbage collector stays paused across the yields
        too; otherwise it runs while the consumer has a batch."""
        enabled = gc.isenabled()
        try:
            yield from self._batches(enabled and not own_consumer)
        finally:
            if enabled:
                gc.enable()

    def _batches(self, gc_enabled: bool) -> Iterator[list]:
        # The cyclic garbage collector is paused while reading (but not while the consumer
        # runs): a large program creates millions of objects, none of them in reference
        # cycles, and the collector's passes over them would cost about a seventh of the time.
        gc.disable()
        interp = self.interp
        source = self.source
        get = source.get
        execute = interp.execute
        segments = interp.segments
        parse = self.parser.parse
        flow = self.flow
        block_class = Block
        batch = BATCH
        parser = self.parser
        cam_ready = interp.cam_ready
        run_cam = interp.run_cam
        bulk_on = BULK and interp.fast
        scan = scan_of = None
        rest_until = 0  # no windows scanned before this line
        shapes = Shapes(parser_module._CAM_LINE)
        error: Diagnostic | None = None
        item = None
        pc = 1
        while True:
            if pc == source.next and not source.keeping:
                # Reading straight on, nothing to come back to: take the lines from the
                # chunk here (the plain CAM path), until a line that is not a block.
                # Runs of plain CAM lines go through ``bulk`` and ``Interpreter.run_cam``
                # together; every other line, and the line that stops a run, one by one.
                got = source.pending()
                if got is None:
                    item = EOF
                    break
                lines, first = got
                i = first
                end = len(lines)
                n = pc
                stop = False
                item = None
                while i < end:
                    limit = end
                    if bulk_on and parser.started and cam_ready() and n >= rest_until:
                        if scan is None or scan_of is not lines or not (
                                scan.first <= i < scan.first + scan.count):
                            scan = CamScan(lines, i, min(WINDOW, end - i), shapes, MIN_RUN)
                            scan_of = lines
                            if scan.taken * SPARSE < scan.count:  # hardly a CAM program
                                rest_until = n + SPARSE * scan.count
                        k = i - scan.first
                        start, stop_at = scan.next_run(k)
                        if start == k:
                            ran = run_cam(scan, k, stop_at, n)
                            i += ran
                            n += ran
                            if len(segments) >= batch:
                                source.next = n  # the consumer may look (tests do)
                                yield from self._hand_over(gc_enabled)
                                segments = interp.segments
                            if ran == stop_at - k:
                                continue
                            limit = i + 1  # the line that stopped the run
                        else:  # one by one up to the next run (or the window's end)
                            limit = scan.first + start
                    elif bulk_on:
                        limit = min(end, i + READY_CHECK)
                    for i in range(i, limit):
                        text = lines[i]
                        item = parse(text, n)
                        n += 1
                        if item is None:
                            continue
                        if item.__class__ is not block_class:
                            break
                        try:
                            execute(item)
                        except SemanticError as failure:
                            error = failure.diagnostic
                            stop = True
                            break
                        if interp.end_line is not None:
                            stop = True
                            break
                        if len(segments) >= batch:
                            source.next = n  # the consumer may look (tests do)
                            yield from self._hand_over(gc_enabled)
                            segments = interp.segments
                    else:
                        i = limit
                        item = None
                        continue
                    i += 1
                    break
                source.skip(i - first)
                source.next = pc = n
                if i > first:
                    source.last_text = lines[i - 1]
                if stop:
                    break
                if item is None:
                    continue  # the chunk is done: the next one
            else:
                item = get(pc)
                pc += 1
                if item is None:
                    continue
                if item.__class__ is Block:
                    try:
                        execute(item)
                    except SemanticError as failure:
                        error = flow.locate(failure.diagnostic, pc - 1)  # maybe a sub file
                        break
                    if interp.end_line is not None:
                        break
                    if len(segments) >= BATCH:
                        yield from self._hand_over(gc_enabled)
                        segments = interp.segments
                    continue
            if item.__class__ is Control or item.__class__ is Subprogram:
                if source.keeping:
                    source.kept.setdefault(pc - 1, item)
                key = pc - 1
                try:
                    pc = flow.step(item, pc)
                except SemanticError as failure:
                    error = flow.locate(failure.diagnostic, key)
                    break
                except Halt as halt:
                    item = halt.item
                    break
                segments = interp.segments  # the rest of a M98/M99 line may have run
            else:  # EOF, END or ERROR
                break
        if error is None and item is not ERROR and interp.end_line is None:
            try:
                interp.finish(source.next - 1, source.last_text)
            except SemanticError as failure:
                error = failure.diagnostic
        broken = error is not None or item is ERROR
        if broken:
            self._check_rest()
        self.lines = source.next - 1 + source.count_rest()
        source.lines.close()
        interp.segments = []
        parser = self.parser
        parse_errors = [d for d in parser.diagnostics if d.is_error]
        warnings = [d for d in parser.diagnostics if not d.is_error] + interp.warnings
        if (not broken and interp.end_line is None and parser.percent_end is None
                and self.lines):
            last = self.lines
            warnings.append(_make(self.filename, last, 1, "W103", "program has no M2 or M30: "
                                  "it ends at the end of the file (LinuxCNC requires one)",
                                  source.last_text, severity="warning"))
        warnings.sort(key=lambda d: (d.line, d.col))
        self.warnings = warnings
        if segments:
            if gc_enabled:
                gc.enable()
            yield segments
        if broken:
            errors = parse_errors + ([error] if error is not None else [])
            raise GCodeError(sorted(errors, key=lambda d: (d.line, d.col)))

    def _hand_over(self, gc_enabled: bool) -> Iterator[list]:
        """Yield the segments made so far; the garbage collector runs (if it was on)
        while the consumer has them."""
        segments = self.interp.segments
        self.interp.segments = []
        if gc_enabled:
            gc.enable()
        yield segments
        gc.disable()

    def _check_rest(self) -> None:
        """Parse the lines not yet read for syntax errors only, as far as a program end."""
        source = self.source
        parser = self.parser
        parse = parser.parse
        while True:
            n = source.next
            text = source.text()
            if text is None:
                break
            if parser.full:
                parser.too_many(n, text)
                break
            item = parse(text, n)
            if item is END or (item.__class__ is Block and ends_program(item)):
                break
