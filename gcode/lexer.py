"""Lexer: one source line to its words, each with its span.

What lives here: splitting the text of one line into words (a letter and a value),
parameter settings (``#1 = ...``) and an o-word statement (``o100 if [...]``), dropping
``( )`` and ``;`` comments and the whitespace RS274NGC ignores, and reporting malformed
text with the exact column. What does not: reading expressions (``expr``), line-level
structure (``%`` lines, block delete, line numbers, duplicate words: ``parser``) and any
meaning of the words (``interpreter``).

RS274NGC ignores spaces and tabs everywhere outside comments, so ``G 1 X 1 0.5`` is
``G1 X10.5`` and ``X  16.339`` is ``X16.339``. A number is an optional sign and digits
with at most one decimal point and at least one digit: ``1``, ``1.``, ``.5``,
``-0.25``, ``+3``. Letters are case-insensitive (words come out in upper case).

Speed: a line of words, blanks and well-formed comments -- nearly every line a CAM
system writes -- is checked by one compiled regular expression and split by another;
only other lines (expressions, parameters, o-words, malformed text) go through the
general scanner, which first compacts the line (blanks removed, each comment replaced by
a separator, lower case) keeping each character's column.
"""

from __future__ import annotations

import math
import re
from typing import NamedTuple

from .expr import Expr, LexError, Reader, Target, Value


class Word(NamedTuple):
    """A letter and its number; ``line`` and ``col`` (1-based) locate the letter."""

    letter: str
    text: str
    value: float
    line: int
    col: int


# Possessive: a number never gives back digits (what could follow a shorter match, a digit
# or a '.', can follow no word), so a long malformed line fails in linear time, not in a
# time that grows with the product of its numbers' lengths.
_NUMBER = r"[-+]?(?:[0-9]++(?:\.[0-9]*+)?|\.[0-9]++)"
# A line of words and blanks only, and one word of such a line.
_FAST_LINE = re.compile(r"[ \t\r]*+(?:[A-Za-z][ \t]*+" + _NUMBER + r"[ \t\r]*+)*+", re.ASCII)
_FAST_WORD = re.compile(r"([A-Za-z])[ \t]*(" + _NUMBER + ")", re.ASCII)
# A comment with no parenthesis inside it (a nested one is left for the scanner to report).
_COMMENT = re.compile(r"\([^()]*\)")

# Word(...) through tuple.__new__ skips the Python-level NamedTuple constructor.
new_word = tuple.__new__

_LETTERS = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz")
_BLANK = frozenset(" \t\r")
_NUMBER_CHARS = frozenset("0123456789.")
_DIGITS = frozenset("0123456789")


def _finite(text: str, letter: str, col: int) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise LexError(col, "E105", f"number in word '{letter}' is too large: '{text[:20]}...'")
    return value


def split_simple(text: str) -> tuple[str, list[tuple[str, str]], bool] | None:
    """Fast path: ``(upper, [(letter, number), ...], block_delete)`` for a simple line.

    A simple line is words and blanks, with at most well-formed ``( )`` comments, a
    ``;`` comment and a leading block delete ``/``. Comments and the ``/`` are blanked
    out with spaces, so that columns in ``upper`` are columns in ``text``; the column
    of each word is found by searching ``upper`` for its letter from the end of the
    previous word. Returns None for any other line, which ``lex_line`` must then read
    (and report, if it is malformed).
    """
    block_delete = False
    if "(" in text:
        text = _COMMENT.sub(_blank, text)
    if ";" in text:
        text = text[:text.index(";")]
    if "/" in text:
        stripped = text.lstrip(" \t\r")
        if not stripped.startswith("/"):
            return None
        i = len(text) - len(stripped)
        text = text[:i] + " " + text[i + 1:]
        block_delete = True
    if _FAST_LINE.fullmatch(text):
        upper = text.upper()
        return upper, _FAST_WORD.findall(upper), block_delete
    return None


def _blank(match: re.Match) -> str:
    return " " * (match.end() - match.start())


class Assign(NamedTuple):
    """A parameter setting ``#target = value`` (it takes effect after the line is read)."""

    target: Target
    value: Value
    col: int
    text: str


class OWord(NamedTuple):
    """An o-word statement: ``o<name> keyword [arg] ...``.

    ``name`` is the label: a str (``"100"`` for ``o100`` or ``o0100``, the lower-case name
    for ``o<Name>``) or an ``Expr`` for ``o[...]``; ``keyword`` is lower case (``"sub"``,
    ``"if"``, ...) or None for a bare ``O1000`` program number; ``args`` the bracketed
    values after it.
    """

    name: str | Expr
    keyword: str | None
    args: list[Value]
    col: int
    label: str  # the label as written, for messages ("o100", "o<name>")


