"""NURBS and spline blocks: G06.2 / G6.2 and G5.2 / G5.3 sequences, G5 and G5.1 moves.

What lives here: reading the blocks of a NURBS sequence into a ``NurbsCurve`` and a
``Nurbs`` segment, with a diagnostic at the line and column of the offending word for
every structural rule; the LinuxCNC cubic (G5) and quadratic (G5.1) splines as exact
Bezier ``Nurbs`` segments. What does not: modal state, units and offsets (the
``interpreter`` holds them and calls ``start``, ``take`` and ``finish`` here), or the
geometry itself (``nurbs``).

Grammar (the words of each block; ``interpreter`` has already applied F and the modes of
the first block, in LinuxCNC's order of execution):

* G06.2 / G6.2 (Fanuc, and LinuxCNC's G6.2 dialect, read by one grammar)::

      G06.2 [P<rank>] K<knot> [X Y Z] [R<weight>] [F] [Q<method>]   control point 0
      K<knot> [X Y Z] [R<weight>]                                    control points 1 ..
      [G6.2] K<knot>                                                 exactly rank of these

  P is the rank (order = degree + 1), 2 to 6, default 4; R the weight, default 1; a missing
  coordinate keeps the previous control point's. Each control-point block carries one
  knot, the knot-only blocks the remaining rank, so knots = points + rank. Q (LinuxCNC's
  interpolation method) is accepted and ignored; LinuxCNC's rule that its knots be
  integers is not enforced (any non-decreasing knots make a valid curve). The curve is
  made when the last knot-only block is read. Inside the sequence only these words and
  G6.2 itself may appear: another group-01 code, M2/M30 or the end of the file before it
  is complete is an error (before any knot-only block: Fanuc PS1005, E703; after some:
  PS1004, E702), anything else a foreign word (E701). A completed curve leaves no motion
  mode: the next move names its G code (Fanuc programs follow with G01).
* G5.2 / G5.3 (LinuxCNC, its interp_convert.cc convert_nurbs)::

      G5.2 [P<weight of the current point>] [L<order>] [X Y P<weight>]
      X Y P<weight>
      ...
      G5.3

  The current point is control point 0 (weight P of a first block without X Y, else 1);
  every further point needs both coordinates of the plane (X Y in G17, Z X in G18, Y Z
  in G19, as LinuxCNC since 2.10) and a weight P > 0. The order is 3 unless an L above 3
  is given (LinuxCNC ignores L <= 3: warning W107 for L1, L2). The knots are LinuxCNC's uniform
  clamped vector for n + 1 points of order k: k zeros, then 1, 2, ..., n - k + 1, then k
  times n - k + 2. A word of the plane's normal axis is refused (LinuxCNC keeps that
  coordinate where it is).
* G5 X Y [I J] P Q and G5.1 X Y I J (LinuxCNC convert_spline): a cubic Bezier with
  control points start, start + (I, J), end + (P, Q), end; a quadratic one with start,
  start + (I, J), end. A G5 without I J takes (-P, -Q) of the previous G5 (0 at first).
  Neither changes the modal motion mode (LinuxCNC's do not: ``X1`` after a G5 continues
  the G0 or G1 before it).

Distance modes. G90: coordinates are program coordinates (units, work and tool offsets
apply as to any point). G91: a G06.2 / G6.2 point is an increment from the previous
control point, the first from the current position (which it must then equal: its
increments are 0); a G5.2 point is an increment from the point where the sequence
started (LinuxCNC does not move its current point until G5.3); G5 and G5.1 end points as
any move, I J P Q always incremental. The first control point of a G06.2 / G6.2 curve must
be the current position within ``START_TOL``; the curve then starts there exactly.
"""

from __future__ import annotations

import math

import numpy as np

from .codes import code_text
from .lexer import Word
from .nurbs import MAX_ORDER, Nurbs, NurbsCurve, NurbsError

# plane -> (first axis, second axis, normal axis)
_PLANE_AXES = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}
G5, G5_1, G5_2, G5_3, G6_2 = (5,), (5, 1), (5, 2), (5, 3), (6, 2)
CODES = frozenset((G5, G5_1, G5_2, G5_3, G6_2))
"""The codes this module runs (all in modal group 1)."""

#: mm: the first control point of a G06.2 curve may miss the current position by this
#: much (a post-processor's rounding of the point it just moved to); the curve starts at
#: the current position itself.
START_TOL = 1e-4
DEFAULT_RANK = 4
G52_ORDER = 3

