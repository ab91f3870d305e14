"""Plain CAM lines read in bulk: a window of source lines scanned with numpy at once.

What lives here: ``CamScan``, which recognises in a window of lines the ones ``parser``'s
CAM line fast path takes (an optional G0/G1 and X, Y, Z, F words with plain numbers, in
that order, upper case, blanks only between words; ``parser._CAM_LINE``) and blank lines,
and reads their numbers, all with a few numpy passes over the window's bytes instead of
one regular expression and one ``Block`` per line. ``interpreter.Interpreter.run_cam``
executes runs of these lines together. What does not: what the words mean (that is
``interpreter``), any diagnostic (a line the scan does not fully accept, or one with more
than ``MAX_DIGITS`` digits in a number, takes the per-line path, which reports its
errors), or the lines of a file (``source``).

How a number is read, exactly as ``float(text)`` reads it: with its dot removed, the
number is an integer ``m`` of at most ``MAX_DIGITS`` digits (numpy's text reader converts
all of a window's integers in one call), and its value is ``m / 10**q`` for its ``q``
digits after the dot. Both ``m`` (below 2**53) and ``10**q`` (q <= 15 < 23) are exact
doubles, and IEEE division rounds their exact quotient, which is the number's decimal
value, correctly: the same double as ``float``'s correctly rounded reading. The sign is
applied last, so that ``-0.0`` stays negative zero.
"""

from __future__ import annotations

from itertools import chain, compress

import numpy as np

#: Numbers with more digits than this take the per-line path (exactness: 10**15 < 2**53).
MAX_DIGITS = 15

# Byte classes (``bytes.translate`` to them, then numpy). Every byte but a digit is a
# "stop": a number is a letter stop, an optional sign stop, digits, an optional dot stop
# and digits.
_DIGIT, _DOT, _PLUS, _MINUS, _OTHER, _BLANK, _NEWLINE = range(7)
_LETTERS = "GXYZF"  # ranked: a CAM line has them in this order, each at most once
_FIRST_LETTER = 7


def _table(pairs: dict[int, int], default: int) -> bytes:
    return bytes(pairs.get(b, default) for b in range(256))


_CLASSES = {b: _DIGIT for b in b"0123456789"}
_CLASSES.update({ord("."): _DOT, ord("+"): _PLUS, ord("-"): _MINUS, ord(" "): _BLANK,
                 ord("\t"): _BLANK, ord("\n"): _NEWLINE})
_CLASSES.update({ord(c): _FIRST_LETTER + i for i, c in enumerate(_LETTERS)})
_CLASS_OF = _table(_CLASSES, _OTHER)
# Number characters kept (the dots deleted), everything else a blank.
_NUMBERS_ONLY = _table({b: b for b in b"0123456789+-"}, ord(" "))
_POW10 = np.array([float(10 ** k) for k in range(MAX_DIGITS + 1)])


