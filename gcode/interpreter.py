"""Modal interpreter: blocks to segments in mm, following LinuxCNC's rs274ngc.

This is the only module that knows what G-code words mean. It keeps the modal state
(position, units, plane, distance modes, motion mode, feed, path control), executes
each block in LinuxCNC's order of execution and emits ``Line``, ``Arc`` and ``Dwell``
segments in mm and mm/s. It stops at the first semantic error (``SemanticError``,
which carries one ``Diagnostic``).

What it does not do: read text (``parser``), plan time (``planner``), or support
anything outside the list below -- every other code or word is an error naming it.

Supported, with LinuxCNC's meaning:

* G0 G1 G2 G3 (IJK and R forms, P turns, helices, planes G17 G18 G19), G80 (no motion
  mode), G4 P (dwell seconds), G17 G18 G19, G20 G21, G90 G91, G90.1 G91.1, G94,
  G61 and G61.1 (both give ``exact_stop=True``), G64 [P tolerance] [Q, ignored],
  G40 and G49 (cancel cutter radius and tool length compensation: accepted because
  they select the state the interpreter is always in).
* M0 M1 (a zero-second ``Dwell`` where the program pauses), M2 M30 (end), M3 M4 M5
  M6 M7 M8 M9, and S, T, N words: accepted, they move nothing.
* X Y Z I J K R F P Q words as used by the codes above.

Startup state (as rs274): position (0, 0, 0), G21, G17, G90, G91.1, G94, G64, no
motion mode (so ``X1`` before any G0/G1/G2/G3 is an error, E302), feed rate 0 (so a
G1 before any F is an error, E305).

Details that follow rs274 (each checked against it): a block with axis words and no
motion code continues the modal motion; a block with only I/J/K continues a modal arc;
G0 or G1 with no axis words is a zero-length move (emitted; the planner skips it); G80
beside another motion code on the same line gives way to it; an IJK arc that ends where
it starts is a full circle (P whole turns in all), an R arc that does is an error.

Order of execution within a block (LinuxCNC): F; S, T, M6, M3-M5, M7-M9; G4; plane;
units; G40, G49; path control; distance modes; motion; M0, M1, M2, M30. One consequence
kept on purpose: an F word on the same line as a G20/G21 that changes units is read in
the units in force *before* that line (``G20 F10`` reached in G21 is 10 mm/min), as
LinuxCNC does; warning W101 says so.

Units: lengths are converted to mm once, here: coordinates, I J K, R, G64 P by 25.4 in
G20; F (per minute) becomes mm/s = F * unit / 60. LinuxCNC's arc tolerances are applied
in program units and its error messages give program units, as LinuxCNC's do.

Arc checks (rs274ngc interp_arc.cc, interp_internal.hh): with r1, r2 the start and end
radii of a centre-format arc, abs_err = |r1 - r2| and rel_err = abs_err / max(r1, r2),
the arc is rejected if abs_err > 100 * t_abs, or if abs_err > t_abs and rel_err > 0.001,
where t_abs = 2 * 0.001 * sqrt(2) inch or 2 * 0.01 * sqrt(2) mm. A radius below
0.00005 inch (0.00127 mm) is a zero-radius arc. An R-form arc may miss its end point by
that same radius tolerance. An accepted arc keeps its programmed end point (the ``Arc``
segment is then a slight spiral).
"""

from __future__ import annotations

import math
import struct

import numpy as np

from . import diagnostics as D
from .codes import Code
from .diagnostics import Diagnostic
from .expr import EvalError, LexError
from .lexer import Assign, Word
from .params import Parameters
from .parser import Block, CodeWord, code_of_value
from .segments import Arc, Dwell, Line

