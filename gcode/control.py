"""O-word control flow: subroutines, conditionals and loops, as LinuxCNC runs them.

What lives here: ``Flow``, which runs the o-word lines (``parser.Control``) of one
program -- it keeps the subroutine table, the call stack and the open conditionals and
loops, and moves the line counter. What does not: reading lines (``runner.Source``,
which keeps the lines a loop or subroutine will come back to), parameters (``params``)
and what any other line means (``interpreter``).

Semantics (LinuxCNC 2.9, each checked with rs274):

* O-words are labels: ``o100 if`` ... ``o100 endif``; a statement is matched with the
  next statement of the same label. ``o100``, ``o0100`` and ``o[100]`` are one label;
  ``o<name>`` labels are case-insensitive.
* ``sub`` ... ``endsub`` defines a subroutine where it stands (its body is skipped);
  ``call [a] [b] ...`` runs it with ``#1``-``#30`` set from the arguments (at most 30, the
  rest 0) and its own named locals; ``endsub [v]`` or ``return [v]`` ends it, setting
  ``#<_value>`` to v and ``#<_value_returned>`` to 1 (0 without v). A call of a
  subroutine not yet defined searches forward in the file for it (even past M2); at
  most 9 calls may be active. A ``sub`` inside a ``sub`` is an error, as is defining a
  label twice.
* ``if [c]`` / ``elseif [c]`` / ``else`` / ``endif``; ``while [c]`` ... ``endwhile``;
  ``do`` ... ``while [c]``; ``repeat [n]`` ... ``endrepeat`` (n truncated, n <= 0 runs
  the body no times); ``break`` and ``continue`` name their loop. A condition is true
  when it is not 0.
* Fanuc-style subprograms (LinuxCNC 2.9): ``M98 P<n> [L<k>]`` runs the lines after the
  label line ``O<n>`` (found from the call onwards) up to ``M99``, k times; they share the
  caller's parameters. A bare ``O<n>`` line reached in sequence is a program number and
  is ignored (W106).
* A call of a subroutine not yet defined reads it from ``<name>.ngc`` in
  ``Settings.subroutine_path`` or the program's own folder when there is one (before a
  definition further on in the program, as rs274 does), as LinuxCNC does with its
  SUBROUTINE_PATH (rs274 without an INI file looks in its working directory instead of
  the program's folder); the file holds ``o<name> sub`` ... ``o<name> endsub``.
  Its lines keep their own numbers (in the setpoints' ``line`` column too) and its
  diagnostics name that file.
* A loop that never ends would hang: after ``Settings.max_loop_iterations`` jumps back
  (over the whole program) reading stops with an error (E505). LinuxCNC has no such
  limit.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

from . import diagnostics as D
from .expr import EvalError, Expr
from .interpreter import SemanticError
from .lexer import OWord
from .parser import END, ERROR, Block, Control, Subprogram

EOF = "eof"
#: Keys of one subroutine file's lines are this far apart (below the program's lines).
EXTERNAL_LINES = 1 << 40
MAX_CALL_DEPTH = 9  # rs274ngc: "Too many subroutine levels" for the tenth
MAX_ARGS = 30

_CLOSERS = {"while": ("endwhile",), "do": ("while",), "repeat": ("endrepeat",)}


class Halt(Exception):
    """Reading ended inside a control statement; ``item`` is ``EOF``, ``END`` or ``ERROR``."""

    def __init__(self, item):
        super().__init__(item)
        self.item = item


@dataclass
class _Open:
    """An open conditional or loop: ``kind`` is "if", "while", "do" or "repeat"."""

    kind: str
    name: str
    line: int
    count: int = 0  # repeat: the turns left


@dataclass
class _Call:
    name: str
    back: int  # the line to go on with after the call
    depth: int  # len(Flow.open) when the call was made
    start: int = 0  # M98: the label line, and the calls left to make
    left: int = 0


class Flow:
    """Runs control lines for a ``runner.Run``; ``step(item, pc)`` returns the next pc."""

    def __init__(self, run, max_iterations: int):
        self.run = run
        self.source = run.source
        self.interp = run.interp
        self.filename = run.filename
        self.subs: dict[str, int] = {}  # label -> line of its "sub"
        self.labels: dict[str, int] = {}  # M98 subprogram number -> line of its O<n>
        self.calls: list[_Call] = []
        self.open: list[_Open] = []
        self.iterations = 0
        self.max_iterations = max_iterations
        # Subroutine files (see _external): their paths in load order, and the file of
        # each item read from one.
        self.external: list[str] = []
        self.files: dict[int, str] = {}
        # Folders searched for <name>.ngc: Settings.subroutine_path, then the program's own.
        own = (os.path.dirname(os.path.abspath(self.filename)),) \
            if os.path.isfile(self.filename) else ()
        self.search_path = tuple(self.interp.settings.subroutine_path) + own

    # -- helpers -------------------------------------------------------------------
    def _error(self, item: Control, col: int, code: str, message: str) -> SemanticError:
        return SemanticError(D.make(self.files.get(id(item), self.filename), item.line, col,
                                    code, message, item.source))

    def _name(self, item: Control, oword: OWord | None = None) -> str:
        oword = oword or item.oword
        name = oword.name
        if name.__class__ is Expr:
            value = self._value(item, name)
            number = round(value)
            if abs(number - value) > 0.0001 or number < 0:
                raise self._error(item, oword.col, "E313", f"o-word label {value:g} is not a "
                                  "non-negative whole number")
            return str(number)
        return name

    def _value(self, item: Control, value) -> float:
        if value.__class__ is float:
            return value
        self.interp.line = item.line
        try:
            return value.fn(self.interp.params)
        except EvalError as error:
            raise self._error(item, error.col, error.code, error.message) from None

    def _label(self, item: Control) -> str:
        return item.oword.label

    def _get(self, n: int):
        item = self.source.get(n)
        if item is EOF or item is END or item is ERROR:
            raise Halt(item)
        return item

    def _find(self, start: int, name: str, keywords: tuple[str, ...], opened: Control,
              what: str) -> tuple[int, Control]:
        """The next control line from ``start`` with label ``name`` and one of ``keywords``."""
        n = start
        while True:
            item = self.source.get(n)
            if item is EOF or item is END:
                raise self._error(opened, opened.oword.col, "E502", f"'{self._label(opened)} "
                                  f"{opened.keyword}' has no matching {what} before the end "
                                  "of the program")
            if item is ERROR:
                raise Halt(item)
            if item.__class__ is Control and item.keyword in keywords:
                if self._name(item) == name:
                    return n, item
            n += 1

    def _loop_back(self, item: Control) -> None:
        self.iterations += 1
        if self.iterations > self.max_iterations:
            raise self._error(item, item.oword.col, "E505", f"more than {self.max_iterations} "
                              "loop iterations: a loop that never ends? (raise "
                              "Settings.max_loop_iterations if it is meant)")

    def _keep(self, item: Control, at: int) -> None:
        """Keep the lines from ``item`` (at ``at``) on: a loop will come back to them."""
        source = self.source
        source.keeping += 1
        source.kept[at] = item

    def _close(self, entry: _Open, upto: int) -> None:
        """Close ``entry``; execution goes on at line ``upto``."""
        if entry.kind != "if":
            self.source.release(upto)

    def _pop_to(self, depth: int, upto: int) -> None:
        while len(self.open) > depth:
            self._close(self.open.pop(), upto)

    def _top(self, item: Control, kinds: tuple[str, ...], name: str) -> _Open:
        if self.open:
            top = self.open[-1]
            if top.kind in kinds and top.name == name:
                return top
        raise self._unmatched(item)

    def _unmatched(self, item: Control) -> SemanticError:
        opened = {"endif": "if", "else": "if", "elseif": "if", "endwhile": "while",
                  "endrepeat": "repeat", "break": "loop", "continue": "loop"}
        want = opened.get(item.keyword, "statement")
        return self._error(item, item.oword.col, "E502", f"'{self._label(item)} "
                           f"{item.keyword}' with no open '{self._label(item)} {want}' to "
                           "match it")

    # -- statements ----------------------------------------------------------------
    def step(self, item: Control | Subprogram, pc: int) -> int:
        """Run the control line ``item`` (at line ``pc - 1``); returns the next line."""
        if item.__class__ is Subprogram:
            return self._fanuc(item, pc)
        oword = item.oword
        keyword = oword.keyword
        if keyword is None:
            self.interp._warn(item, oword.col, "W106", f"'{oword.label}' alone on a line is a "
                              "program number: ignored, as LinuxCNC does")
            return pc
        name = self._name(item)
        return getattr(self, "_" + keyword)(item, name, pc)

    def _fanuc(self, item: Subprogram, pc: int) -> int:
        """M98 P<n> [L<k>]: run the lines after the label O<n> up to M99, k times.

        LinuxCNC 2.9's Fanuc-style subprograms: the label is a line holding only O<n>,
        searched for from the call onwards; M99 returns. They share the caller's
        parameters. The rest of the line runs first.
        """
        rest = item.block
        if rest.codes or rest.words or rest.dynamic:
            self.interp.execute(rest)
        if item.keyword == "m99":
            if not self.calls or not self.calls[-1].start:
                raise self._error(item, item.code.col, "E502", "M99 outside a subprogram "
                                  "called by M98")
            call = self.calls[-1]
            call.left -= 1
            if call.left > 0:
                self._loop_back(item)
                return call.start + 1
            self.calls.pop()
            self._pop_to(call.depth, call.back)
            return call.back
        if item.p is None:
            raise self._error(item, item.code.col, "E508", "found 'M98' code with no P word: "
                              "expected M98 P<subprogram number> [L<repeats>]")
        label = self._whole(item, item.p, "subprogram number P")
        count = self._whole(item, item.l, "repeat count L") if item.l is not None else 1
        if len(self.calls) >= MAX_CALL_DEPTH:
            raise self._error(item, item.code.col, "E504", "too many subroutine levels: "
                              f"more than {MAX_CALL_DEPTH} calls active")
        if count <= 0:
            return pc
        start = self.labels.get(str(label))
        if start is None:
            start = self._search_label(item, str(label), pc)
        self.calls.append(_Call(f"O{label}", pc, len(self.open), start, count))
        return start + 1

    def _whole(self, item, word, what: str) -> int:
        from .params import integer  # noqa: PLC0415
        value = self._value(item, word.value)
        try:
            return integer(value, word.col, f"{what} '{word.letter}{word.text}'")
        except EvalError as error:
            raise self._error(item, error.col, error.code, error.message) from None

    def _search_label(self, item: Subprogram, label: str, pc: int) -> int:
        """Find the line ``O<label>`` from ``pc`` on and keep its lines up to M99."""
        source = self.source
        source.keeping += 1
        try:
            n, found = self._scan(
                pc, lambda line: (line.__class__ is Control and line.keyword is None
                                  and self._name(line) == label),
                lambda: self._error(item, item.code.col, "E503", f"subprogram 'O{label}' "
                                    f"(M98 P{label}) is not in the file (searched to the "
                                    "end)"))
            start = n
            source.perm[n] = found
            source.kept.pop(n, None)
            while True:
                n += 1
                body = source.get(n)
                if body is EOF or body is END:
                    raise self._error(found, found.oword.col, "E507", f"subprogram "
                                      f"'{found.oword.label}' has no M99 before the end of "
                                      "the file")
                if body is ERROR:
                    raise Halt(body)
                source.perm[n] = body
                source.kept.pop(n, None)
                if body.__class__ is Subprogram and body.keyword == "m99":
                    break
            self.labels[label] = start
            return start
        finally:
            source.release(pc)

    def _sub(self, item: Control, name: str, pc: int) -> int:
        known = self.subs.get(name)
        if known is not None and known != pc - 1:
            raise self._error(item, item.oword.col, "E506", f"subroutine '{self._label(item)}' "
                              f"defined twice: first at line {known}")
        end = self._define(item, name, pc - 1)
        return end + 1

    def _define(self, item: Control, name: str, at: int) -> int:
        """Record the subroutine whose ``sub`` line is ``item``, at ``at``; returns its
        endsub line."""
        source = self.source
        source.perm[at] = item
        source.kept.pop(at, None)
        n = at + 1
        while True:
            found = source.get(n)
            if found is EOF or found is END:
                raise self._error(item, item.oword.col, "E507", f"subroutine "
                                  f"'{self._label(item)}' has no '{self._label(item)} endsub' "
                                  "before the end of the file")
            if found is ERROR:
                raise Halt(found)
            source.perm[n] = found
            source.kept.pop(n, None)  # kept for good now
            if found.__class__ is Control:
                if found.keyword == "sub":
                    raise self._error(found, found.oword.col, "E501", "nested subroutine "
                                      f"definition: '{found.oword.label} sub' inside "
                                      f"'{self._label(item)} sub' (line {item.line})")
                if found.keyword == "endsub" and self._name(found) == name:
                    self.subs[name] = at
                    return n
            n += 1

    def _call(self, item: Control, name: str, pc: int) -> int:
        args = item.oword.args
        if len(args) > MAX_ARGS:
            raise self._error(item, item.oword.col, "E504", f"too many subroutine parameters: "
                              f"{len(args)}, expected at most {MAX_ARGS}")
        values = [self._value(item, a) for a in args]
        if len(self.calls) >= MAX_CALL_DEPTH:
            raise self._error(item, item.oword.col, "E504", "too many subroutine levels: "
                              f"more than {MAX_CALL_DEPTH} calls active (a recursion that "
                              "does not end?)")
        start = self.subs.get(name)
        if start is None:
            # rs274: a subroutine file on the search path comes before a definition
            # further on in the program
            path = self._subroutine_file(name)
            start = self._external(item, name, path) if path is not None else \
                self._search(item, name, pc)
        self.calls.append(_Call(name, pc, len(self.open)))
        self.interp.params.call(values)
        return start + 1

    def _search(self, item: Control, name: str, pc: int) -> int:
        """Find a subroutine defined further on; the lines read on the way are kept."""
        source = self.source
        source.keeping += 1
        try:
            n, found = self._scan(
                pc, lambda line: (line.__class__ is Control and line.keyword == "sub"
                                  and self._name(line) == name),
                lambda: self._error(item, item.oword.col, "E503", f"subroutine "
                                    f"'{self._label(item)}' is not defined (searched to the "
                                    f"end of the file, and for {name}.ngc in: "
                                    f"{', '.join(self.search_path) or 'none'})"))
            self._define(found, name, n)
            return n
        finally:
            source.release(pc)

    def _scan(self, pc: int, matches, missing) -> tuple[int, object]:
        """``(n, line)``: the first line from ``pc`` on that ``matches``; ``missing()``
        makes the error raised at the end of the file. The caller keeps the lines read."""
        n = pc
        while True:
            found = self.source.get(n)
            if found is EOF or found is END:
                raise missing()
            if found is ERROR:
                raise Halt(found)
            if matches(found):
                return n, found
            n += 1

    def _external(self, item: Control, name: str, path: str) -> int:
        """A subroutine in its own file ``path`` (``<name>.ngc`` on the search path).

        The file's lines are parsed once and kept at keys below every line of the
        program (``EXTERNAL_LINES`` apart per file), where the flow finds them like any
        line it comes back to; items keep their own line numbers, and diagnostics name
        their file.
        """
        from .parser import LineParser  # noqa: PLC0415 - the parser's own line reader
        from .source import FileLines  # noqa: PLC0415

        parser = LineParser(path)
        base = -EXTERNAL_LINES * (len(self.external) + 1)
        self.external.append(path)
        source = self.source
        lines = FileLines(path)
        first = None
        try:
            for number, text in enumerate(lines, 1):
                if number >= EXTERNAL_LINES:
                    break
                parsed = parser.parse(text, number)
                if parsed is END:
                    break
                if parsed.__class__ is Control or parsed.__class__ is Subprogram or \
                        parsed.__class__ is Block:
                    self.files[id(parsed)] = path
                    if first is None and parsed.__class__ is Control and \
                            parsed.keyword == "sub" and self._name(parsed) == name:
                        first = base + number
                source.perm[base + number] = None if parsed is ERROR else parsed
        finally:
            lines.close()
        errors = [d for d in parser.diagnostics if d.is_error]
        if errors:
            raise SemanticError(errors[0])
        if first is None:
            raise self._error(item, item.oword.col, "E503", f"subroutine "
                              f"'{self._label(item)}': {path} has no '{self._label(item)} "
                              "sub' line")
        self._define(source.perm[first], name, first)
        return first

    def _subroutine_file(self, name: str) -> str | None:
        for folder in self.search_path:
            candidate = os.path.join(folder, name + ".ngc")
            if os.path.isfile(candidate):
                return candidate
        return None

    def locate(self, diagnostic, key: int):
        """``diagnostic`` of the item at ``key`` with the file it came from."""
        if key >= 0:
            return diagnostic
        path = self.external[(-key - 1) // EXTERNAL_LINES]
        return dataclasses.replace(diagnostic, file=path)

    def _return(self, item: Control, name: str, pc: int) -> int:
        if not self.calls or self.calls[-1].start:
            raise self._error(item, item.oword.col, "E502", f"'{self._label(item)} "
                              f"{item.keyword}' outside a subroutine")
        call = self.calls[-1]
        if call.name != name:
            raise self._error(item, item.oword.col, "E502", f"'{self._label(item)} "
                              f"{item.keyword}' inside subroutine 'o{call.name}'")
        args = item.oword.args
        value = self._value(item, args[0]) if args else None
        self.calls.pop()
        self._pop_to(call.depth, call.back)
        self.interp.params.ret(value)
        return call.back

    _endsub = _return

    def _if(self, item: Control, name: str, pc: int) -> int:
        entry = _Open("if", name, pc - 1)
        self.open.append(entry)
        if self._value(item, item.oword.args[0]) != 0.0:
            return pc
        return self._next_branch(item, name, pc)

    def _next_branch(self, opened: Control, name: str, pc: int) -> int:
        n = pc
        while True:
            n, found = self._find(n, name, ("elseif", "else", "endif"), opened, "endif")
            if found.keyword == "endif":
                self.open.pop()
                return n + 1
            if found.keyword == "else" or self._value(found, found.oword.args[0]) != 0.0:
                return n + 1
            n += 1

    def _elseif(self, item: Control, name: str, pc: int) -> int:
        self._top(item, ("if",), name)  # the branch before was taken: skip the rest
        n, _ = self._find(pc, name, ("endif",), item, "endif")
        self.open.pop()
        return n + 1

    _else = _elseif

    def _endif(self, item: Control, name: str, pc: int) -> int:
        self._top(item, ("if",), name)
        self.open.pop()
        return pc

    def _while(self, item: Control, name: str, pc: int) -> int:
        top = self.open[-1] if self.open else None
        if top is not None and top.name == name and top.kind == "do":
            # The while that closes a do loop.
            if self._value(item, item.oword.args[0]) != 0.0:
                self._loop_back(item)
                return top.line + 1
            self._close(self.open.pop(), pc)
            return pc
        again = top is not None and top.name == name and top.kind == "while" \
            and top.line == pc - 1
        if self._value(item, item.oword.args[0]) != 0.0:
            if not again:
                self.open.append(_Open("while", name, pc - 1))
                self._keep(item, pc - 1)
            return pc
        n, _ = self._find(pc, name, ("endwhile",), item, "endwhile")
        if again:
            self._close(self.open.pop(), n + 1)
        return n + 1

    def _endwhile(self, item: Control, name: str, pc: int) -> int:
        top = self._top(item, ("while",), name)
        self._loop_back(item)
        return top.line

    def _do(self, item: Control, name: str, pc: int) -> int:
        self.open.append(_Open("do", name, pc - 1))
        self._keep(item, pc - 1)
        return pc

    def _repeat(self, item: Control, name: str, pc: int) -> int:
        count = int(self._value(item, item.oword.args[0]))
        if count <= 0:
            n, _ = self._find(pc, name, ("endrepeat",), item, "endrepeat")
            return n + 1
        self.open.append(_Open("repeat", name, pc - 1, count))
        self._keep(item, pc - 1)
        return pc

    def _endrepeat(self, item: Control, name: str, pc: int) -> int:
        top = self._top(item, ("repeat",), name)
        top.count -= 1
        if top.count > 0:
            self._loop_back(item)
            return top.line + 1
        self._close(self.open.pop(), pc)
        return pc

    def _loop(self, item: Control, name: str) -> int:
        """The index in ``open`` of the innermost loop labelled ``name``."""
        for index in range(len(self.open) - 1, -1, -1):
            entry = self.open[index]
            if entry.kind != "if" and entry.name == name:
                return index
            if self.calls and index < self.calls[-1].depth:
                break
        raise self._unmatched(item)

    def _break(self, item: Control, name: str, pc: int) -> int:
        index = self._loop(item, name)
        entry = self.open[index]
        self._pop_to(index + 1, pc)
        n, _ = self._find(pc, name, _CLOSERS[entry.kind], item, _CLOSERS[entry.kind][0])
        self._close(self.open.pop(), n + 1)
        return n + 1

    def _continue(self, item: Control, name: str, pc: int) -> int:
        index = self._loop(item, name)
        entry = self.open[index]
        self._pop_to(index + 1, pc)
        if entry.kind == "while":
            self._loop_back(item)
            return entry.line
        n, _ = self._find(pc, name, _CLOSERS[entry.kind], item, _CLOSERS[entry.kind][0])
        return n  # run the closing statement: it decides whether to go round again
