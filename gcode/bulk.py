"""Plain CAM lines read in bulk: a window of source lines scanned at once.

What lives here: ``CamScan``, which recognises in a window of lines the ones ``parser``'s
CAM line fast path takes (an optional G0/G1 and X, Y, Z, F words with plain numbers, in
that order, upper case, blanks only between words: ``parser._CAM_LINE``) and blank lines,
and reads their numbers, with a few passes over the whole window instead of one regular
expression and one ``Block`` per line; ``interpreter.Interpreter.run_cam`` then executes
runs of these lines together. What does not: what the words mean (``interpreter``), any
diagnostic (a line the scan does not fully accept takes the per-line path, which reports
its errors), the lines of a file (``source``).

How a line is recognised: its *shape* is the line with every digit written ``9`` and
every character that no CAM line has written ``?`` (one ``bytes.translate`` for the
window). A CAM program has few shapes, and ``Shapes`` judges each once, with
``parser._CAM_LINE`` itself (digits are alike to it, but for the G word's, which the
shape's ``G9`` / ``G99`` stand for; their values are checked to be 0 or 1 afterwards), and
keeps where each word's number is and how many digits follow its dot.

How a number is read, exactly as ``float(text)`` reads it: with its dot removed, the
number is an integer ``m`` of at most ``MAX_DIGITS`` digits (numpy's text reader converts
all of a window's integers in one call), and its value is ``|m| / 10**q`` for its ``q``
digits after the dot, then its sign. Both ``|m|`` (below 2**53) and ``10**q`` (q <= 15 <
23) are exact doubles, and IEEE division rounds their exact quotient, which is the
number's decimal value, correctly: the same double as ``float``'s correctly rounded
reading. The sign is applied last, so that ``-0.0`` stays negative zero.
"""

from __future__ import annotations

import re
from bisect import bisect_right
from itertools import compress

import numpy as np

#: Numbers with more digits than this take the per-line path (exactness: 10**15 < 2**53).
MAX_DIGITS = 15
#: Shapes kept per reading at most (the CAM ones first); a line of a CAM shape beyond
#: them takes the per-line path.
MAX_SHAPES = 4096

_COLUMN = {ord(c): i for i, c in enumerate("XYZFG")}  # where a word goes in CamScan
_SHAPE_OF = bytes(ord("9") if chr(b).isdigit() and b < 128 else
                  b if chr(b) in "GXYZF.+- \t\n" else ord("?") for b in range(256))
# Number characters kept (the dots are deleted), everything else a blank.
_NUMBERS_ONLY = bytes(b if chr(b) in "0123456789+-" else ord(" ") for b in range(256))
_POW10 = np.array([float(10 ** k) for k in range(MAX_DIGITS + 1)])
_G_WORD = re.compile(rb"G(9{1,2})(?!9)")
_SHAPE_WORD = re.compile(rb"([GXYZF])([-+]?)(9*)(?:\.(9*))?")


class Shapes(dict):
    """Line shapes (bytes) -> shape number, judging each new shape once.

    Shape 0 is "not a CAM line". By shape number, ``arrays()`` holds how many words a
    line of that shape has and, per word column (X, Y, Z, F, G), where its number is
    among the line's numbers (-1: no such word), the digits after its dot and whether
    it is negative (``arrays``).
    """

    def __init__(self, cam_line):
        super().__init__()
        self._cam_line = cam_line
        self._words = [0]
        self._place = [(-1,) * 5]
        self._decimals = [(0,) * 5]
        self._negative = [(False,) * 5]
        self._arrays = None

    def __missing__(self, shape: bytes) -> int:
        if len(self) >= MAX_SHAPES:  # memory stays bounded: forget the other shapes
            for other in [k for k, v in self.items() if not v]:
                del self[other]
        number = self._judge(shape) if len(self._words) < MAX_SHAPES else 0
        if len(self) < MAX_SHAPES:
            self[shape] = number
        return number

    def _judge(self, shape: bytes) -> int:
        text = _G_WORD.sub(lambda m: b"G1" if len(m.group(1)) == 1 else b"G01", shape)
        if self._cam_line(text.decode("ascii")) is None:
            return 0
        words = _SHAPE_WORD.findall(shape)
        if any(len(whole) + len(part) > MAX_DIGITS for _, _, whole, part in words):
            return 0
        place, decimals, negative = [-1] * 5, [0] * 5, [False] * 5
        for i, (letter, sign, _, part) in enumerate(words):
            column = _COLUMN[letter[0]]
            place[column] = i
            decimals[column] = len(part)
            negative[column] = sign == b"-"
        self._words.append(len(words))
        self._place.append(tuple(place))
        self._decimals.append(tuple(decimals))
        self._negative.append(tuple(negative))
        self._arrays = None
        return len(self._words) - 1

    def arrays(self):
        """(words, place, divisor) by shape number, as numpy arrays: ``divisor`` is
        10**decimals, negative for a negative number (see ``CamScan``)."""
        if self._arrays is None:
            divisor = _POW10[np.array(self._decimals, dtype=np.intp)]
            divisor[np.array(self._negative, dtype=bool)] *= -1.0
            self._arrays = (np.array(self._words, dtype=np.intp),
                            np.array(self._place, dtype=np.intp), divisor)
        return self._arrays