_OWN = {G5: "XYIJPQ", G5_1: "XYIJ", G5_2: "XYZPL", G5_3: "", G6_2: "XYZKRPQ"}
_SEQUENCE_WORDS = {G6_2: frozenset("XYZKR"), G5_2: frozenset("XYZPL")}
_RULE_CODES = {
    "degree": "E710", "too_few_points": "E710", "control_point": "E323", "weight": "E708",
    "knot_count": "E704", "knot_value": "E705", "knot_order": "E705",
    "clamped_start": "E706", "clamped_end": "E706", "multiplicity": "E707", "gap": "E707",
    "shape": "E710",
}


def own_words(code) -> str:
    """The letters a spline or NURBS code uses (the interpreter checks only the others)."""
    return _OWN[code]


def _first_col(block) -> int:
    cols = [w.col for w in block.words.values()] + [c.col for c in block.codes]
    return min(cols) if cols else 1


class Sequence:
    """A G06.2 / G6.2 or G5.2 block sequence being read (``interp.nurbs``).

    ``points``, ``weights``, ``knots`` in mm and as given; ``where`` maps each control
    point, weight and knot to the (line, col, source) of the word that gave it, for the
    diagnostics of ``NurbsError``.
    """

    def __init__(self, interp, block, cw, order: int):
        self.code = cw.code
        self.name = code_text("G", cw.code)
        self.line = block.line
        self.source = block.source
        self.order = order
        self.points: list[tuple[float, float, float]] = []
        self.weights: list[float] = []
        self.knots: list[float] = []
        self.where: dict[tuple[str, int], tuple] = {}
        self.knot_only = 0
        self.done = False
        self.start = interp.xyz
        self.feed = interp.feed
        self.exact_stop = interp.exact_stop
        self.blend_tol = interp.blend_tol

    def mark(self, item: str, index: int, block, word: Word | None) -> None:
        col = word.col if word is not None else _first_col(block)
        self.where[(item, index)] = (block.line, col, block.source)


# -- entry points (called by the interpreter) ---------------------------------------------
def start(interp, block, cw) -> None:
    """Run ``block``, whose motion code ``cw`` is one of ``CODES``."""
    if cw.code == G5 or cw.code == G5_1:
        _spline(interp, block, cw)
    elif cw.code == G5_3:
        raise interp._error(block, cw.col, "E712", "cannot use G5.3 without G5.2 first: "
                            "G5.3 ends a G5.2 block sequence")
    else:
        _check_motion(interp, block, cw)
        if cw.code == G6_2:
            _start_g6_2(interp, block, cw)
        else:
            _start_g5_2(interp, block, cw)


def take(interp, block) -> bool:
    """Offer ``block`` to the open sequence ``interp.nurbs``: True if it was consumed,
    False if the interpreter is to run it (the sequence has then ended cleanly)."""
    from .interpreter import G_GROUPS  # noqa: PLC0415 - the interpreter imports this module

    seq = interp.nurbs
    if not block.words and not block.codes:
        return True  # a line number or a block-deleted line: nothing to read
    foreign = [c for c in block.codes if c.code != seq.code and
               not (seq.code == G5_2 and c.code == G5_3)]
    ends = next((c for c in foreign if c.letter == "G" and G_GROUPS.get(c.code) == 1), None)
    stops = next((c for c in foreign if c.letter == "M" and c.code in ((2,), (30,))), None)
    if seq.done:
        restart = any(c.code == G6_2 for c in block.codes) and set(block.words) != {"K"}
        if ends is not None or "K" not in block.words or restart:
            interp.nurbs = None
            return False
        k = block.words["K"]
        if set(block.words) == {"K"}:
            raise interp._error(block, k.col, "E704", f"more knot-only blocks than the rank: "
                                f"the {seq.name} curve from line {seq.line} has its "
                                f"{seq.order} and is complete (knots = control points + rank)")
        raise interp._error(block, k.col, "E701", f"control point after the {seq.name} curve "
                            f"from line {seq.line} is complete: start a new curve with "
                            "G06.2")
    if ends is not None or stops is not None:
        _left(interp, block, seq, ends or stops)
    if foreign:
        c = foreign[0]
        raise interp._error(block, c.col, "E701", f"'{c.text}' inside the {seq.name} block "
                            f"sequence from line {seq.line}: expected only "
                            f"{_expected(seq)}")
    allowed = _SEQUENCE_WORDS[seq.code]
    for letter, word in sorted(block.words.items(), key=lambda kv: kv[1].col):
        if letter not in allowed:
            raise interp._error(block, word.col, "E701", f"word '{letter}{word.text}' inside "
                                f"the {seq.name} block sequence from line {seq.line}: "
                                f"expected only {_expected(seq)}")
    if seq.code == G6_2:
        _take_g6_2(interp, block, seq)
    else:
        _take_g5_2(interp, block, seq)
    return True


