"""Lexer: one source line to its words, each with its span.

What lives here: splitting the text of one line into words (a letter and a number),
dropping ``( )`` and ``;`` comments and the whitespace RS274NGC ignores, and reporting
malformed text with the exact column. What does not: line-level structure (``%``
lines, block delete, line numbers, duplicate words: ``parser``) and any meaning of the
words (``interpreter``).

RS274NGC ignores spaces and tabs everywhere outside comments, so ``G 1 X 1 0.5`` is
``G1 X10.5`` and ``X  16.339`` is ``X16.339``. A number is an optional sign and digits
with at most one decimal point and at least one digit: ``1``, ``1.``, ``.5``,
``-0.25``, ``+3``. Letters are case-insensitive (words come out in upper case).

Speed: a line of words, blanks and well-formed comments -- nearly every line a CAM
system writes -- is checked by one compiled regular expression and split by another;
only malformed lines go through the character-by-character scanner, which reports them.
"""

from __future__ import annotations

import math
import re
from typing import NamedTuple

from .diagnostics import CODES


class Word(NamedTuple):
    """A letter and its number; ``line`` and ``col`` (1-based) locate the letter."""

    letter: str
    text: str
    value: float
    line: int
    col: int


class LexError(Exception):
    """Malformed text at ``col`` (1-based); the parser turns it into a ``Diagnostic``."""

    def __init__(self, col: int, code: str, message: str):
        assert code in CODES, code
        super().__init__(message)
        self.col = col
        self.code = code
        self.message = message


_NUMBER = r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)"
# A line of words and blanks only, and one word of such a line.
_FAST_LINE = re.compile(r"[ \t\r]*(?:[A-Za-z][ \t]*" + _NUMBER + r"[ \t\r]*)*", re.ASCII)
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


def lex_line(text: str, line: int) -> tuple[list[Word], bool]:
    """The words of one line, and whether it starts with a block delete ``/``.

    Raises ``LexError`` at the first malformed character.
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
    return _scan(text, line)


def to_float(number: str, letter: str, col: int) -> float:
    """The value of a number the lexer accepted (only a huge one can fail)."""
    return float(number) if len(number) < 300 else _finite(number, letter, col)


def _char_name(c: str) -> str:
    return c if c.isprintable() else f"U+{ord(c):04X}"


def _scan(s: str, line: int) -> tuple[list[Word], bool]:
    """Character-by-character lexer for lines with comments, block delete or errors."""
    words: list[Word] = []
    block_delete = False
    i, n = 0, len(s)
    while i < n:
        c = s[i]
        if c in _BLANK:
            i += 1
        elif c in _LETTERS:
            i = _scan_word(s, i, line, words)
        elif c == "(":
            close = s.find(")", i + 1)
            if close < 0:
                raise LexError(i + 1, "E103",
                               "unclosed comment: '(' has no matching ')' on this line")
            nested = s.find("(", i + 1, close)
            if nested >= 0:
                raise LexError(nested + 1, "E104",
                               "nested comment: '(' inside a comment, expected ')'")
            i = close + 1
        elif c == ";":
            break
        elif c == "/" and not words and not block_delete and not s[:i].strip():
            block_delete = True
            i += 1
        else:
            raise _bad_character(s, i, words)
    return words, block_delete


def _bad_character(s: str, i: int, words: list[Word]) -> LexError:
    c = s[i]
    if c == "#":
        return LexError(i + 1, "E204", "unsupported parameter '#': numbered and named "
                        "parameters are not supported, expected a number")
    if c == "[":
        return LexError(i + 1, "E205", "unsupported expression '[': expressions are not "
                        "supported, expected a number")
    if c in "@^":
        return LexError(i + 1, "E206", f"unsupported polar coordinate word '{c}': "
                        "expected X, Y or Z")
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


def _scan_word(s: str, i: int, line: int, words: list[Word]) -> int:
    """Read the word whose letter is at ``s[i]``, append it, return the next index."""
    letter = s[i].upper()
    col = i + 1
    n = len(s)
    i += 1
    if letter == "O":
        end = i
        while end < n and s[end] not in _BLANK and s[end] not in "(;":
            end += 1
        name = s[col - 1:end] or "O"
        raise LexError(col, "E203", f"unsupported o-word '{name}': subroutines, loops and "
                       "conditionals are not supported")
    while i < n and s[i] in _BLANK:
        i += 1
    sign = ""
    if i < n and s[i] in "+-":
        sign = s[i]
        i += 1
    body = []
    while i < n:
        c = s[i]
        if c in _NUMBER_CHARS:
            body.append(c)
        elif c not in _BLANK:
            break
        i += 1
    number = "".join(body)
    if not _DIGITS.intersection(number):
        if i < n and s[i] in "#[":
            raise _bad_character(s, i, words)
        raise LexError(col, "E102", f"word '{letter}' needs a number")
    if number.count(".") > 1:
        raise LexError(col, "E105", f"malformed number '{sign}{number}' in word '{letter}': "
                       "expected at most one decimal point")
    text = sign + number
    words.append(Word(letter, text, to_float(text, letter, col), line, col))
    return i