# Modal group of each supported code (LinuxCNC's group numbers).
G_GROUPS: dict[Code, int] = {
    (0,): 1, (1,): 1, (2,): 1, (3,): 1, (80,): 1,
    (4,): 0,
    (17,): 2, (18,): 2, (19,): 2,
    (90,): 3, (91,): 3,
    (90, 1): 4, (91, 1): 4,
    (94,): 5,
    (20,): 6, (21,): 6,
    (40,): 7,
    (49,): 8,
    (61,): 13, (61, 1): 13, (64,): 13,
}
M_GROUPS: dict[Code, int] = {
    (0,): 4, (1,): 4, (2,): 4, (30,): 4,
    (6,): 6,
    (3,): 7, (4,): 7, (5,): 7,
    (7,): 8, (8,): 8, (9,): 8,
}

# What known but unsupported codes do, for the error message.
_UNSUPPORTED_G: dict[Code, str] = {
    (5,): "cubic spline", (5, 1): "quadratic spline", (5, 2): "NURBS", (5, 3): "NURBS",
    (6, 2): "NURBS", (7,): "lathe diameter mode", (8,): "lathe radius mode",
    (10,): "offset and tool table writes", (28,): "reference return",
    (28, 1): "reference position", (30,): "reference return", (30, 1): "reference position",
    (33,): "spindle-synchronized motion", (33, 1): "rigid tapping",
    (41,): "cutter radius compensation", (41, 1): "cutter radius compensation",
    (42,): "cutter radius compensation", (42, 1): "cutter radius compensation",
    (43,): "tool length offset", (43, 1): "tool length offset", (43, 2): "tool length offset",
    (52,): "local coordinate offset", (53,): "machine coordinates",
    (70,): "lathe finishing cycle; Mach3 posts use it for inch units",
    (71,): "lathe roughing cycle; Mach3 posts use it for mm units",
    (72,): "lathe roughing cycle",
    (73,): "canned cycle", (74,): "canned cycle", (76,): "threading cycle",
    (92,): "coordinate system offset", (92, 1): "coordinate system offset",
    (92, 2): "coordinate system offset", (92, 3): "coordinate system offset",
    (93,): "inverse time feed", (95,): "feed per revolution",
    (96,): "constant surface speed", (97,): "spindle speed mode",
    (98,): "canned cycle return level", (99,): "canned cycle return level",
    (17, 1): "UV plane", (18, 1): "WU plane", (19, 1): "VW plane",
}
_UNSUPPORTED_G.update({(n,): "canned cycle" for n in range(81, 90)})
_UNSUPPORTED_G.update({(n,): "work coordinate system" for n in range(54, 60)})
_UNSUPPORTED_G.update({(59, k): "work coordinate system" for k in (1, 2, 3)})
_UNSUPPORTED_G.update({(38, k): "probing" for k in (2, 3, 4, 5)})
_UNSUPPORTED_M: dict[Code, str] = {
    (19,): "spindle orientation", (60,): "pallet change", (61,): "set tool number",
    (98,): "subprogram call", (99,): "subprogram return",
    (70,): "modal state save", (71,): "modal state", (72,): "modal state restore",
    (73,): "modal state save",
}
_UNSUPPORTED_M.update({(n,): "override control" for n in range(48, 54)})
_UNSUPPORTED_M.update({(n,): "digital or analog I/O" for n in range(62, 69)})
_UNSUPPORTED_M.update({(n,): "user-defined M code" for n in range(100, 200)})

_SUPPORTED_G_TEXT = ("G0 G1 G2 G3 G4 G17 G18 G19 G20 G21 G40 G49 G61 G61.1 G64 G80 "
                     "G90 G90.1 G91 G91.1 G94")
_SUPPORTED_M_TEXT = "M0 M1 M2 M3 M4 M5 M6 M7 M8 M9 M30"

SUPPORTED_LETTERS = frozenset("XYZIJKRFPQST")
_FAST_LETTERS = frozenset("XYZF")
_UNSUPPORTED_LETTERS = {
    "A": "rotary axis", "B": "rotary axis", "C": "rotary axis",
    "U": "axis", "V": "axis", "W": "axis",
    "D": "cutter radius offset", "H": "tool length offset",
    "E": "extruder or threading", "L": "G10 and canned cycle",
}