def finish(interp, block_line: int, source: str) -> None:
    """The program ends (end of file) with ``interp.nurbs`` open: an error unless done."""
    seq = interp.nurbs
    if seq is None or seq.done:
        return
    raise _left_error(interp, seq, block_line, 1, source, "the end of the file")


# -- G06.2 / G6.2 ------------------------------------------------------------------------
def _check_motion(interp, block, cw) -> None:
    if interp.inverse_time:
        raise interp._error(block, cw.col, "E712", f"'{cw.text}' in inverse time mode (G93): "
                            "a NURBS curve needs a feed rate (G94)")
    if interp.feed == 0.0:
        raise interp._error(block, cw.col, "E305", f"cannot make a nurbs curve ('{cw.text}') "
                            "with zero feed rate: expected an F word on this line or before")


def _start_g6_2(interp, block, cw) -> None:
    words = block.words
    p = words.get("P")
    order = DEFAULT_RANK
    if p is not None:
        order = _order(interp, block, p, f"rank 'P{p.text}'", 2)
    q = words.get("Q")
    if q is not None and not (q.value == int(q.value) and 1 <= q.value <= 3):
        raise interp._error(block, q.col, "E710", f"interpolation method 'Q{q.text}' with "
                            f"'{cw.text}': expected 1, 2 or 3 (it is accepted and ignored)")
    seq = Sequence(interp, block, cw, order)
    k = words.get("K")
    if k is None:
        raise interp._error(block, cw.col, "E711", f"knot K missing in '{cw.text}': every "
                            "control-point block carries one knot")
    point = _g6_point(interp, block, seq, interp.xyz)
    if math.dist(point, interp.xyz) > START_TOL:
        w = _first_of(words, "XYZ") or k
        cur = interp.program_position()
        given = tuple((v - o) / interp.unit for v, o in zip(point, interp.offset))
        raise interp._error(block, w.col, "E709", "first nurbs control point "
                            f"({_xyz(given)}) differs from the current position "
                            f"({_xyz(cur)}): the curve must start where the tool is")
    _add_point(interp, block, seq, interp.xyz, k)
    interp.nurbs = seq
    interp.motion = None


def _take_g6_2(interp, block, seq: Sequence) -> None:
    words = block.words
    k = words.get("K")
    if k is None:
        w = next(iter(sorted(words.values(), key=lambda w: w.col)), None)
        col = w.col if w is not None else _first_col(block)
        raise interp._error(block, col, "E711", f"knot K missing in a block of the {seq.name} "
                            f"sequence from line {seq.line}: every block carries one knot")
    if len(words) == 1:
        seq.mark("knot", len(seq.knots), block, k)
        seq.knots.append(k.value)
        seq.knot_only += 1
        if seq.knot_only == seq.order:
            _emit(interp, seq)
            seq.done = True
        return
    if seq.knot_only:
        w = _first_of(words, "XYZR")
        raise interp._error(block, w.col, "E701", f"control point after a knot-only block in "
                            f"the {seq.name} sequence from line {seq.line}: the {seq.order} "
                            "knot-only blocks come last")
    _add_point(interp, block, seq, _g6_point(interp, block, seq, seq.points[-1]), k)


def _g6_point(interp, block, seq, previous) -> tuple[float, float, float]:
    """The control point of a block: absolute program coordinates (missing ones keep the
    previous point's), or increments from the previous point in G91."""
    unit = interp.unit
    out = list(previous)
    for axis, letter in enumerate("XYZ"):
        w = block.words.get(letter)
        if w is None:
            continue
        out[axis] = (w.value * unit + interp.offset[axis] if interp.absolute
                     else previous[axis] + w.value * unit)
    interp._check_reach(block, out, _first_col(block))
    return tuple(out)


def _add_point(interp, block, seq: Sequence, point, k: Word) -> None:
    r = block.words.get("R")
    index = len(seq.points)
    seq.mark("control point", index, block, _first_of(block.words, "XYZ") or k)
    seq.mark("weight", index, block, r or k)
    seq.mark("knot", len(seq.knots), block, k)
    seq.points.append(point)
    seq.weights.append(r.value if r is not None else 1.0)
    seq.knots.append(k.value)