class CamScan:
    """The lines ``first`` .. ``first + count - 1`` of ``lines``, scanned together.

    Per line ``k`` of the window (0-based): ``ok[k]`` is True for a CAM line the bulk path
    reads exactly, or a blank line; ``g[k]`` is 0 or 1 for a G0 / G1 word, -1 for none;
    ``has[k, a]`` and ``value[k, a]`` the presence and value of the X, Y, Z, F words
    (a = 0..3). ``run_end(k)`` is the first line at or after ``k`` that is not ok
    (``count`` if none).
    """

    __slots__ = ("first", "count", "ok", "g", "has", "value", "_stop")

    def __init__(self, lines: list[str], first: int, count: int):
        self.first = first
        self.count = count
        window = lines[first:first + count]
        raw = "\n".join(chain(("",), window, ("",))).encode("utf-8", "surrogatepass")
        cls = np.frombuffer(raw.translate(_CLASS_OF), np.uint8)
        stops = np.flatnonzero(cls)
        kind = cls[stops]
        after = np.empty(len(stops), dtype=stops.dtype)  # digits after each stop
        after[:-1] = stops[1:] - stops[:-1] - 1
        after[-1] = 0
        newline = np.flatnonzero(kind == _NEWLINE)  # the first stop of each line (and end)
        line = np.repeat(np.arange(len(newline), dtype=np.intp),
                         np.diff(newline, append=len(kind)))
        before = np.empty_like(kind)  # the kind of the stop before
        before[0] = _NEWLINE
        before[1:] = kind[:-1]
        digits_before = np.empty_like(after)
        digits_before[0] = 0
        digits_before[1:] = after[:-1]
        letter = kind >= _FIRST_LETTER
        sign = (kind == _PLUS) | (kind == _MINUS)
        dot = kind == _DOT
        # The grammar of a word, stop by stop: a sign right after its letter, a dot right
        # after its letter or sign, digits after a blank or a line end never, no other
        # character at all.
        wrong = (kind == _OTHER) | (((kind == _BLANK) | (kind == _NEWLINE)) & (after > 0))
        wrong |= sign & ((before < _FIRST_LETTER) | (digits_before > 0))
        wrong |= dot & (before < _FIRST_LETTER) & (before != _PLUS) & (before != _MINUS)
        wrong[-1] = False  # the final line end
        bad = np.zeros(count + 1, dtype=bool)
        bad[line[wrong]] = True

        # Words: the letter stop and the (up to two) stops after it.
        word = np.flatnonzero(letter)
        w_line = line[word]
        w_rank = kind[word] - _FIRST_LETTER
        k1 = kind[word + 1]  # a letter is never the last stop
        w_sign = (k1 == _PLUS) | (k1 == _MINUS)
        k2 = kind[np.minimum(word + 2, len(kind) - 1)]
        w_dot = np.where(w_sign, word + 2, word + 1)  # where its dot would be
        has_dot = (k1 == _DOT) | (w_sign & (k2 == _DOT))
        digits = after[word] + np.where(w_sign | has_dot, after[word + 1], 0)
        digits += np.where(w_sign & has_dot, after[np.minimum(word + 2, len(kind) - 1)], 0)
        q = np.where(has_dot, after[np.minimum(w_dot, len(kind) - 1)], 0)
        same = w_line[1:] == w_line[:-1]
        w_bad = (digits == 0) | (digits > MAX_DIGITS)
        w_bad[1:] |= same & (w_rank[1:] <= w_rank[:-1])
        is_g = w_rank == 0
        # A G word is G0, G1, G00 or G01: no sign, no dot, at most two digits.
        w_bad |= is_g & (w_sign | has_dot | (digits > 2))
        bad[w_line[w_bad]] = True

        # The numbers of the lines still ok, as integers with their dots removed.
        ok = ~bad[:count]
        w_ok = ok[w_line]
        if not ok.all():
            raw = "\n".join(compress(window, ok.tolist())).encode("utf-8", "surrogatepass")
        expected = int(np.count_nonzero(w_ok))
        m = (np.fromstring(raw.translate(_NUMBERS_ONLY, b"."), dtype=np.int64, sep=" ")
             if expected else np.zeros(0, dtype=np.int64))
        if len(m) != expected:  # never expected
            ok[:] = False
            w_ok[:] = False
            m = np.zeros(0, dtype=np.int64)
        w_line, w_rank, q, is_g = w_line[w_ok], w_rank[w_ok], q[w_ok], is_g[w_ok]
        value = np.abs(m).astype(float) / _POW10[q]
        negative = (k1 == _MINUS)[w_ok]
        value[negative] = -value[negative]

        g = np.full(count, -1, dtype=np.int8)
        g[w_line[is_g]] = m[is_g]
        bad_g = is_g & (m > 1)
        if bad_g.any():  # G2, G10, G11, ...
            ok[w_line[bad_g]] = False
        has = np.zeros((count, 4), dtype=bool)
        values = np.zeros((count, 4))
        axis = ~is_g
        column = w_rank[axis] - 1
        has[w_line[axis], column] = True
        values[w_line[axis], column] = value[axis]
        self.ok = ok
        self.g = g
        self.has = has
        self.value = values
        # The first line that is not ok at or after each line (count past the end).
        index = np.where(ok, count, np.arange(count))
        self._stop = np.minimum.accumulate(index[::-1])[::-1].tolist()

    def run_end(self, k: int) -> int:
        return self._stop[k] if k < self.count else self.count