class CamScan:
    """The lines ``first`` .. ``first + count - 1`` of ``lines``, scanned together.

    Per line ``k`` of the window (0-based): ``ok[k]`` is True for a CAM line the bulk path
    reads exactly, or a blank line; ``g[k]`` is 0 or 1 for a G0 / G1 word, -1 for none;
    ``has[k, a]`` and ``value[k, a]`` the presence and value of the X, Y, Z, F words
    (a = 0..3); ``taken`` the number of lines that are ok; ``next_run`` finds the runs
    of at least ``min_run`` lines that are ok.
    """

    __slots__ = ("first", "count", "ok", "g", "has", "value", "taken", "_starts", "_ends")

    def __init__(self, lines: list[str], first: int, count: int, shapes: Shapes,
                 min_run: int = 1):
        self.first = first
        self.count = count
        window = lines[first:first + count]
        raw = "\n".join(window).encode("utf-8", "surrogatepass")
        kinds = np.fromiter(map(shapes.__getitem__, raw.translate(_SHAPE_OF).split(b"\n")),
                            dtype=np.intp, count=count)
        ok = kinds != 0
        if not ok.all():
            raw = "\n".join(compress(window, ok.tolist())).encode("utf-8", "surrogatepass")
            kinds = kinds[ok]
        word_count, place, divisor = shapes.arrays()
        count_of = word_count[kinds]
        ends = np.cumsum(count_of)
        total = int(ends[-1]) if len(ends) else 0
        m = (np.fromstring(raw.translate(_NUMBERS_ONLY, b"."), dtype=np.int64, sep=" ")
             if total else np.zeros(0, dtype=np.int64))
        if len(m) != total:  # never expected: then nothing here is read in bulk
            ok[:] = False
            kinds = kinds[:0]
            ends = count_of = ends[:0]
        # Per line (of those ok) and word column: its number's index in ``m`` (a word a
        # line does not have reads the zero appended).
        where = place[kinds]
        present = where >= 0
        index = np.where(present, (ends - count_of)[:, None] + where, len(m))
        numbers = np.append(m, 0)[index]
        # |m| / -(10**q) is -(|m| / 10**q) exactly, and -0.0 for "-0".
        value = np.abs(numbers) / divisor[kinds]
        g_col = np.where(present[:, 4], numbers[:, 4], -1)
        if len(kinds) == count:
            has, values, g = present[:, :4], value[:, :4], g_col
        else:
            lines_ok = np.flatnonzero(ok)
            has = np.zeros((count, 4), dtype=bool)
            values = np.zeros((count, 4))
            g = np.full(count, -1, dtype=np.int64)
            has[lines_ok] = present[:, :4]
            values[lines_ok] = value[:, :4]
            g[lines_ok] = g_col
        wrong_g = g > 1  # G2, G10, G11, ...: the shapes of G0 and G1
        if wrong_g.any():
            ok &= ~wrong_g
        self.ok = ok
        self.g = g
        self.has = has
        self.value = values
        stop = np.flatnonzero(~ok)  # the lines not ok
        self.taken = count - len(stop)
        # The runs of at least ``min_run`` lines that are ok: [start, end).
        starts = np.concatenate(([0], stop + 1))
        ends = np.concatenate((stop, [count]))
        long = ends - starts >= min_run
        self._starts = starts[long].tolist()
        self._ends = ends[long].tolist()

    def next_run(self, k: int) -> tuple[int, int]:
        """The next run of lines that are ok, from line ``k`` on: (start, end), start >= k,
        ``(count, count)`` if there is none (a run ``k`` is in starts at ``k``)."""
        i = bisect_right(self._ends, k)
        if i == len(self._ends):
            return self.count, self.count
        return max(self._starts[i], k), self._ends[i]