# Plane -> (first axis, second axis, normal axis, first centre letter, second centre
# letter, the centre letter not allowed, axis letters, plane name).
_PLANE_INFO = {
    17: (0, 1, 2, "I", "J", "K", "XY"),
    18: (2, 0, 1, "K", "I", "J", "XZ"),
    19: (1, 2, 0, "J", "K", "I", "YZ"),
}
_AXES = "XYZ"

MM_PER_INCH = 25.4
# rs274ngc interp_internal.hh, in program units.
_CENTER_ARC_TOL = {True: 2 * 0.001 * math.sqrt(2.0), False: 2 * 0.01 * math.sqrt(2.0)}
_RADIUS_TOL = {True: 0.00005, False: 0.00005 * MM_PER_INCH}
_SPIRAL_REL_TOL = 0.001
_TINY = 1e-12  # arc_data_r: a chord this close to the diameter is a semicircle
# A centre-format arc whose end is this close to its start (mm) is a full circle (and not
# a sliver of arc that rounding put a hair's breadth past the start).
_FULL_CIRCLE_CHORD = 1e-9
_TWO_PI = 2.0 * math.pi


class SemanticError(Exception):
    """The first semantic error of a program; ``diagnostic`` says where and why."""

    def __init__(self, diagnostic: Diagnostic):
        super().__init__(diagnostic.message)
        self.diagnostic = diagnostic


def ends_program(block: Block) -> bool:
    """True if ``block`` holds M2 or M30 (used to stop reading a broken program)."""
    return any(c.letter == "M" and c.code in ((2,), (30,)) for c in block.codes)


def _fmt(x: float) -> str:
    return f"{x:.4f}"


