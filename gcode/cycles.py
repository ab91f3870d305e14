"""Canned cycles: G73 G81 G82 G83 G85 G86 G87 G89 expanded to moves, as rs274 does.

Part of the ``interpreter`` (it works on its state); what lives here is only the
expansion of one canned-cycle block into rapid and feed ``Line``s and ``Dwell``s. What
does not: deciding that a block is a cycle, or any other code (``interpreter``).

In the selected plane, with (a, b) the plane axes and c its normal (G17: X Y / Z; G18:
Z X / Y; G19: Y Z / X), following rs274ngc ``convert_cycle_xy`` and LinuxCNC 2.9's
behaviour (each case checked against rs274's canonical moves):

* A block runs only with an axis word (or a polar word); the first block of a cycle
  needs R and the c word, later ones reuse them (and P, Q). L repeats it (not 0).
* In G90, R and c are absolute; in G91 the a, b words are increments applied at each
  repeat, R is measured from the c level before the block and c from R.
* The "initial level" is c where a series of cycles began (the first cycle after another
  motion or G80). With G98 the tool retracts to it (or to R if it is lower), with G99
  (rs274's default) to R; in G91, R is measured from it. If the initial level is below
  R, the tool first rises straight to R. It then moves to the hole: on the first repeat
  from above R at its current level then down to R, otherwise at the clearance level
  (then down to R if that is above R).
* The moves are made in exact-path mode (``exact_stop=True``), as LinuxCNC switches to
  it for the cycle; the first rise to R keeps the mode in force.
* G73 and G83 peck by Q (> 0); G83 retracts to R between pecks (rs274 2.9; older
  sources say the clearance level), G73 only by 0.010 inch (0.254 mm); both go back down
  to 0.010 inch above the last depth and end at the clearance level.
  G82 and G89 dwell P seconds at the bottom; G85 feeds out to R, then rapids to the
  clearance level; G89 feeds out to it; G86 dwells, stops the spindle and rapids out (the
  spindle must be turning); G87 back-bores (I J offset, K the top of the counterbore;
  XY plane only).
"""

from __future__ import annotations

import math

from .interpreter import _PLANE_INFO, Interpreter, _first_col, _frozen
from .parser import Block, CodeWord
from .segments import Dwell, Line

_DELTA = {True: 0.010, False: 0.010 * 25.4}  # G73/G83 back-off, program units
_NAMES = {17: "XY", 18: "XZ", 19: "YZ"}