class Lexed(NamedTuple):
    """Everything on one line: words in source order, parameter settings, an o-word."""

    words: list[Word]
    assigns: list[Assign]
    oword: OWord | None
    block_delete: bool


#: O-word keywords and how many bracketed arguments each takes (min, max).
OWORD_ARGS = {
    "sub": (0, 0), "endsub": (0, 1), "return": (0, 1), "call": (0, 10 ** 6),
    "do": (0, 0), "while": (1, 1), "endwhile": (0, 0), "if": (1, 1), "elseif": (1, 1),
    "else": (0, 0), "endif": (0, 0), "break": (0, 0), "continue": (0, 0),
    "repeat": (1, 1), "endrepeat": (0, 0),
}


def lex_line(text: str, line: int) -> tuple[list[Word], bool]:
    """The words of one line, and whether it starts with a block delete ``/``.

    Raises ``LexError`` at the first malformed character. (``lex_full`` also gives the
    parameter settings and o-word of a line.)
    """
    simple = split_simple(text)
    if simple is not None:
        upper, pairs, block_delete = simple
        words = []
        pos = 0
        for letter, number in pairs:
            pos = upper.index(letter, pos) + 1
            words.append(new_word(Word, (letter, number, to_float(number, letter, pos),
                                         line, pos)))
        return words, block_delete
    lexed = _scan(text, line)
    return lexed.words, lexed.block_delete


def lex_full(text: str, line: int) -> Lexed:
    """Everything on one line (for lines that ``split_simple`` does not take)."""
    return _scan(text, line)


def to_float(number: str, letter: str, col: int) -> float:
    """The value of a number the lexer accepted (only a huge one can fail)."""
    return float(number) if len(number) < 300 else _finite(number, letter, col)


def _char_name(c: str) -> str:
    return c if c.isprintable() else f"U+{ord(c):04X}"


def _compact(s: str) -> tuple[str, list[int], bool, LexError | None]:
    """The line without blanks, in lower case, with each character's column.

    Each comment becomes one NUL character, which separates words but is no part of any.
    Also returns whether the line starts with a block delete ``/``, and the first
    malformed comment (raised when the scanner reaches it, so that errors come in
    source order).
    """
    out: list[str] = []
    cols: list[int] = []
    block_delete = False
    i, n = 0, len(s)
    while i < n and s[i] in _BLANK:
        i += 1
    if i < n and s[i] == "/":
        block_delete = True
        i += 1
    while i < n:
        c = s[i]
        if c in _BLANK:
            i += 1
        elif c == "(":
            close = s.find(")", i + 1)
            if close < 0:
                return "".join(out).lower(), cols, block_delete, LexError(
                    i + 1, "E103", "unclosed comment: '(' has no matching ')' on this line")
            nested = s.find("(", i + 1, close)
            if nested >= 0:
                return "".join(out).lower(), cols, block_delete, LexError(
                    nested + 1, "E104", "nested comment: '(' inside a comment, expected ')'")
            # A comment separates words: it ends a number as a blank does not.
            out.append("\x00")
            cols.append(i + 1)
            i = close + 1
        elif c == ";":
            break
        else:
            out.append(c)
            cols.append(i + 1)
            i += 1
    return "".join(out).lower(), cols, block_delete, None


def _scan(s: str, line: int) -> Lexed:
    """The general lexer: expressions, parameters, o-words, comments, errors."""
    text, cols, block_delete, pending = _compact(s)
    reader = Reader(text, cols, s)
    words: list[Word] = []
    assigns: list[Assign] = []
    oword = None
    j, n = 0, len(text)
    while j < n:
        c = text[j]
        col = cols[j]
        if c == "\x00":
            j += 1
        elif "a" <= c <= "z" or c == "@" or c == "^":
            if c == "o":
                if assigns or any(w.letter != "N" for w in words):
                    raise LexError(col, "E111", f"o-word '{_oword_text(text, j)}' must be "
                                   "the first word on its line")
                oword, j = _read_oword(reader, j)
                continue
            letter = c.upper()
            if not _is_letter_allowed(letter):
                raise _bad_character(s, col - 1, words)
            start = j + 1
            value, j = reader.value(start, f"word '{letter}'", need_col=col)
            words.append(Word(letter, text[start:j], value, line, col))
        elif c == "#":
            target, k = reader.target(j)
            if k >= n or text[k] != "=":
                raise LexError(col, "E110", "equal sign missing in parameter setting: "
                               f"expected '{text[j:k]} = value'")
            value, k2 = reader.value(k + 1, "parameter setting")
            assigns.append(Assign(target, value, col, text[j:k2]))
            j = k2
        else:
            raise _bad_character(s, col - 1, words)
    if pending is not None:
        raise pending
    return Lexed(words, assigns, oword, block_delete)