class Interpreter:
    """Modal state and the segments emitted so far; feed it blocks with ``execute``."""

    def __init__(self, filename: str, fast: bool = True):
        self.filename = filename
        self.fast = fast  # False runs every block through the general path
        self.position = _frozen((0.0, 0.0, 0.0))  # mm, shared with the last segment
        self.xyz = (0.0, 0.0, 0.0)  # the same, as Python floats
        self.inch = False
        self.unit = 1.0  # mm per program unit
        self.inch_used = False
        self.plane = 17
        self.absolute = True
        self.arc_absolute = False
        self.motion: int | None = None  # 0, 1, 2, 3 or None (startup, G80)
        self.feed = 0.0  # mm/s; 0 is "no feed rate set", as in rs274
        self.exact_stop = False
        self.blend_tol: float | None = None
        self.segments: list = []
        self.warnings: list[Diagnostic] = []
        self.end_line: int | None = None
        self._warned_q = False
        self.params = Parameters(self)
        self.line = 0  # the line being run (#<_line>)
        self.inverse_time = False
        self.tool_offset_on = False
        self.retract_old_z = False
        self.spindle = 0  # 1 clockwise (M3), -1 counterclockwise (M4), 0 stopped
        self.mist = False
        self.flood = False
        self.feed_word = 0.0  # the F number as programmed (#<_feed>)
        self.speed = 0.0  # S
        self.tool = 0  # the tool in the spindle (M6)
        self.selected_tool = 0  # the last T word

    # -- diagnostics -------------------------------------------------------------
    def _error(self, block: Block, col: int, code: str, message: str) -> SemanticError:
        return SemanticError(D.make(self.filename, block.line, col, code, message,
                                    block.source))

    def _warn(self, block: Block, col: int, code: str, message: str) -> None:
        self.warnings.append(D.make(self.filename, block.line, col, code, message,
                                    block.source, severity="warning"))

    # -- one block -----------------------------------------------------------------
    def execute(self, block: Block) -> None:
        """Run one block; raises ``SemanticError``. Sets ``end_line`` on M2/M30."""
        if block.dynamic is not None:
            block = self._resolve(block)
        if self.fast and _FAST_LETTERS.issuperset(block.words) and self._execute_fast(block):
            return
        self._execute(block)

    def _resolve(self, block: Block) -> Block:
        """The block with its values computed and its parameter settings made.

        In source order, as rs274ngc reads a line: every value is computed with the
        parameters as they were before the line, except that a setting creates a named
        parameter it sets (at 0) before the values after it are read; the settings then
        take effect together, before the block runs.
        """
        params = self.params
        self.line = block.line
        words = dict(block.words)
        codes = block.codes
        staged = []
        try:
            for item in block.dynamic:
                if item.__class__ is Assign:
                    key = params.target(item.target)
                    value = item.value
                    staged.append((key, value if value.__class__ is float
                                   else value.fn(params)))
                    continue
                value = item.value.fn(params)
                letter = item.letter
                if letter == "G" or letter == "M":
                    if codes is block.codes:
                        codes = list(codes)
                    codes.append(CodeWord(letter, code_of_value(letter, value, item.text,
                                                                item.col), block.line,
                                          item.col))
                else:
                    words[letter] = Word(letter, item.text, value, block.line, item.col)
        except (EvalError, LexError) as error:
            raise self._error(block, error.col, error.code, error.message) from None
        for key, value in staged:
            params.store(key, value)
        if codes is not block.codes:
            codes.sort(key=lambda c: c.col)
        return Block(block.line, block.source, codes, words, block.block_delete, block.number)

    # -- what parameters read ----------------------------------------------------------
    def program_position(self) -> tuple[float, float, float]:
        """The current point in program coordinates and units (#5420-#5422, #<_x>)."""
        unit = self.unit
        return tuple(v / unit for v in self.xyz)

    def motion_mode_number(self) -> float:
        return 800.0 if self.motion is None else float(self.motion * 10)

    def coord_system_number(self) -> float:
        return 540.0

    def system_parameter(self, n: int) -> float:
        """Read-only numbered parameters (``params.READ_ONLY``)."""
        if n == 5400:
            return float(self.tool)
        if 5420 <= n <= 5422:
            return self.program_position()[n - 5420]
        return 0.0

    def _execute_fast(self, block: Block) -> bool:
        """The blocks CAM output is made of: at most one G0/G1 and X Y Z F words.

        Returns False, having changed nothing, for any other block (and for any block
        that is an error), which ``_execute`` then runs in full. The result is the same
        either way (``tests/test_gcode_interpreter.py`` checks it).
        """
        words = block.words
        codes = block.codes
        if codes:
            if len(codes) != 1:
                return False
            cw = codes[0]
            if cw.letter != "G" or (cw.code != (1,) and cw.code != (0,)):
                return False
            motion = cw.code[0]
        elif "X" in words or "Y" in words or "Z" in words:
            cw = None
            motion = self.motion
            if motion != 0 and motion != 1:
                return False
        else:
            cw = None
            motion = None
        f = words.get("F")
        if f is not None:
            if f.value < 0:
                return False
            feed = f.value * self.unit / 60.0
        else:
            feed = self.feed
        if motion == 1 and feed == 0.0:
            return False
        self.feed = feed
        if motion is not None:
            self.motion = motion
            self._straight(block, motion, cw)
        return True

    def _execute(self, block: Block) -> None:
        words = block.words
        groups: dict[tuple[str, int], CodeWord] = {}
        bad: tuple[int, str, str] | None = None
        for cw in block.codes:
            group = (G_GROUPS if cw.letter == "G" else M_GROUPS).get(cw.code)
            if group is None:
                bad = bad or (cw.col, "E201", self._unsupported_code(cw))
                continue
            key = (cw.letter, group)
            other = groups.get(key)
            if other is not None:
                # rs274ngc read_g: G80 beside another motion code gives way to it.
                if key == ("G", 1) and (80,) in (cw.code, other.code):
                    if other.code == (80,):
                        groups[key] = cw
                    continue
                if bad is None:
                    bad = (cw.col, "E301", f"two codes from modal group {group} on one "
                           f"line: '{other.text}' and '{cw.text}', expected at most one")
                continue
            groups[key] = cw
        if not SUPPORTED_LETTERS.issuperset(words):
            for letter, word in words.items():
                if letter not in SUPPORTED_LETTERS and (bad is None or word.col < bad[0]):
                    kind = _UNSUPPORTED_LETTERS.get(letter, "")
                    kind = f" ({kind} words are not supported)" if kind else ""
                    bad = (word.col, "E202", f"unsupported word '{letter}{word.text}'{kind}: "
                           "expected X, Y, Z, I, J, K, R, F, P, Q, S or T")
        if bad is not None:
            raise self._error(block, *bad)

        motion_cw = groups.get(("G", 1))
        dwell_cw = groups.get(("G", 0))
        path_cw = groups.get(("G", 13))
        axis = "X" in words or "Y" in words or "Z" in words
        ijk = "I" in words or "J" in words or "K" in words

        # Which motion this block makes (rs274ngc enhance_block).
        if motion_cw is not None:
            motion = motion_cw.code[0]
            if motion == 80:
                if axis:
                    w = _first(words, "XYZ")
                    raise self._error(block, w.col, "E303", f"axis word '{w.letter}{w.text}' "
                                      "cannot be used with G80: expected G0, G1, G2 or G3")
                motion = None
        elif axis:
            if self.motion is None:
                w = _first(words, "XYZ")
                raise self._error(block, w.col, "E302", f"axis word '{w.letter}{w.text}' with "
                                  "no motion mode active: expected G0, G1, G2 or G3 first "
                                  "(cannot use axis values without a g code that uses them)")
            motion = self.motion
        elif ijk and self.motion in (2, 3):
            motion = self.motion  # a block like "I1" continues a modal arc
        else:
            motion = None
        arc = motion == 2 or motion == 3

        # Words that need a code to use them (rs274ngc check_g_codes, check_other_codes).
        if dwell_cw is not None:
            p = words.get("P")
            if p is None or p.value < 0:
                what = "missing" if p is None else f"'P{p.text}' is negative"
                raise self._error(block, dwell_cw.col, "E307", f"dwell time {what} with "
                                  "G4: expected P with the dwell time in seconds")
            if arc:
                raise self._error(block, dwell_cw.col, "E308", "G4 not allowed with G2 or G3 "
                                  "because they both use P")
        if ijk and not arc:
            w = _first(words, "IJK")
            raise self._error(block, w.col, "E304", f"{w.letter} word with no G2 or G3 to use it: "
                              f"'{w.letter}{w.text}' is an arc centre offset")
        g64 = path_cw is not None and path_cw.code == (64,)
        p = words.get("P")
        if p is not None:
            if g64 and p.value < 0:
                raise self._error(block, p.col, "E310", f"negative blend tolerance "
                                  f"'P{p.text}' with G64: expected P >= 0")
            if not (dwell_cw is not None or g64 or arc):
                raise self._error(block, p.col, "E304", f"P word with no G2, G3, G4 or G64 to use "
                                  f"it: 'P{p.text}'")
            if arc:
                turns = round(p.value)
                if abs(turns - p.value) > 0.001:
                    raise self._error(block, p.col, "E309", f"P value 'P{p.text}' not an "
                                      "integer with G2 or G3: expected a number of turns")
                if turns < 1:
                    raise self._error(block, p.col, "E309", f"P value 'P{p.text}' should be "
                                      "1 or greater with G2 or G3")
        q = words.get("Q")
        if q is not None and not g64:
            raise self._error(block, q.col, "E304", f"Q word with no G64 to use it: 'Q{q.text}'")
        r = words.get("R")
        if r is not None and not arc:
            raise self._error(block, r.col, "E304", f"R word with no g code that uses it: "
                              f"'R{r.text}' needs G2 or G3")

        # F, then everything that moves nothing.
        f = words.get("F")
        if f is not None:
            if f.value < 0:
                raise self._error(block, f.col, "E306", f"negative feed rate 'F{f.text}': "
                                  "expected F >= 0 (units per minute)")
            self.feed = f.value * self.unit / 60.0
            units_cw = groups.get(("G", 6))
            if units_cw is not None and (units_cw.code == (20,)) != self.inch:
                old = "inch" if self.inch else "mm"
                self._warn(block, f.col, "W101", f"'F{f.text}' is read in {old} per minute: "
                           f"it comes before '{units_cw.text}' in LinuxCNC's order of "
                           "execution; put F on a later line")

        if dwell_cw is not None:
            self.segments.append(Dwell(self.position, float(words["P"].value), block.line))

        if groups and (motion_cw is None or len(groups) > 1):
            self._modes(block, groups, path_cw)

        if motion_cw is not None and motion is None:
            self.motion = None
        elif motion is not None:
            self.motion = motion
            if motion == 0 or motion == 1:
                self._straight(block, motion, motion_cw)
            else:
                self._arc(block, motion, motion_cw)

        stop = groups.get(("M", 4))
        if stop is not None:
            if stop.code[0] in (0, 1):
                self.segments.append(Dwell(self.position, 0.0, block.line))
            else:
                self.end_line = block.line

    def _modes(self, block: Block, groups: dict, path_cw: CodeWord | None) -> None:
        """Plane, units, path control and distance modes, in that order."""
        cw = groups.get(("G", 2))
        if cw is not None:
            self.plane = cw.code[0]
        cw = groups.get(("G", 6))
        if cw is not None:
            self.inch = cw.code == (20,)
            self.unit = MM_PER_INCH if self.inch else 1.0
            self.inch_used = self.inch_used or self.inch
        if path_cw is not None:
            if path_cw.code == (64,):
                p = block.words.get("P")
                self.exact_stop = False
                # P0 is LinuxCNC's "no tolerance" (blend as fast as possible), as bare G64.
                self.blend_tol = p.value * self.unit if p is not None and p.value > 0 else None
                q = block.words.get("Q")
                if q is not None and not self._warned_q:
                    self._warned_q = True
                    self._warn(block, q.col, "W104", f"'Q{q.text}' (naive CAM tolerance) with "
                               "G64 is accepted and ignored")
            else:
                self.exact_stop = True
                self.blend_tol = None
        cw = groups.get(("G", 3))
        if cw is not None:
            self.absolute = cw.code == (90,)
        cw = groups.get(("G", 4))
        if cw is not None:
            self.arc_absolute = cw.code == (90, 1)

    def _unsupported_code(self, cw: CodeWord) -> str:
        table = _UNSUPPORTED_G if cw.letter == "G" else _UNSUPPORTED_M
        what = table.get(cw.code)
        what = f" ({what})" if what else ""
        supported = _SUPPORTED_G_TEXT if cw.letter == "G" else _SUPPORTED_M_TEXT
        return f"unsupported code '{cw.text}'{what}: expected one of {supported}"

    # -- motion --------------------------------------------------------------------
    def _end_point(self, words: dict[str, Word]) -> tuple[float, float, float]:
        unit = self.unit
        x, y, z = self.xyz
        wx, wy, wz = words.get("X"), words.get("Y"), words.get("Z")
        if self.absolute:
            if wx is not None:
                x = wx.value * unit
            if wy is not None:
                y = wy.value * unit
            if wz is not None:
                z = wz.value * unit
        else:
            if wx is not None:
                x += wx.value * unit
            if wy is not None:
                y += wy.value * unit
            if wz is not None:
                z += wz.value * unit
        return x, y, z

    def _straight(self, block: Block, motion: int, motion_cw: CodeWord | None) -> None:
        if motion == 1 and self.feed == 0.0:
            col = motion_cw.col if motion_cw is not None else _first_col(block)
            raise self._error(block, col, "E305", "cannot do g1 with zero feed rate: "
                              "expected an F word on this line or before it")
        xyz = self._end_point(block.words)
        end = _frozen(xyz)
        if motion == 0:
            seg = Line(self.position, end, None, block.line, True, self.exact_stop,
                       self.blend_tol)
        else:
            seg = Line(self.position, end, self.feed, block.line, False, self.exact_stop,
                       self.blend_tol)
        self.segments.append(seg)
        self.position = end
        self.xyz = xyz

    def _arc(self, block: Block, motion: int, motion_cw: CodeWord | None) -> None:
        words = block.words
        name = f"G{motion}"
        col = motion_cw.col if motion_cw is not None else _first_col(block)
        r = words.get("R")
        ijk = [w for w in (words.get("I"), words.get("J"), words.get("K")) if w is not None]
        # rs274ngc convert_arc, in its order.
        if r is None and not ijk:
            raise self._error(block, col, "E401", f"R i j k words all missing for arc "
                              f"'{name}': expected I, J, K (centre) or R (radius)")
        if r is not None and ijk:
            w = min(ijk, key=lambda w: w.col)
            raise self._error(block, max(r.col, w.col), "E402", "mixed radius-ijk format for "
                              f"arc: 'R{r.text}' and '{w.letter}{w.text}', expected one or "
                              "the other")
        if self.feed == 0.0:
            raise self._error(block, col, "E305", f"cannot make arc with zero feed rate "
                              f"('{name}'): expected an F word on this line or before it")
        p, q, n, first, second, other, plane_name = _PLANE_INFO[self.plane]
        unit = self.unit
        start = self.xyz
        if r is None:
            wrong = words.get(other)
            if wrong is not None:
                raise self._error(block, wrong.col, "E403", f"{other} word given for arc in "
                                  f"{plane_name} plane (G{self.plane}): expected {first} "
                                  f"and {second}")
            w1, w2 = words.get(first), words.get(second)
            if self.arc_absolute and (w1 is None or w2 is None):
                missing = first if w1 is None else second
                raise self._error(block, col, "E404", f"{missing} word missing in absolute "
                                  "center arc (G90.1): expected both "
                                  f"{first} and {second}")
        else:
            a1, a2 = _AXES[p], _AXES[q]
            if a1 not in words and a2 not in words:
                raise self._error(block, col, "E405", f"{a1} and {a2} words missing for arc "
                                  f"in {plane_name} plane: an R-form arc needs an end point")

        end = self._end_point(words)
        s1, s2 = start[p], start[q]
        e1, e2 = end[p], end[q]
        inch = self.inch
        radius_tol = _RADIUS_TOL[inch] * unit  # mm
        if r is None:
            o1 = w1.value * unit if w1 is not None else 0.0
            o2 = w2.value * unit if w2 is not None else 0.0
            c1, c2 = (o1, o2) if self.arc_absolute else (s1 + o1, s2 + o2)
            r1 = math.hypot(c1 - s1, c2 - s2)
            r2 = math.hypot(c1 - e1, c2 - e2)
            geometry = (f"start=({_AXES[p]}{_fmt(s1 / unit)},{_AXES[q]}{_fmt(s2 / unit)}) "
                        f"center=({_AXES[p]}{_fmt(c1 / unit)},{_AXES[q]}{_fmt(c2 / unit)}) "
                        f"end=({_AXES[p]}{_fmt(e1 / unit)},{_AXES[q]}{_fmt(e2 / unit)}) "
                        f"r1={_fmt(r1 / unit)} r2={_fmt(r2 / unit)}")
            if r1 < radius_tol or r2 < radius_tol:
                raise self._error(block, col, "E406", f"zero-radius arc '{name}': {geometry}")
            abs_err = abs(r1 - r2) / unit
            rel_err = abs(r1 - r2) / max(r1, r2)
            t_abs = _CENTER_ARC_TOL[inch]
            if abs_err > 100.0 * t_abs or (rel_err > _SPIRAL_REL_TOL and abs_err > t_abs):
                raise self._error(block, col, "E407", "radius to end of arc differs from "
                                  f"radius to start: {geometry} abs_err={abs_err:.4g} "
                                  f"rel_err={rel_err * 100:.4f}%")
        else:
            c1, c2 = self._r_centre(block, col, name, motion, r, s1, s2, e1, e2, radius_tol)

        turns = round(words["P"].value) if "P" in words else 1
        if r is None and math.hypot(e1 - s1, e2 - s2) <= _FULL_CIRCLE_CHORD:
            sweep = 0.0  # a full circle, not a sliver: the end is the start
        else:
            sweep = (math.atan2(e2 - c2, e1 - c1) - math.atan2(s2 - c2, s1 - c1))
        if motion == 3:
            if sweep <= 0.0:
                sweep += _TWO_PI
            sweep += (turns - 1) * _TWO_PI
        else:
            if sweep >= 0.0:
                sweep -= _TWO_PI
            sweep -= (turns - 1) * _TWO_PI
        centre = [0.0, 0.0, 0.0]
        centre[p], centre[q], centre[n] = c1, c2, start[n]
        end_arr = _frozen(end)
        self.segments.append(Arc(self.position, end_arr, _frozen(centre), self.plane, sweep,
                                 self.feed, block.line, self.exact_stop, self.blend_tol))
        self.position = end_arr
        self.xyz = end

    def _r_centre(self, block: Block, col: int, name: str, motion: int, r: Word,
                  s1: float, s2: float, e1: float, e2: float,
                  radius_tol: float) -> tuple[float, float]:
        """Centre of an R-form arc (rs274ngc arc_data_r); all lengths in mm."""
        unit = self.unit
        if e1 == s1 and e2 == s2:
            raise self._error(block, col, "E409", f"current point same as end point of arc "
                              f"'{name}' with 'R{r.text}': an R-form arc cannot be a full "
                              "circle, expected I, J or K")
        radius = r.value * unit
        abs_radius = abs(radius)
        m1, m2 = (s1 + e1) / 2.0, (s2 + e2) / 2.0
        half = math.hypot(m1 - e1, m2 - e2)
        if half - abs_radius > radius_tol:
            raise self._error(block, r.col, "E408", f"arc radius too small to reach end "
                              f"point: 'R{r.text}' but the end point is "
                              f"{_fmt(2 * half / unit)} away, expected |R| >= "
                              f"{_fmt(half / unit)}")
        if abs_radius < radius_tol:
            raise self._error(block, r.col, "E406", f"zero-radius arc '{name}' with "
                              f"'R{r.text}'")
        if half / abs_radius > 1.0 - _TINY:
            half = abs_radius  # allow a small error for a semicircle
        # R > 0 is the short way round, R < 0 the long way [NCMS p. 21].
        direction = math.atan2(e2 - s2, e1 - s1)
        if (motion == 2) == (radius > 0):
            theta = direction - math.pi / 2.0
        else:
            theta = direction + math.pi / 2.0
        offset = abs_radius * math.cos(math.asin(half / abs_radius))
        return m1 + offset * math.cos(theta), m2 + offset * math.sin(theta)


_pack3 = struct.Struct("3d").pack


def _frozen(values) -> np.ndarray:
    """A read-only float array of shape (3,) (segments share their end points)."""
    return np.frombuffer(_pack3(*values), dtype=float)


def _first(words: dict[str, Word], letters: str) -> Word:
    """The leftmost of ``words`` whose letter is in ``letters``."""
    return min((words[c] for c in letters if c in words), key=lambda w: w.col)


def _first_col(block: Block) -> int:
    cols = [w.col for w in block.words.values()] + [c.col for c in block.codes]
    return min(cols) if cols else 1
