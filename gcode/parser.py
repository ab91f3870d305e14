"""Parser: source text to a stream of blocks, collecting syntax diagnostics.

What lives here: the line structure of a part program -- ``%`` delimiter lines, block
delete, line numbers, one word per letter -- and recovery: a malformed line yields one
diagnostic and parsing resumes at the next newline, up to ``MAX_ERRORS`` errors.
What does not: the meaning of any word or code (``interpreter``), or the characters of
a word (``lexer``).

Grammar (RS274NGC as LinuxCNC reads it; blanks -- space, tab, carriage return -- may
appear anywhere outside comments, even inside numbers and names, and are ignored; letters
are case-insensitive)::

    program    = [ percent_line ] { line } [ percent_line { any_line } ]
    percent_line = blank* "%" any_text            (text after the % is ignored)
    line       = [ "/" ] [ line_number ] ( oword_stmt | { item } ) [ ";" any_text ]
    item       = word | setting | comment
    line_number = "N" number                      (N4567.789 is allowed, as in LinuxCNC)
    word       = letter value                     (letter is not N or O; "@" and "^" are
                                                   the polar radius and angle words)
    setting    = "#" parameter "=" value          (see ``expr`` for value and parameter)
    oword_stmt = "O" label [ keyword { "[" expression "]" } ] { comment }
    label      = digits | "<" name ">" | "[" expression "]"
    keyword    = sub | endsub | return | call | do | while | endwhile | if | elseif
               | else | endif | break | continue | repeat | endrepeat
    comment    = "(" { any_char except "(" ")" } ")"
    number     = [ "+" | "-" ] ( digit+ [ "." digit* ] | "." digit+ )
    code word  = ( "G" | "M" ) code_number        (non-negative, <= 1 significant decimal)

* A ``%`` line that is the first non-blank line opens the program; any later ``%``
  line ends it (the lines after it are not read). A closing ``%`` with no opening one
  is accepted with warning W102 (LinuxCNC rejects it).
* Block delete ``/`` must be the first character of the line (before ``N``). The block
  delete switch is taken to be off, as in LinuxCNC's default, so a ``/`` block is
  executed like any other.
* Each letter other than G and M may appear once per line (E106); G and M may repeat
  (the interpreter checks their modal groups).
* A word whose value needs a parameter is kept as an ``Expr`` and computed when the
  block runs (``Block.dynamic``); a value without one (``X[0.5 * 25.4]``) is computed
  here. A G or M value that is not plain digits is judged by its value (``code_of_value``).
* An o-word line becomes a ``Control``; what it does is ``control``'s business.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from typing import NamedTuple

from . import diagnostics as D
from .codes import Code, cached, code_number, code_text
from .diagnostics import Diagnostic
from .expr import Expr
from .lexer import _NUMBER, LexError, Lexed, OWord, Word, lex_full, new_word, split_simple, to_float
from .source import split_lines  # noqa: F401 - re-exported

MAX_ERRORS = 20

_SLOW = object()  # _simple_block: the line needs the full lexer
_PLAIN = frozenset("0123456789.")


# The line most CAM output is made of, in the order posts write it: an optional G0/G1
# and X, Y, Z, F words with plain numbers, upper case, blanks only between words.
# ``_cam_block`` makes its block straight from the match; every other line (comments,
# other words or orders, lower case, blanks inside a word) takes the general path,
# which gives the same block for these lines too (tests/test_speed_equivalence.py).
# ``bulk`` recognises runs of these lines with this same expression (once per line shape).
_WORD = r"(?:({letter})(" + _NUMBER + r")[ \t]*+)?+"
_CAM_LINE = re.compile(r"[ \t]*+(?:(G)(0?[01])(?![0-9.])[ \t]*+)?+"
                       + "".join(_WORD.format(letter=c) for c in "XYZF"), re.ASCII).fullmatch
_CAM_CODES = {"0": (0,), "00": (0,), "1": (1,), "01": (1,)}


def _cam_block(match: re.Match, line: int, text: str) -> Block:
    """The ``Block`` of a line ``_CAM_LINE`` matched (what ``_simple_block`` makes of it)."""
    codes = []
    words = {}
    g = match.group
    if g(1) is not None:
        codes.append(new_word(CodeWord, ("G", _CAM_CODES[g(2)], line, match.start(1) + 1)))
    for i in (3, 5, 7, 9):
        letter = g(i)
        if letter is not None:
            number = g(i + 1)
            col = match.start(i) + 1
            words[letter] = new_word(Word, (letter, number, to_float(number, letter, col),
                                            line, col))
    return Block(line, text, codes, words, False, None)


class CodeWord(NamedTuple):
    """A G or M word: ``code`` is the integer tuple (G61.1 is ``(61, 1)``)."""

    letter: str
    code: Code
    line: int
    col: int

    @property
    def text(self) -> str:
        return code_text(self.letter, self.code)


class Block:
    """One line of words.

    ``codes`` holds the G and M words in source order; ``words`` every other word by
    its upper-case letter (at most one per letter); ``number`` the N line number.
    ``dynamic`` is None, or what must be computed when the block runs, in source order:
    ``Word``s whose value is an ``Expr`` (a G or M word among them is not in ``codes``;
    any other is also in ``words``, to be replaced by its value) and ``Assign``s.
    """

    __slots__ = ("line", "source", "codes", "words", "block_delete", "number", "dynamic")

    def __init__(self, line: int, source: str, codes: list[CodeWord],
                 words: dict[str, Word], block_delete: bool, number: float | None,
                 dynamic: list | None = None):
        self.line = line
        self.source = source
        self.codes = codes
        self.words = words
        self.block_delete = block_delete
        self.number = number
        self.dynamic = dynamic

    def __repr__(self) -> str:
        return f"Block(line={self.line}, source={self.source!r})"


class Subprogram:
    """A line with M98 (call the subprogram labelled ``O<P>``, L times) or M99 (return).

    ``block`` is the rest of the line (run first), without the M98/M99 and its P and L
    words; ``code`` is the ``CodeWord``; ``p`` and ``l`` the words, or None.
    """

    __slots__ = ("line", "source", "block", "code", "p", "l")

    def __init__(self, block: Block, code: CodeWord, p: Word | None, l: Word | None):
        self.line = block.line
        self.source = block.source
        self.block = block
        self.code = code
        self.p = p
        self.l = l  # noqa: E741 - the L word

    @property
    def keyword(self) -> str:
        return "m98" if self.code.code == (98,) else "m99"


def _subprogram(block: Block):
    """The ``Subprogram`` item for a block with M98 or M99, or the block itself."""
    for cw in block.codes:
        if cw.letter == "M" and (cw.code == (98,) or cw.code == (99,)):
            break
    else:
        return block
    codes = [c for c in block.codes if c is not cw]
    words = dict(block.words)
    p = words.pop("P", None) if cw.code == (98,) else None
    l_word = words.pop("L", None) if cw.code == (98,) else None
    dynamic = block.dynamic
    if dynamic is not None:
        dynamic = [d for d in dynamic if d is not p and d is not l_word] or None
    rest = Block(block.line, block.source, codes, words, block.block_delete, block.number,
                 dynamic)
    return Subprogram(rest, cw, p, l_word)


class Control:
    """An o-word line: ``oword`` (``lexer.OWord``) at ``line``; ``source`` its text."""

    __slots__ = ("line", "source", "oword", "block_delete")

    def __init__(self, line: int, source: str, oword: OWord, block_delete: bool):
        self.line = line
        self.source = source
        self.oword = oword
        self.block_delete = block_delete

    @property
    def keyword(self) -> str | None:
        return self.oword.keyword

    def __repr__(self) -> str:
        return f"Control(line={self.line}, source={self.source!r})"


#: ``LineParser.parse`` result for a line with a syntax error (its diagnostic is recorded).
ERROR = "error"
#: ``LineParser.parse`` result for a closing ``%`` line: the program ends before it.
END = "end"


class LineParser:
    """Parse a program one line at a time; syntax diagnostics go to ``diagnostics``.

    ``parse(text, line)`` must be called for every line in order (``line`` 1-based) and
    returns a ``Block``, None for a line with nothing to run (blank, comment, opening
    ``%``), ``ERROR`` for a line with a syntax error, or ``END`` for a closing ``%``
    line (after which nothing more is read). After ``MAX_ERRORS`` errors ``full`` is
    True: the caller stops and calls ``too_many`` with the next line, if there is one.
    """

    def __init__(self, filename: str):
        self.filename = filename
        self.diagnostics: list[Diagnostic] = []
        self.errors = 0
        self.percent_end: int | None = None
        self.full = False
        self._opened = False
        self._started = False

    def _error(self, line: int, col: int, code: str, message: str, text: str) -> None:
        self.diagnostics.append(D.make(self.filename, line, col, code, message, text))
        self.errors += 1
        if self.errors >= MAX_ERRORS:
            self.full = True

    @property
    def started(self) -> bool:
        """True once the first line that is not blank has been parsed."""
        return self._started

    def too_many(self, line: int, text: str) -> None:
        """Report that ``line`` (whose source is ``text``) and the rest were not checked."""
        self._error(line, 1, "E109", f"too many errors ({MAX_ERRORS}): this line and the "
                    "ones after it were not checked", text)

    def parse(self, text: str, line: int):
        if not self._started:
            stripped = text.strip()
            if not stripped:
                return None
            self._started = True
            if stripped[0] == "%":
                self._opened = True
                return None
        if "%" in text and text.lstrip().startswith("%"):
            self.percent_end = line
            if not self._opened:
                self.diagnostics.append(D.make(
                    self.filename, line, text.index("%") + 1, "W102",
                    "'%' ends a program that did not open with a '%' line", text,
                    severity="warning"))
            return END
        try:
            cam = _CAM_LINE(text)
            if cam is not None and cam.lastindex is not None:
                return _cam_block(cam, line, text)
            simple = split_simple(text)
            if simple is not None:
                block = self._simple_block(simple, line, text)
                if block is not _SLOW:
                    return block
            return self._block(lex_full(text, line), line, text)
        except LexError as error:
            self._error(line, error.col, error.code, error.message, text)
            return ERROR


    @staticmethod
    def _simple_block(simple: tuple[str, list[tuple[str, str]], bool], line: int,
                      text: str) -> Block | None:
        """``_block`` for a simple line, straight from the lexer's fast split.

        Same result as ``_block(lex_line(text))``, without building the word list.
        """
        upper, pairs, block_delete = simple
        if not pairs:
            return None
        codes: list[CodeWord] = []
        by_letter: dict[str, Word] = {}
        number = None
        pos = 0
        first = True
        fanuc = False
        for letter, digits in pairs:
            pos = upper.index(letter, pos) + 1
            if letter == "G" or letter == "M":
                code = cached(digits) or code_number(digits)
                if code is None:
                    raise _bad_code(letter, digits, pos)
                codes.append(new_word(CodeWord, (letter, code, line, pos)))
                if letter == "M" and (code == (98,) or code == (99,)):
                    fanuc = True
            elif letter == "O":
                return _SLOW
            elif letter in by_letter or letter == "N":
                word = Word(letter, digits, to_float(digits, letter, pos), line, pos)
                number = _check_word(word, first, by_letter, number)
            else:
                by_letter[letter] = new_word(Word, (letter, digits,
                                                    to_float(digits, letter, pos), line, pos))
            first = False
        block = Block(line, text, codes, by_letter, block_delete, number)
        return _subprogram(block) if fanuc else block

    @staticmethod
    def _block(lexed: Lexed, line: int, text: str):
        words = lexed.words
        if lexed.oword is not None:
            return Control(line, text, lexed.oword, lexed.block_delete)
        if not words and not lexed.assigns:
            return None
        codes: list[CodeWord] = []
        by_letter: dict[str, Word] = {}
        dynamic: list = list(lexed.assigns)
        number = None
        for i, word in enumerate(words):
            letter = word.letter
            value = word.value
            if letter == "G" or letter == "M":
                if value.__class__ is Expr:
                    dynamic.append(word)
                    continue
                if _PLAIN.issuperset(word.text):
                    code = code_number(word.text)
                else:  # a folded expression or a signed number: judged by its value
                    code = code_of_value(letter, value, word.text, word.col)
                if code is None:
                    raise _bad_code(letter, word.text, word.col)
                codes.append(CodeWord(letter, code, line, word.col))
            else:
                number = _check_word(word, i == 0, by_letter, number)
                if value.__class__ is Expr:
                    dynamic.append(word)
        if dynamic:
            dynamic.sort(key=lambda item: item.col)
        return _subprogram(Block(line, text, codes, by_letter, lexed.block_delete, number,
                                 dynamic or None))


def code_of_value(letter: str, value: float, text: str, col: int) -> Code:
    """The code number of a G or M word whose value was computed (rs274ngc read_g, read_m).

    A G value is taken to a tenth within 0.001 of it (``G[0.9999]`` is G1); an M value
    must be within 0.0001 of a whole number. Raises ``LexError`` (E107) otherwise.
    """
    if value >= 0.0:
        if letter == "G":
            tenths = value * 10.0
            n = math.floor(tenths)
            if tenths - n > 0.999:
                n += 1
            elif tenths - n > 0.001:
                n = None
            if n is not None:
                n = int(n)
                return (n // 10,) if n % 10 == 0 else (n // 10, n % 10)
        else:
            n = round(value)
            if abs(n - value) <= 0.0001:
                return (int(n),)
    raise LexError(col, "E107", f"bad code number in '{letter}{text}' (value {value:g}): "
                   "expected a non-negative number with at most one decimal digit, like G1 "
                   "or G61.1")


class Parser:
    """Iterate over the blocks of ``lines`` (a list of source lines).

    Yields a ``Block`` for every line that has words, and ``None`` for a line that had
    a syntax error (so that a consumer knows the program is broken from there on). It
    stops after a closing ``%`` line or ``MAX_ERRORS`` errors; ``diagnostics``,
    ``errors`` and ``percent_end`` are those of the ``LineParser`` it uses.
    """

    def __init__(self, lines: list[str], filename: str):
        self.lines = lines
        self.filename = filename
        self._parser = LineParser(filename)

    @property
    def diagnostics(self) -> list[Diagnostic]:
        return self._parser.diagnostics

    @property
    def errors(self) -> int:
        return self._parser.errors

    @property
    def percent_end(self) -> int | None:
        return self._parser.percent_end

    def __iter__(self) -> Iterator[Block | None]:
        parser = self._parser
        parse = parser.parse
        lines = self.lines
        for index, text in enumerate(lines):
            item = parse(text, index + 1)
            if item is None:
                continue
            if item is END:
                return
            if item is ERROR:
                if parser.full:
                    if index + 1 < len(lines):
                        parser.too_many(index + 2, lines[index + 1])
                    yield None
                    return
                yield None
                continue
            yield item


def _bad_code(letter: str, digits: str, col: int) -> LexError:
    return LexError(col, "E107", f"bad code number in '{letter}{digits}': expected a "
                    "non-negative number with at most one decimal digit, like G1 or G61.1")


def _check_word(word: Word, first: bool, by_letter: dict[str, Word],
                number: float | None) -> float | None:
    """File a word other than G or M under its letter; returns the line number so far."""
    letter = word.letter
    if letter == "N":
        if not first:
            raise LexError(word.col, "E108", f"line number 'N{word.text}' must be the "
                           "first word on the line")
        return word.value
    if letter in by_letter:
        raise LexError(word.col, "E106", f"multiple '{letter}' words on one line: "
                       f"'{letter}{by_letter[letter].text}' and '{letter}{word.text}'")
    by_letter[letter] = word
    return number