def run(it: Interpreter, block: Block, motion: int, cw: CodeWord | None) -> None:
    """Expand one canned-cycle block (``motion`` 73 or 81-89) into segments."""
    words = block.words
    col = cw.col if cw is not None else _first_col(block)
    name = f"G{motion}"

    def fail(message: str, at: int = col) -> Exception:
        return it._error(block, at, "E314", message)

    if it.inverse_time:
        raise fail("cannot use inverse time feed with canned cycles: G94 first")
    if it.feed == 0.0:
        raise fail(f"cannot feed with zero feed rate in '{name}': expected an F word on "
                   "this line or before it")
    first = it.motion != motion
    p, q, n, *_ = _PLANE_INFO[it.plane]
    la, lb, lc = "XYZ"[p], "XYZ"[q], "XYZ"[n]
    plane = _NAMES[it.plane]

    r_word = words.get("R")
    if r_word is None and first:
        raise fail(f"r clearance plane unspecified in canned cycle '{name}': expected an R "
                   "word")
    r_value = r_word.value if r_word is not None else it.cycle_r
    c_word = words.get(lc)
    if c_word is None and first:
        raise fail(f"{lc} value unspecified in {plane} plane canned cycle '{name}'")
    c_value = c_word.value if c_word is not None else it.cycle_cc
    repeats = 1
    l_word = words.get("L")
    if l_word is not None:
        repeats = it._whole(block, l_word, "repeat count L")
        if repeats <= 0:
            raise fail(f"cannot do {repeats} repeats of cycle: expected L >= 1", l_word.col)

    unit = it.unit
    off = it.offset
    current = it.program_position()
    ca, cb, cc_now = current[p], current[q], current[n]
    if it.cycle_il is None:
        it.cycle_il = cc_now
    old = it.cycle_il
    polar = "@" in words or "^" in words
    if polar and it.plane != 17:
        raise it._error(block, (words.get("@") or words.get("^")).col, "E321",
                        "polar coordinates '@' and '^' can only be used in the XY plane (G17)")
    radius_inc = theta_inc = 0.0
    if it.absolute:
        a_inc = b_inc = 0.0
        r = r_value
        bottom = c_value
        if polar:
            radius = words["@"].value if "@" in words else math.hypot(ca, cb)
            theta = (math.radians(words["^"].value) if "^" in words
                     else math.atan2(cb, ca))
            aa, bb = radius * math.cos(theta), radius * math.sin(theta)
        else:
            aa = words[la].value if la in words else ca
            bb = words[lb].value if lb in words else cb
    else:
        a_inc = words[la].value if la in words else 0.0
        b_inc = words[lb].value if lb in words else 0.0
        if polar:
            radius_inc = words["@"].value if "@" in words else 0.0
            theta_inc = math.radians(words["^"].value) if "^" in words else 0.0
        r = r_value + old
        bottom = r + c_value
        aa, bb = ca, cb
    if r < bottom:
        raise fail(f"r less than {lc} in cycle in {plane} plane: R is {r:g}, the bottom "
                   f"{lc}{bottom:g}")

    # What each cycle needs, checked before anything moves.
    dwell = it.cycle_p
    if motion in (82, 86, 89):
        p_word = words.get("P")
        if p_word is None and first:
            raise fail(f"dwell time p word missing with '{name}'")
        if p_word is not None:
            dwell = p_word.value
    peck = it.cycle_q
    if motion in (73, 83):
        q_word = words.get("Q")
        if q_word is None and first:
            raise fail(f"q word missing with '{name}': expected the peck depth")
        if q_word is not None:
            peck = q_word.value
        if peck <= 0.0:
            raise fail(f"negative or zero q value used with '{name}': the peck depth must be "
                       "> 0", q_word.col if q_word is not None else col)
    ijk = it.cycle_ijk
    if motion == 87:
        if it.plane != 17:
            raise fail("G87 back boring is supported in the XY plane (G17) only")
        if first:
            for letter in "IJK":
                if letter not in words:
                    raise fail(f"{letter.lower()} word missing with G87")
        ijk = tuple(words[k].value if k in words else ijk[i] for i, k in enumerate("IJK"))
    limit = it.settings.max_loop_iterations
    if repeats > limit:
        raise fail(f"'L{l_word.text}' repeats more than Settings.max_loop_iterations "
                   f"({limit})", l_word.col)
    if motion in (73, 83) and (r - bottom) / peck > limit:
        raise fail(f"peck depth Q{peck:g} would make more than Settings.max_loop_iterations "
                   f"({limit}) pecks")
    if motion in (86, 87) and it.spindle == 0:
        raise fail(f"spindle not turning in '{name}': start it with M3 or M4", col)

    line = block.line
    segments = it.segments
    feed = it.feed

    def machine(a: float, b: float, c: float) -> tuple[float, float, float]:
        xyz = [0.0, 0.0, 0.0]
        xyz[p] = a * unit + off[p]
        xyz[q] = b * unit + off[q]
        xyz[n] = c * unit + off[n]
        return (xyz[0], xyz[1], xyz[2])

    def move(rapid: bool, a: float, b: float, c: float, exact: bool = True) -> None:
        xyz = machine(a, b, c)
        it._check_reach(block, xyz, col)
        end = _frozen(it._machine(xyz))
        if exact:
            seg = Line(it.position, end, None if rapid else feed, line, rapid, True, None)
        else:
            seg = Line(it.position, end, None if rapid else feed, line, rapid,
                       it.exact_stop, it.blend_tol)
        segments.append(seg)
        it.position = end
        it.xyz = xyz

    def hold(seconds: float) -> None:
        segments.append(Dwell(it.position, float(seconds), line))

    level = cc_now
    if old < r:  # first rise straight to R, in the mode in force
        move(True, ca, cb, r, exact=False)
        old = level = r
    clear = old if it.retract_old_z else r
    delta = _DELTA[it.inch]
    for turn in range(repeats):
        aa += a_inc
        bb += b_inc
        if radius_inc or theta_inc:
            if aa == 0.0 and bb == 0.0:
                raise it._error(block, (words.get("@") or words.get("^")).col, "E321",
                                "incremental motion with polar coordinates is indeterminate "
                                "when at the origin")
            radius = math.hypot(aa, bb) + radius_inc
            theta = math.atan2(bb, aa) + theta_inc
            aa, bb = radius * math.cos(theta), radius * math.sin(theta)
        if turn == 0 and level > r:
            move(True, aa, bb, level)
            move(True, aa, bb, r)
        else:  # at the clearance level already
            move(True, aa, bb, clear)
            if clear > r:
                move(True, aa, bb, r)
        if motion == 81:
            move(False, aa, bb, bottom)
            move(True, aa, bb, clear)
        elif motion == 82:
            move(False, aa, bb, bottom)
            hold(dwell)
            move(True, aa, bb, clear)
        elif motion == 83 or motion == 73:
            depth = r - peck
            while depth > bottom:
                move(False, aa, bb, depth)
                if motion == 83:
                    move(True, aa, bb, r)
                move(True, aa, bb, depth + delta)
                depth -= peck
            move(False, aa, bb, bottom)
            move(True, aa, bb, clear)
        elif motion == 85:
            move(False, aa, bb, bottom)
            move(False, aa, bb, r)
            move(True, aa, bb, clear)
        elif motion == 86:
            move(False, aa, bb, bottom)
            hold(dwell)
            move(True, aa, bb, clear)
        elif motion == 87:
            oa, ob = aa + ijk[0], bb + ijk[1]
            top = bottom + ijk[2] if not it.absolute else ijk[2]
            move(True, oa, ob, r)
            move(True, oa, ob, bottom)
            move(True, aa, bb, bottom)
            move(False, aa, bb, top)
            move(False, aa, bb, bottom)
            move(True, oa, ob, bottom)
            move(True, oa, ob, clear)
            move(True, aa, bb, clear)
        else:  # 89
            move(False, aa, bb, bottom)
            hold(dwell)
            move(False, aa, bb, clear)
    it.cycle_r = r_value
    it.cycle_cc = c_value
    it.cycle_p = dwell
    it.cycle_q = peck
    it.cycle_ijk = ijk