def _is_letter_allowed(letter: str) -> bool:
    return letter in _LETTERS or letter in "@^"


def _oword_text(text: str, j: int) -> str:
    """The label of the o-word at ``text[j]`` (for messages)."""
    k = j + 1
    if k < len(text) and text[k] in "<[":
        close = text.find(">" if text[k] == "<" else "]", k)
        return text[j:close + 1] if close > 0 else text[j:]
    while k < len(text) and text[k].isdigit():
        k += 1
    return text[j:k]


def _read_oword(reader: Reader, j: int) -> tuple[OWord, int]:
    """The o-word statement starting at ``text[j] == 'o'``; it takes the rest of the line."""
    if "\x00" in reader.text:  # comments may stand anywhere after an o-word
        keep = [i for i in range(j, reader.n) if reader.text[i] != "\x00"]
        reader = Reader("".join(reader.text[i] for i in keep), [reader.cols[i] for i in keep],
                        reader.source)
        j = 0
    text = reader.text
    n = reader.n
    col = reader.col(j)
    k = j + 1
    name: str | Expr
    if k < n and text[k] == "<":
        close = text.find(">", k + 1)
        if close < 0 or close == k + 1:
            raise LexError(col, "E111", "o-word name not terminated: expected o<name>")
        name = text[k + 1:close]
        label = f"o<{name}>"
        k = close + 1
    elif k < n and text[k] == "[":
        value, k = reader.bracket(k)
        if value.__class__ is float:
            name = _oword_number(value, col)
        else:
            name = value
        label = "o" + text[j + 1:k]
    else:
        start = k
        while k < n and text[k].isdigit():
            k += 1
        if k == start:
            raise LexError(col, "E111", "o-word with no name: expected a number, <name> or "
                           "[expression] after 'o'")
        name = str(int(text[start:k]))
        label = "o" + text[start:k]
    # The label as written (its case kept), for messages.
    label = "".join(reader.source[reader.col(j) - 1:reader.col(k - 1)].split())
    start = k
    while k < n and "a" <= text[k] <= "z":
        k += 1
    keyword = text[start:k] or None
    if keyword is None:
        if k < n:
            raise LexError(reader.col(k), "E111", f"unexpected character after o-word "
                           f"'{label}': expected a keyword such as sub, call, if or while")
        return OWord(name, None, [], col, label), k
    if keyword not in OWORD_ARGS:
        raise LexError(reader.col(start), "E111", f"unknown control command '{keyword}' in "
                       f"o-word '{label}': expected one of {', '.join(OWORD_ARGS)}")
    args: list[Value] = []
    while k < n and text[k] == "[":
        value, k = reader.bracket(k)
        args.append(value)
    if k < n:
        raise LexError(reader.col(k), "E111", f"unexpected character after o-word "
                       f"'{label} {keyword}': only bracketed values and comments may follow")
    low, high = OWORD_ARGS[keyword]
    if not low <= len(args) <= high:
        want = "one [condition]" if low else ("no value" if high == 0 else "at most one value")
        raise LexError(reader.col(start), "E111", f"'{label} {keyword}' takes {want}, "
                       f"found {len(args)}")
    return OWord(name, keyword, args, col, label), k


def _oword_number(value: float, col: int) -> str:
    number = round(value)
    if abs(number - value) > 0.0001 or number < 0:
        raise LexError(col, "E111", f"o-word number {value:g} is not a non-negative whole "
                       "number")
    return str(number)


def _bad_character(s: str, i: int, words: list[Word]) -> LexError:
    c = s[i]
    if c == "[":
        return LexError(i + 1, "E101", "stray character '[': an expression must be the "
                        "value of a word, as in X[1 + 2]")
    if c == "/":
        return LexError(i + 1, "E101", "stray character '/': a block delete '/' must be "
                        "the first character of the line")
    if c == "%":
        return LexError(i + 1, "E101", "stray character '%': a '%' program delimiter "
                        "must be alone on its line")
    if c == ")":
        return LexError(i + 1, "E101", "stray character ')': no comment is open")
    if c in _NUMBER_CHARS or c in "+-":
        after = f" after word '{words[-1].letter}{words[-1].text}'" if words else ""
        return LexError(i + 1, "E101", f"stray character '{c}'{after}: a number must "
                        "follow a word letter")
    return LexError(i + 1, "E101", f"stray character '{_char_name(c)}': expected a word "
                    "letter, a comment or the end of the line")