# -- G5.2 / G5.3 -------------------------------------------------------------------------
def _start_g5_2(interp, block, cw) -> None:
    seq = Sequence(interp, block, cw, G52_ORDER)
    words = block.words
    p = words.get("P")
    first, second, _ = _PLANE_AXES[interp.plane]
    xy = "XYZ"[first] in words or "XYZ"[second] in words
    weight = p.value if p is not None and not xy else 1.0
    if not xy and p is not None and not p.value > 0:
        raise interp._error(block, p.col, "E708", f"weight 'P{p.text}' of the current point "
                            "with G5.2: expected P > 0")
    seq.points.append(interp.xyz)
    seq.weights.append(weight)
    seq.mark("control point", 0, block, None)
    seq.mark("weight", 0, block, p if not xy else None)
    interp.nurbs = seq
    interp.motion = None
    _g5_2_words(interp, block, seq)


def _take_g5_2(interp, block, seq: Sequence) -> None:
    end = next((c for c in block.codes if c.code == G5_3), None)
    if end is not None and block.words:
        w = min(block.words.values(), key=lambda w: w.col)
        raise interp._error(block, w.col, "E701", f"word '{w.letter}{w.text}' with G5.3: "
                            "G5.3 only ends the G5.2 sequence, expected it alone")
    _g5_2_words(interp, block, seq)
    if end is None:
        return
    if len(seq.points) < seq.order:
        raise interp._error(block, end.col, "E710", f"{len(seq.points)} control points (the "
                            f"current point and {len(seq.points) - 1} more) are too few for "
                            f"the G5.2 curve from line {seq.line} of order {seq.order}: "
                            f"expected at least {seq.order}")
    n, k = len(seq.points) - 1, seq.order
    seq.knots = [0.0] * k + [float(i - k + 1) for i in range(k, n + 1)] + \
        [float(n - k + 2)] * k
    _emit(interp, seq)
    interp.nurbs = None


def _g5_2_words(interp, block, seq: Sequence) -> None:
    words = block.words
    length = words.get("L")
    if length is not None:
        order = _order(interp, block, length, f"order 'L{length.text}'", 1)
        if order > G52_ORDER:
            seq.order = order
        elif order < G52_ORDER:
            interp._warn(block, length.col, "W107", f"'L{length.text}' is read as order 3: "
                         "LinuxCNC's G5.2 takes L only above 3")
    first, second, normal = _PLANE_AXES[interp.plane]
    names = "XYZ"[first] + " and " + "XYZ"[second]
    z = words.get("XYZ"[normal])
    if z is not None:
        raise interp._error(block, z.col, "E712", f"word '{z.letter}{z.text}' in a G5.2 "
                            f"sequence in G{interp.plane}: the curve lies in the plane, "
                            f"expected {names} with P")
    wx, wy = words.get("XYZ"[first]), words.get("XYZ"[second])
    if wx is None and wy is None:
        p = words.get("P")
        if p is not None and seq.points and (len(seq.points) > 1 or block.line != seq.line):
            raise interp._error(block, p.col, "E711", f"weight 'P{p.text}' without {names}: "
                                "only the first G5.2 block may give P alone (the weight of "
                                "the current point)")
        return
    if wx is None or wy is None:
        w = wx or wy
        raise interp._error(block, w.col, "E711", f"'{w.letter}{w.text}' alone: a G5.2 "
                            f"control point needs both {names}")
    p = words.get("P")
    if p is None or not p.value > 0:
        what = "missing" if p is None else f"'P{p.text}'"
        raise interp._error(block, p.col if p is not None else wx.col, "E708",
                            f"weight {what} for a G5.2 control point: expected P > 0 on "
                            "every control point")
    unit = interp.unit
    point = list(seq.start)
    for axis, w in ((first, wx), (second, wy)):
        # G91: LinuxCNC takes every point relative to where the sequence started
        point[axis] = w.value * unit + (interp.offset[axis] if interp.absolute
                                        else seq.start[axis])
    interp._check_reach(block, point, wx.col)
    index = len(seq.points)
    seq.mark("control point", index, block, min(wx, wy, key=lambda w: w.col))
    seq.mark("weight", index, block, p)
    seq.points.append(tuple(point))
    seq.weights.append(p.value)


# -- G5 / G5.1 ---------------------------------------------------------------------------
def _spline(interp, block, cw) -> None:
    words = block.words
    name = cw.text
    if interp.plane != 17:
        raise interp._error(block, cw.col, "E712", f"'{name}' outside the XY plane "
                            f"(G{interp.plane}): splines must be in the XY plane (G17)")
    z = words.get("Z")
    if z is not None:
        raise interp._error(block, z.col, "E712", f"word 'Z{z.text}' with '{name}': splines "
                            "may not move Z")
    if interp.feed == 0.0 and not interp.inverse_time:
        raise interp._error(block, cw.col, "E305", f"cannot make a spline ('{name}') with zero "
                            "feed rate: expected an F word on this line or before it")
    i, j = words.get("I"), words.get("J")
    unit = interp.unit
    if cw.code == G5_1:
        if i is None or j is None:
            raise interp._error(block, (i or j or cw).col, "E711", f"'{name}' needs both I "
                                "and J (the control point, from the start)")
    elif (i is None) != (j is None):
        raise interp._error(block, (i or j).col, "E711", f"'{name}' needs both I and J, or "
                            "neither (then the previous G5's -P, -Q)")
    start = interp.xyz
    end = interp._end_point(block, words)
    interp._check_reach(block, end, cw.col)
    d1 = (i.value * unit, j.value * unit) if i is not None else interp.spline_tangent
    points = [start, (start[0] + d1[0], start[1] + d1[1], start[2])]
    if cw.code == G5:
        p, q = words.get("P"), words.get("Q")
        if p is None or q is None:
            raise interp._error(block, (p or q or cw).col, "E711", f"'{name}' needs both P and "
                                "Q (the second control point, from the end)")
        points.append((end[0] + p.value * unit, end[1] + q.value * unit, start[2]))
        interp.spline_tangent = (-p.value * unit, -q.value * unit)
    end = (end[0], end[1], start[2])
    points.append(end)
    order = len(points)
    feed = interp.feed
    pts = np.array(points)
    if np.all(pts == pts[0]):
        return  # a spline of no length: nothing moves
    try:
        curve = NurbsCurve(order - 1, pts, np.ones(order), [0.0] * order + [1.0] * order)
    except NurbsError as error:  # only non-finite words get here
        raise interp._error(block, cw.col, _RULE_CODES[error.rule], error.message) from None
    if interp.inverse_time:
        feed = interp._inverse_feed(block, curve.length, name, cw.col)
    seg = Nurbs(curve, feed, block.line, interp.exact_stop, interp.blend_tol)
    interp._emit_curve(seg)


# -- shared ------------------------------------------------------------------------------
def _order(interp, block, word: Word, what: str, low: int) -> int:
    value = word.value
    if value != int(value) or not low <= value <= MAX_ORDER:
        raise interp._error(block, word.col, "E710", f"{what} is out of range: expected a "
                            f"whole number from {low} to {MAX_ORDER}")
    return int(value)


def _emit(interp, seq: Sequence) -> None:
    try:
        curve = NurbsCurve(seq.order - 1, np.array(seq.points), np.array(seq.weights),
                           np.array(seq.knots))
    except NurbsError as error:
        line, col, source = seq.where.get((error.item, error.index),
                                          (seq.line, 1, seq.source))
        raise interp._error_at(line, col, source, _RULE_CODES[error.rule],
                               _message(error, seq)) from None
    interp._emit_curve(Nurbs(curve, seq.feed, seq.line, seq.exact_stop, seq.blend_tol))


def _message(error: NurbsError, seq: Sequence) -> str:
    text = error.message
    if seq.code == G6_2:  # Fanuc words: the order is the rank P, weights are R, knots K
        text = text.replace("order", "rank")
    return f"{text} (in the {seq.name} curve from line {seq.line})"


def _left(interp, block, seq: Sequence, cw) -> None:
    raise _left_error(interp, seq, block.line, cw.col, block.source, f"'{cw.text}'")


def _left_error(interp, seq: Sequence, line: int, col: int, source: str, what: str):
    if seq.code == G5_2:
        return interp._error_at(line, col, source, "E703", f"{what} ends the G5.2 block "
                                f"sequence from line {seq.line} before G5.3: expected G5.3 to "
                                "end it")
    if seq.knot_only == 0:
        return interp._error_at(line, col, source, "E703", f"{what} leaves the {seq.name} "
                                f"block sequence from line {seq.line} before any knot-only "
                                f"block: expected {seq.order} blocks with only K (Fanuc PS1005)")
    return interp._error_at(line, col, source, "E702", f"{what} ends the {seq.name} block "
                            f"sequence from line {seq.line} after {seq.knot_only} knot-only "
                            f"block{'s' if seq.knot_only > 1 else ''}: expected {seq.order}, one "
                            "per rank (Fanuc PS1004)")


def _expected(seq: Sequence) -> str:
    if seq.code == G5_2:
        return "the plane's two coordinates with P (and L) until G5.3"
    return "K with X Y Z R, then knot-only K blocks"


def _first_of(words, letters: str) -> Word | None:
    found = [words[c] for c in letters if c in words]
    return min(found, key=lambda w: w.col) if found else None


def _xyz(p) -> str:
    return ", ".join(f"{v:.4f}" for v in p)
