"""Modal interpreter: blocks to segments in mm, following LinuxCNC's rs274ngc.

This is the only module (with ``cycles`` and ``nurbs_blocks``, its canned-cycle and NURBS
parts) that knows what G-code words mean. It keeps the modal state (position, units, plane, distance modes, motion
mode, feed, path control, offsets, tool), executes each block in LinuxCNC's order of
execution and emits ``Line``, ``Arc``, ``Dwell`` and ``Nurbs`` segments in mm and mm/s, in
machine coordinates. It stops at the first semantic error (``SemanticError``, which carries one
``Diagnostic``).

What it does not do: read text (``parser``), run o-word control flow (``control``),
plan time (``planner``), or support anything outside the list below -- every other code
or word is an error naming it.

Supported, with LinuxCNC's meaning (``SUPPORTED`` below is the table the README shows):

* Motion: G0 G1 G2 G3 (IJK and R forms, P turns, helices in G17 G18 G19), G80, canned
  cycles G73 G81 G82 G83 G85 G86 G87 G89 with G98/G99 and L repeats (``cycles``), G4 P
  dwell, G53 (machine coordinates, with G0 or G1), G28/G30 (via an intermediate point
  to ``Settings.g28_position``/``g30_position``), G28.1/G30.1 (store them); NURBS
  G06.2 / G6.2 and G5.2 / G5.3 block sequences and the G5 / G5.1 splines, read by
  ``nurbs_blocks`` into ``Nurbs`` segments.
* Modes: G17 G18 G19, G20 G21, G90 G91, G90.1 G91.1, G93 (inverse time) G94, G61
  G61.1 (both ``exact_stop=True``), G64 [P tolerance] [Q, ignored], G40, G43 [H] G43.1
  G43.2 G49 (tool length offsets from ``Settings.tool_table``), G54-G59.3, G10 L1 (tool
  table), G10 L2/L20 (coordinate systems), G92 G92.1 G92.2 G92.3 G52.
* M0 M1 (a zero-second ``Dwell`` where the program pauses), M2 M30 (end), M3 M4 M5 (the
  spindle: G86 and G87 need it turning), M6 M61 (tool change), M7 M8 M9, and S, T, N
  words: they move nothing.
* Words X Y Z, rotary A B C (degrees, never scaled by G20; offsets, G92, G10, G28/G30
  and G53 apply to them; F is degrees per minute for a move of them alone, and G93
  measures such a move in degrees), polar ``@`` (radius) ``^`` (angle, degrees) in the XY
  plane, I J K R F P Q H L; values may be expressions and parameters (``expr``,
  ``params``).
* G10 L2/L20 R: the coordinate system rotated about Z (``_machine``), as LinuxCNC's canon
  does it; G53 moves ignore it; arcs in it must be in G17.

Coordinates: segments are in machine coordinates. A programmed point p (program units)
is at machine p * unit + offset, where offset = G54..G59.3 origin + G92/G52 offset +
tool length offset (G43), all in mm; G53 points are machine coordinates. Changing an
offset does not move the machine: it changes the program coordinates of where it is.

Startup state (as rs274): machine position ``Settings.start`` ((0, 0, 0)), G21, G17,
G90, G91.1, G94, G64, G99 (rs274 starts in the R-plane retract mode), the coordinate
system ``Settings.coordinate_system`` (G54), no motion mode (so ``X1`` before any G0/G1
is an error, E302), feed rate 0 (so a G1 before any F is an error, E305).

Details that follow rs274 (each checked against it): a block with axis words and no
motion code continues the modal motion; a block with only I/J/K continues a modal arc;
G0 or G1 with no axis words is a zero-length move (emitted; the planner skips it); G80
beside another motion code on the same line gives way to it; an IJK arc that ends where
it starts is a full circle (P whole turns in all), an R arc that does is an error.
Switching between G93 and G94 sets the feed rate to 0; in G93 every G1, G2, G3 needs its
own F, and a move of length L takes 1/F minutes (feed = L * F / 60 mm/s). G92 and G10
take their axis values as absolute whatever G90/G91; G10 L20 and G92 make the current
point have the given coordinates. G28 with no axis words first makes a zero-length move
(as rs274 does), then goes to the stored position.

Order of execution within a block (LinuxCNC): G93/G94; F; S; T; M6, M61; M3-M5; M7-M9;
G4; plane; units; G40; G43/G49; G54-G59.3; path control; distance modes; G98/G99; G10,
G28, G30, G52, G92 family; motion (with G53); M0, M1, M2, M30. One consequence kept on
purpose: an F word on the same line as a G20/G21 that changes units is read in the units
in force *before* that line (``G20 F10`` reached in G21 is 10 mm/min), as LinuxCNC does;
warning W101 says so.

Units: lengths are converted to mm once, here: coordinates, I J K, R, G64 P by 25.4 in
G20; F (per minute) becomes mm/s = F * unit / 60. LinuxCNC's arc tolerances are applied
in program units and its error messages give program coordinates, as LinuxCNC's do.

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
from itertools import repeat

import numpy as np

from . import diagnostics as D
from .codes import Code
from .diagnostics import Diagnostic
from .expr import EvalError, LexError
from .lexer import Assign, Word
from .params import Parameters, integer
from .parser import Block, CodeWord, code_of_value
from . import nurbs_blocks
from .segments import XYZ_MOVES, Arc, Dwell, Line
from .settings import DEFAULT, Settings

# Modal group of each supported code (LinuxCNC's group numbers).
G_GROUPS: dict[Code, int] = {
    (0,): 1, (1,): 1, (2,): 1, (3,): 1, (80,): 1, (73,): 1,
    (81,): 1, (82,): 1, (83,): 1, (85,): 1, (86,): 1, (87,): 1, (89,): 1,
    (5,): 1, (5, 1): 1, (5, 2): 1, (5, 3): 1, (6, 2): 1,  # nurbs_blocks
    (4,): 0, (10,): 0, (28,): 0, (28, 1): 0, (30,): 0, (30, 1): 0, (52,): 0, (53,): 0,
    (92,): 0, (92, 1): 0, (92, 2): 0, (92, 3): 0,
    (17,): 2, (18,): 2, (19,): 2,
    (90,): 3, (91,): 3,
    (90, 1): 4, (91, 1): 4,
    (93,): 5, (94,): 5,
    (20,): 6, (21,): 6,
    (40,): 7,
    (43,): 8, (43, 1): 8, (43, 2): 8, (49,): 8,
    (98,): 10, (99,): 10,
    (54,): 12, (55,): 12, (56,): 12, (57,): 12, (58,): 12, (59,): 12,
    (59, 1): 12, (59, 2): 12, (59, 3): 12,
    (61,): 13, (61, 1): 13, (64,): 13,
}
M_GROUPS: dict[Code, int] = {
    (0,): 4, (1,): 4, (2,): 4, (30,): 4,
    (6,): 6, (61,): 6,
    (3,): 7, (4,): 7, (5,): 7,
    (7,): 8, (8,): 8, (9,): 8,
}
# With the extruder axis (``Settings.extruder``): M82 / M83 (E absolute / relative) and
# M84 (motors off, which moves nothing), as 3-D printer firmware reads them.
_EXTRUDER_M_GROUPS: dict[Code, int] = {**M_GROUPS, (82,): 20, (83,): 20, (84,): 21}
CYCLES = frozenset((73, 81, 82, 83, 85, 86, 87, 89))
# Group 0 codes that take the axis words of their line (rs274ngc enhance_block).
_AXIS_USERS = frozenset(((10,), (28,), (30,), (52,), (92,)))
# Coordinate system codes -> 1..9.
_SYSTEMS = {(54,): 1, (55,): 2, (56,): 3, (57,): 4, (58,): 5, (59,): 6,
            (59, 1): 7, (59, 2): 8, (59, 3): 9}
_SYSTEM_NAMES = {v: k for k, v in _SYSTEMS.items()}

# What known but unsupported codes do, for the error message.
_UNSUPPORTED_G: dict[Code, str] = {
    (7,): "lathe diameter mode", (8,): "lathe radius mode",
    (33,): "spindle-synchronized motion", (33, 1): "rigid tapping",
    (41,): "cutter radius compensation", (41, 1): "cutter radius compensation",
    (42,): "cutter radius compensation", (42, 1): "cutter radius compensation",
    (70,): "lathe finishing cycle; Mach3 posts use it for inch units",
    (71,): "lathe roughing cycle; Mach3 posts use it for mm units",
    (72,): "lathe roughing cycle",
    (74,): "left-hand tapping cycle (spindle-synchronized)", (76,): "threading cycle",
    (84,): "tapping cycle (spindle-synchronized)",
    (88,): "boring cycle with a manual retract",
    (95,): "feed per revolution", (96,): "constant surface speed", (97,): "spindle speed mode",
    (17, 1): "UV plane", (18, 1): "WU plane", (19, 1): "VW plane",
    (52, 1): "local coordinate offset",
}
_UNSUPPORTED_G.update({(38, k): "probing" for k in (2, 3, 4, 5)})
_UNSUPPORTED_M: dict[Code, str] = {
    (19,): "spindle orientation", (60,): "pallet change",
    (70,): "modal state save", (71,): "modal state", (72,): "modal state restore",
    (73,): "modal state save",
}
_UNSUPPORTED_M.update({(n,): "override control" for n in range(48, 54)})
_UNSUPPORTED_M.update({(n,): "digital or analog I/O" for n in range(62, 69)})
_UNSUPPORTED_M.update({(n,): "user-defined M code" for n in range(100, 200)})

_SUPPORTED_G_TEXT = ("G0 G1 G2 G3 G4 G5 G5.1 G5.2 G5.3 G6.2 G10 G17 G18 G19 G20 G21 G28 G28.1 G30 G30.1 G40 G43 "
                     "G43.1 G43.2 G49 G52 G53 G54-G59.3 G61 G61.1 G64 G73 G80 G81 G82 G83 "
                     "G85 G86 G87 G89 G90 G90.1 G91 G91.1 G92 G92.1 G92.2 G92.3 G93 G94 "
                     "G98 G99")
_SUPPORTED_M_TEXT = "M0 M1 M2 M3 M4 M5 M6 M7 M8 M9 M30 M61"
_EXTRUDER_M_TEXT = _SUPPORTED_M_TEXT + " M82 M83 M84"

SUPPORTED_LETTERS = frozenset("XYZABCIJKRFPQSTHL@^")
_EXTRUDER_LETTERS = SUPPORTED_LETTERS | {"E"}
_FAST_LETTERS = frozenset("XYZF")
_UNSUPPORTED_LETTERS = {
    "U": "axis", "V": "axis", "W": "axis",
    "D": "cutter radius offset", "E": "extruder or threading",
}
# Where E is refused, what would read it.
_EXTRUDER_HINT = ("; E is read as a 3-D printer's extruder axis with the extruder enabled: "
                  "'--extruder', or 'extruder = true' in the machine file's [machine]")
_LETTERS_TEXT = "X, Y, Z, A, B, C, I, J, K, R, F, P, Q, S, T, H, L, @ or ^"

# Plane -> (first axis, second axis, normal axis, first centre letter, second centre
# letter, the centre letter not allowed, plane name).
_PLANE_INFO = {
    17: (0, 1, 2, "I", "J", "K", "XY"),
    18: (2, 0, 1, "K", "I", "J", "XZ"),
    19: (1, 2, 0, "J", "K", "I", "YZ"),
}
_AXES = "XYZ"
_ROTARY = "ABC"
_AXIS_LETTERS = "XYZABC@^"
_EXTRUDER_AXIS_LETTERS = _AXIS_LETTERS + "E"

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
_ZERO = (0.0, 0.0, 0.0)
#: No machine axis is a thousand kilometres long; beyond this a coordinate is an error.
MAX_COORDINATE = 1e9  # mm
_REACH2 = MAX_COORDINATE * MAX_COORDINATE
# numpy 2's row-wise dot (``run_cam`` measures its lines with it); None before numpy 2
_vecdot = getattr(np, "vecdot", None)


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


def _add(a, b) -> tuple[float, float, float]:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _rotary_part(v) -> tuple[float, float, float]:
    """The A, B, C part of a Settings vector (x, y, z[, a, b, c]); zeros if absent."""
    return tuple(float(c) for c in v[3:6]) if len(v) >= 6 else _ZERO


class Interpreter:
    """Modal state and the segments emitted so far; feed it blocks with ``execute``."""

    def __init__(self, filename: str, fast: bool = True, settings: Settings | None = None):
        settings = settings if settings is not None else DEFAULT
        self.filename = filename
        self.settings = settings
        self.fast = fast  # False runs every block through the general path
        self._fast_on = fast  # and not while G93 is in force
        start = getattr(settings, "start", _ZERO)
        self.position = _frozen(start[:3])  # mm, machine, shared with the last segment
        self.xyz = tuple(float(v) for v in start[:3])  # the same, as Python floats
        self.abc = _rotary_part(start)  # A, B, C, degrees, machine
        # The extruder axis E (mm): where it is (all E moved since the start: G92 E
        # changes the offset, never the axis), the G92 offset (program E = e - g92_e),
        # and M83 (True) / M82 (False), None while G90 / G91 decide (see _end_extruder).
        self.extruder = settings.extruder
        self.e = 0.0
        self.g92_e = 0.0
        self.e_relative: bool | None = None
        self._letters = _EXTRUDER_LETTERS if self.extruder else SUPPORTED_LETTERS
        self._axis_letters = _EXTRUDER_AXIS_LETTERS if self.extruder else _AXIS_LETTERS
        self._m_groups = _EXTRUDER_M_GROUPS if self.extruder else M_GROUPS
        self.inch = False
        self.unit = 1.0  # mm per program unit
        self.inch_used = False
        self.plane = 17
        self.absolute = True
        self.arc_absolute = False
        self.motion: int | None = None  # 0-3, a cycle 73/81-89, or None (startup, G80)
        self.feed = 0.0  # mm/s; 0 is "no feed rate set", as in rs274
        self.angular_feed = 0.0  # deg/s: the same F for pure-rotary moves (never scaled)
        self.inverse_time = False
        self.exact_stop = False
        self.blend_tol: float | None = None
        self.segments: list = []
        self.warnings: list[Diagnostic] = []
        self.end_line: int | None = None
        self._warned: set[str] = set()
        self.line = 0  # the line being run (#<_line>)
        self.spindle = 0  # 1 clockwise (M3), -1 counterclockwise (M4), 0 stopped
        self.mist = False
        self.flood = False
        self.feed_word = 0.0  # the F number as programmed (#<_feed>)
        self.speed = 0.0  # S
        self.tool = settings.tool  # the tool in the spindle
        self.selected_tool = settings.tool  # the last T word
        table = settings.tool_table
        self.tool_table = dict(table) if table is not None else None  # G10 L1 writes it
        # Offsets (mm). The stored ones live in parameters, as in LinuxCNC.
        initial: dict[int, float] = {}
        for k in range(1, 10):
            origin = settings.work_offsets.get(k, _ZERO)
            for axis in range(len(origin)):
                initial[5221 + 20 * (k - 1) + axis] = float(origin[axis])
        for axis in range(len(settings.g28_position)):
            initial[5161 + axis] = settings.g28_position[axis]
        for axis in range(len(settings.g30_position)):
            initial[5181 + axis] = settings.g30_position[axis]
        for axis in range(len(settings.g92_offset)):
            initial[5211 + axis] = settings.g92_offset[axis]
        initial[5210] = 1.0 if any(settings.g92_offset) else 0.0
        initial[5220] = float(settings.coordinate_system)
        self.params = Parameters(self, initial)
        self.g5x_index = settings.coordinate_system
        # G10 L2 R: the rotation of the coordinate system in force about Z (see _machine)
        self.rotation = 0.0  # degrees
        self._cos, self._sin = 1.0, 0.0
        self._pivot = (0.0, 0.0)
        self.g5x = self._stored_origin(self.g5x_index)
        self.g92 = tuple(settings.g92_offset[:3])
        self.g5x_abc = self._stored_origin(self.g5x_index, 3)
        self.g92_abc = _rotary_part(settings.g92_offset)
        self.offset_abc = _ZERO
        self.tool_offset = _ZERO
        self.tool_offset_on = False
        self.offset = _ZERO
        self._update_offset()
        # Canned cycles (``cycles``).
        self.retract_old_z = False  # G98; rs274 starts in G99
        self.cycle_r = 0.0
        self.cycle_cc = 0.0
        self.cycle_p = 0.0
        self.cycle_q = 0.0
        self.cycle_ijk = (0.0, 0.0, 0.0)
        self.cycle_il: float | None = None  # the initial level of a series of cycles
        # NURBS and splines (``nurbs_blocks``): the open G06.2 / G5.2 sequence, and the
        # first control point offset of a G5 without I J (-P, -Q of the previous G5).
        self.nurbs: nurbs_blocks.Sequence | None = None
        self.spline_tangent = (0.0, 0.0)

    # -- diagnostics -------------------------------------------------------------------
    def _error(self, block, col: int, code: str, message: str) -> SemanticError:
        return SemanticError(D.make(self.filename, block.line, col, code, message,
                                    block.source))

    def _error_at(self, line: int, col: int, source: str, code: str,
                  message: str) -> SemanticError:
        return SemanticError(D.make(self.filename, line, col, code, message, source))

    def _warn(self, block, col: int, code: str, message: str) -> None:
        self.warnings.append(D.make(self.filename, block.line, col, code, message,
                                    block.source, severity="warning"))

    def _warn_once(self, key: str, block, col: int, code: str, message: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self._warn(block, col, code, message)

    # -- offsets -----------------------------------------------------------------------
    def _stored_origin(self, k: int, first: int = 0) -> tuple[float, float, float]:
        """Origin of coordinate system ``k`` (1..9): X, Y, Z (``first`` 0) or A, B, C (3)."""
        numbered = self.params.numbered
        base = 5221 + 20 * (k - 1) + first
        return (numbered.get(base, 0.0), numbered.get(base + 1, 0.0),
                numbered.get(base + 2, 0.0))

    def _update_offset(self) -> None:
        self.offset = _add(_add(self.g5x, self.g92), self.tool_offset)
        self.offset_abc = _add(self.g5x_abc, self.g92_abc)
        rotation = self.params.numbered.get(5230 + 20 * (self.g5x_index - 1), 0.0)
        pivot = (self.g5x[0] + self.tool_offset[0], self.g5x[1] + self.tool_offset[1])
        if rotation != self.rotation or (rotation and pivot != self._pivot):
            # The machine stays where it is: its frame coordinates change.
            here = tuple(float(v) for v in self.position)
            self.rotation = rotation
            self._cos, self._sin = _cos_sin(rotation)
            self._pivot = pivot
            self.xyz = self._frame(here)
            self._fast_on = self.fast and not self.inverse_time and not rotation

    # -- coordinate system rotation ----------------------------------------------------
    # The interpreter works in frame coordinates f = program * unit + offset; the machine
    # is at f turned by ``rotation`` about the pivot (the G54..G59.3 origin plus the tool
    # offset), as LinuxCNC's canon does: machine = R (program + G92) + origin + tool.
    def _machine(self, f) -> tuple[float, float, float]:
        """Machine coordinates (mm) of frame coordinates ``f``."""
        if not self.rotation:
            return (f[0], f[1], f[2])
        px, py = self._pivot
        dx, dy = f[0] - px, f[1] - py
        return (px + self._cos * dx - self._sin * dy, py + self._sin * dx + self._cos * dy,
                f[2])

    def _frame(self, m) -> tuple[float, float, float]:
        """Frame coordinates of machine coordinates ``m`` (the inverse of ``_machine``)."""
        if not self.rotation:
            return (m[0], m[1], m[2])
        px, py = self._pivot
        dx, dy = m[0] - px, m[1] - py
        return (px + self._cos * dx + self._sin * dy, py - self._sin * dx + self._cos * dy,
                m[2])

    def program_rotary(self) -> tuple[float, float, float]:
        """A, B, C in program coordinates (degrees; #5423-#5425, #<_a>)."""
        return tuple(v - o for v, o in zip(self.abc, self.offset_abc))

    def program_position(self) -> tuple[float, float, float]:
        """The current point in program coordinates and units (#5420-#5422, #<_x>)."""
        unit = self.unit
        offset = self.offset
        return tuple((v - o) / unit for v, o in zip(self.xyz, offset))

    # -- what parameters read ------------------------------------------------------
    def motion_mode_number(self) -> float:
        return 800.0 if self.motion is None else float(self.motion * 10)

    def coord_system_number(self) -> float:
        code = _SYSTEM_NAMES[self.g5x_index]
        return float(code[0] * 10 + (code[1] if len(code) > 1 else 0))

    def system_parameter(self, n: int) -> float:
        """Read-only numbered parameters (``params.READ_ONLY``), in program units."""
        if n == 5400:
            return float(self.tool)
        if 5401 <= n <= 5403:
            return self.tool_offset[n - 5401] / self.unit
        if n == 5410:
            entry = (self.tool_table or {}).get(self.tool)
            return entry.diameter / self.unit if entry is not None else 0.0
        if 5420 <= n <= 5422:
            return self.program_position()[n - 5420]
        if 5423 <= n <= 5425:
            return self.program_rotary()[n - 5423]
        return 0.0

    # -- one block ---------------------------------------------------------------------
    def execute(self, block: Block) -> None:
        """Run one block; raises ``SemanticError``. Sets ``end_line`` on M2/M30."""
        if block.dynamic is not None:
            block = self._resolve(block)
        if self.nurbs is not None and nurbs_blocks.take(self, block):
            return
        if self._fast_on and _FAST_LETTERS.issuperset(block.words) and \
                self._execute_fast(block):
            return
        self._execute(block)

    def finish(self, line: int, source: str) -> None:
        """The program text ends here (no M2/M30): an open NURBS sequence is an error."""
        if self.nurbs is not None:
            nurbs_blocks.finish(self, line, source)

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
            self.cycle_il = None
        elif "X" in words or "Y" in words or "Z" in words:
            cw = None
            motion = self.motion
            if motion != 0 and motion != 1:
                return False
        else:
            cw = None
            motion = None
        f = words.get("F")
        unit = self.unit
        if f is not None:
            if f.value < 0:
                return False
            feed = f.value * unit / 60.0
            self.feed_word = f.value
            self.angular_feed = f.value / 60.0
        else:
            feed = self.feed
        if motion == 1 and feed == 0.0:
            return False
        self.feed = feed
        if motion is None:
            return True
        self.motion = motion
        # _straight, unrolled for the common case (no G53, no polar words, G94).
        x, y, z = self.xyz
        wx, wy, wz = words.get("X"), words.get("Y"), words.get("Z")
        if self.absolute:
            ox, oy, oz = self.offset
            if wx is not None:
                x = wx.value * unit + ox
            if wy is not None:
                y = wy.value * unit + oy
            if wz is not None:
                z = wz.value * unit + oz
        else:
            if wx is not None:
                x += wx.value * unit
            if wy is not None:
                y += wy.value * unit
            if wz is not None:
                z += wz.value * unit
        if not x * x + y * y + z * z <= _REACH2:  # also false for NaN
            self._check_reach(block, (x, y, z), _first_col(block))
        end = _from_buffer(_pack3(x, y, z), dtype=float)
        if motion == 0:
            seg = Line(self.position, end, None, block.line, True, self.exact_stop,
                       self.blend_tol)
        else:
            seg = Line(self.position, end, feed, block.line, False, self.exact_stop,
                       self.blend_tol)
        self.segments.append(seg)
        self.position = end
        self.xyz = (x, y, z)
        return True

    def cam_ready(self) -> bool:
        """True if ``run_cam`` may run the next lines: the state ``_execute_fast`` reads in
        absolute mode (G90), with no NURBS sequence open."""
        return self._fast_on and self.absolute and self.nurbs is None

    def run_cam(self, scan, k0: int, k1: int, line0: int) -> int:
        """Run the lines ``k0`` .. ``k1 - 1`` of ``scan`` (a ``bulk.CamScan``, all of them
        ok), the first of which is source line ``line0``; only when ``cam_ready()``.

        Does what ``_execute_fast`` does with each of their blocks in turn, with numpy over
        all of them: the modal G0/G1, F and coordinates carried forward. Returns how many
        lines it ran: at the first one ``_execute_fast`` would refuse or report (an F
        below zero, axis words with no G0/G1 in force, G1 with no feed, a point out of
        reach) it stops, having run none of it, and that line takes the per-line path.
        """
        n = k1 - k0
        g = scan.g[k0:k1]
        has = scan.has[k0:k1]
        value = scan.value[k0:k1]
        at = np.arange(n)
        has_g = g >= 0
        axes = has[:, 0] | has[:, 1] | has[:, 2]
        moves = has_g | axes
        unit = self.unit
        motion = _carried(g.astype(np.intp), has_g, at,
                          -1 if self.motion is None else self.motion)
        has_f = has[:, 3]
        f = value[:, 3]
        feed = _carried(f * unit / 60.0, has_f, at, self.feed)
        stop = has_f & (f < 0.0)
        stop |= axes & ~has_g & (motion != 0) & (motion != 1)
        stop |= moves & (motion == 1) & (feed == 0.0)
        point = np.empty((n, 3))
        for a in range(3):
            point[:, a] = _carried(value[:, a] * unit + self.offset[a], has[:, a], at,
                                   self.xyz[a])
        x, y, z = point.T
        stop |= moves & ~(x * x + y * y + z * z <= _REACH2)  # as _execute_fast computes it
        ran = int(stop.argmax()) if stop.any() else n
        if ran == 0:
            return 0
        last = ran - 1
        self.feed = float(feed[last])
        fs = np.flatnonzero(has_f[:ran])
        if len(fs):
            self.feed_word = float(f[fs[-1]])
            self.angular_feed = self.feed_word / 60.0
        if has_g[:ran].any():
            self.cycle_il = None
        moved = np.flatnonzero(moves[:ran])
        if not len(moved):
            return ran
        self.motion = int(motion[moved[-1]])
        ends = point[moved]
        ends.flags.writeable = False
        rows = list(ends)
        starts = [self.position]
        starts += rows[:-1]
        rapid = motion[moved] == 0
        feeds = feed[moved].tolist()
        for r in np.flatnonzero(rapid).tolist():
            feeds[r] = None
        lines = list(map(Line, starts, rows, feeds, (moved + line0).tolist(),
                         rapid.tolist(), repeat(self.exact_stop), repeat(self.blend_tol)))
        if _vecdot is not None:
            # the lengths at once, the very floats of ``Line.length`` (its ``d.dot(d)``
            # is numpy's dot, which ``vecdot`` runs row by row)
            d = np.empty_like(ends)
            np.subtract(ends[:1], self.position, out=d[:1])
            np.subtract(ends[1:], ends[:-1], out=d[1:])
            for seg, length in zip(lines, np.sqrt(_vecdot(d, d)).tolist()):
                seg._length = length
        self.segments.extend(lines)
        self.position = rows[-1]
        self.xyz = tuple(ends[-1].tolist())
        return ran

    def _execute(self, block: Block) -> None:
        words = block.words
        groups: dict[tuple[str, int], CodeWord] = {}
        bad: tuple[int, str, str] | None = None
        for cw in block.codes:
            group = (G_GROUPS if cw.letter == "G" else self._m_groups).get(cw.code)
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
        if not self._letters.issuperset(words):
            for letter, word in words.items():
                if letter not in self._letters and (bad is None or word.col < bad[0]):
                    kind = _UNSUPPORTED_LETTERS.get(letter, "")
                    hint = _EXTRUDER_HINT if letter == "E" else ""
                    kind = f" ({kind} words are not supported{hint})" if kind else ""
                    bad = (word.col, "E202", f"unsupported word '{letter}{word.text}'{kind}: "
                           f"expected {_LETTERS_TEXT}")
        if bad is not None:
            raise self._error(block, *bad)

        motion_cw = groups.get(("G", 1))
        mode0 = groups.get(("G", 0))
        path_cw = groups.get(("G", 13))
        polar = "@" in words or "^" in words
        axis = "X" in words or "Y" in words or "Z" in words or polar or \
            "A" in words or "B" in words or "C" in words or "E" in words
        ijk = "I" in words or "J" in words or "K" in words
        tlo_cw = groups.get(("G", 8))
        covets = (mode0 is not None and mode0.code in _AXIS_USERS) or (
            tlo_cw is not None and tlo_cw.code == (43, 1))
        if covets and mode0 is not None and mode0.code in _AXIS_USERS and tlo_cw is not None \
                and tlo_cw.code == (43, 1):
            raise self._error(block, max(mode0.col, tlo_cw.col), "E319", "cannot use two g "
                              f"codes that both use axis values: '{mode0.text}' and "
                              f"'{tlo_cw.text}'")
        user = mode0 if mode0 is not None and mode0.code in _AXIS_USERS else tlo_cw
        g53 = mode0 is not None and mode0.code == (53,)

        # Which motion this block makes (rs274ngc enhance_block).
        if motion_cw is not None:
            motion = motion_cw.code[0]
            if motion == 80:
                if axis and not covets:
                    w = _first(words, self._axis_letters)
                    raise self._error(block, w.col, "E303", f"axis word '{w.letter}{w.text}' "
                                      "cannot be used with G80: expected G0, G1, G2 or G3")
                motion = None
            elif covets:
                raise self._error(block, max(motion_cw.col, user.col), "E319", "cannot use "
                                  f"two g codes that both use axis values: '{user.text}' and "
                                  f"'{motion_cw.text}'")
        elif covets:
            motion = None
        elif axis:
            if self.motion is None:
                w = _first(words, self._axis_letters)
                raise self._error(block, w.col, "E302", f"axis word '{w.letter}{w.text}' with "
                                  "no motion mode active: expected G0, G1, G2 or G3 first "
                                  "(cannot use axis values without a g code that uses them)")
            motion = self.motion
        elif ijk and self.motion in (2, 3):
            motion = self.motion  # a block like "I1" continues a modal arc
        else:
            motion = None
        spline = motion_cw if motion_cw is not None and motion_cw.code in nurbs_blocks.CODES \
            else None
        if spline is not None:
            motion = None
            own = nurbs_blocks.own_words(spline.code)
            checked = Block(block.line, block.source, block.codes,
                            {k: w for k, w in words.items() if k not in own},
                            block.block_delete, block.number)
        arc = motion == 2 or motion == 3
        cycle = motion in CYCLES
        self._check_words(checked if spline is not None else block, groups, motion, mode0,
                          path_cw)

        # G93/G94, F, S, T, M6, spindle, coolant.
        feed_cw = groups.get(("G", 5))
        if feed_cw is not None:
            inverse = feed_cw.code == (93,)
            if inverse != self.inverse_time:
                self.inverse_time = inverse
                self.feed = self.angular_feed = 0.0  # rs274ngc convert_feed_mode
                self._fast_on = self.fast and not inverse and not self.rotation
        f = words.get("F")
        if f is not None:
            if f.value < 0:
                raise self._error(block, f.col, "E306", f"negative feed rate 'F{f.text}': "
                                  "expected F >= 0 (units per minute)")
            self.feed_word = f.value
            if not self.inverse_time:
                self.feed = f.value * self.unit / 60.0
                self.angular_feed = f.value / 60.0
            units_cw = groups.get(("G", 6))
            if units_cw is not None and (units_cw.code == (20,)) != self.inch \
                    and not self.inverse_time:
                old = "inch" if self.inch else "mm"
                self._warn(block, f.col, "W101", f"'F{f.text}' is read in {old} per minute: "
                           f"it comes before '{units_cw.text}' in LinuxCNC's order of "
                           "execution; put F on a later line")
        s = words.get("S")
        if s is not None:
            self.speed = s.value
        t = words.get("T")
        if t is not None:
            self.selected_tool = self._whole(block, t, "tool number T")
            if self.selected_tool < 0:
                raise self._error(block, t.col, "E313", f"negative tool number 'T{t.text}'")
        change = groups.get(("M", 6))
        if change is not None:
            if change.code == (6,):
                self.tool = self.selected_tool
            else:  # M61 Q
                q = words.get("Q")
                if q is None:
                    raise self._error(block, change.col, "E304", "M61 needs a Q word with the "
                                      "tool number to set")
                self.tool = self.selected_tool = self._whole(block, q, "tool number Q")
        spin = groups.get(("M", 7))
        if spin is not None:
            self.spindle = {3: 1, 4: -1, 5: 0}[spin.code[0]]
        coolant = groups.get(("M", 8))
        if coolant is not None:
            number = coolant.code[0]
            self.mist = number == 7 or (self.mist and number == 8)
            self.flood = number == 8 or (self.flood and number == 7)

        if mode0 is not None and mode0.code == (4,):
            self.segments.append(Dwell(self.position, float(words["P"].value), block.line))

        self._modes(block, groups, path_cw)

        if covets and user is mode0:
            self._axis_offsets(block, mode0)
        elif mode0 is not None and mode0.code in ((28, 1), (30, 1)):
            base = 5161 if mode0.code == (28, 1) else 5181
            here = self._machine(self.xyz)
            for axis in range(3):
                self.params.numbered[base + axis] = here[axis]
                self.params.numbered[base + 3 + axis] = self.abc[axis]
        elif mode0 is not None and mode0.code in ((92, 1), (92, 2), (92, 3)):
            self._g92_family(mode0.code)

        if spline is not None:
            self._spline_frame(block, spline)
            self.cycle_il = None
            nurbs_blocks.start(self, block, spline)
        elif motion_cw is not None and motion is None:
            self.motion = None
            self.cycle_il = None
        elif motion is not None:
            if cycle:
                rotary = [words[a] for a in _ROTARY + "E" if a in words]
                if rotary:
                    w = min(rotary, key=lambda w: w.col)
                    what = "the extruder axis E does" if w.letter == "E" else \
                        "the rotary axes A, B, C do"
                    raise self._error(block, w.col, "E314", f"cannot put '{w.letter}{w.text}' "
                                      f"in canned cycle 'G{motion}': {what} not move in a "
                                      "canned cycle")
                from . import cycles  # noqa: PLC0415 - the interpreter's own part
                cycles.run(self, block, motion, motion_cw)
                self.motion = motion
            else:
                if g53:
                    if motion not in (0, 1):
                        raise self._error(block, mode0.col, "E317", f"must use g0 or g1 with "
                                          f"g53, not 'G{motion}'")
                    if not self.absolute:
                        raise self._error(block, mode0.col, "E317", "cannot use g53 "
                                          "incremental: G53 coordinates are absolute machine "
                                          "coordinates")
                self.motion = motion
                self.cycle_il = None
                if arc:
                    self._arc(block, motion, motion_cw)
                else:
                    self._straight(block, motion, motion_cw, g53)
        elif g53:
            raise self._error(block, mode0.col, "E317", "must use g0 or g1 with g53: the line "
                              "has no move (expected G53 G0 or G53 G1 with axis words)")

        stop = groups.get(("M", 4))
        if stop is not None:
            if stop.code[0] in (0, 1):
                self.segments.append(Dwell(self.position, 0.0, block.line))
            else:
                self.end_line = block.line

    def _spline_frame(self, block: Block, spline: CodeWord) -> None:
        """Splines and NURBS move X, Y, Z only, in a coordinate system that is not rotated."""
        turn = [block.words[a] for a in _ROTARY + "E" if a in block.words]
        if turn:
            w = min(turn, key=lambda w: w.col)
            what = "extruder" if w.letter == "E" else "rotary"
            raise self._error(block, w.col, "E203", f"{what} axis word '{w.letter}{w.text}' "
                              f"with '{spline.text}' is not supported: a spline or NURBS "
                              "curve moves X, Y, Z only")
        if self.rotation:
            raise self._error(block, spline.col, "E203", f"'{spline.text}' in a coordinate "
                              f"system rotated by {self.rotation:g} degrees (G10 L2 R) is "
                              "not supported")

    def _whole(self, block: Block, word: Word, what: str) -> int:
        try:
            return integer(word.value, word.col, f"{what} '{word.letter}{word.text}'")
        except EvalError as error:
            raise self._error(block, error.col, error.code, error.message) from None

    def _check_words(self, block: Block, groups: dict, motion: int | None,
                     mode0: CodeWord | None, path_cw: CodeWord | None) -> None:
        """Words that need a code to use them (rs274ngc check_g_codes, check_other_codes)."""
        words = block.words
        arc = motion == 2 or motion == 3
        cycle = motion in CYCLES
        code0 = mode0.code if mode0 is not None else None
        dwell = code0 == (4,)
        g10 = code0 == (10,)
        ijk = "I" in words or "J" in words or "K" in words
        if dwell:
            p = words.get("P")
            if p is None or p.value < 0:
                what = "missing" if p is None else f"'P{p.text}' is negative"
                raise self._error(block, mode0.col, "E307", f"dwell time {what} with "
                                  "G4: expected P with the dwell time in seconds")
            if arc:
                raise self._error(block, mode0.col, "E308", "G4 not allowed with G2 or G3 "
                                  "because they both use P")
        if ijk and not arc and not (motion == 87):
            w = _first(words, "IJK")
            raise self._error(block, w.col, "E304", f"{w.letter} word with no G2 or G3 to use "
                              f"it: '{w.letter}{w.text}' is an arc centre offset")
        g64 = path_cw is not None and path_cw.code == (64,)
        p = words.get("P")
        if p is not None:
            if g64 and p.value < 0:
                raise self._error(block, p.col, "E310", f"negative blend tolerance "
                                  f"'P{p.text}' with G64: expected P >= 0")
            if not (dwell or g64 or arc or g10 or motion in (82, 86, 89)):
                raise self._error(block, p.col, "E304", f"P word with no G2, G3, G4, G10, G64 "
                                  f"or dwelling cycle to use it: 'P{p.text}'")
            if arc:
                turns = round(p.value)
                if abs(turns - p.value) > 0.001:
                    raise self._error(block, p.col, "E309", f"P value 'P{p.text}' not an "
                                      "integer with G2 or G3: expected a number of turns")
                if turns < 1:
                    raise self._error(block, p.col, "E309", f"P value 'P{p.text}' should be "
                                      "1 or greater with G2 or G3")
        q = words.get("Q")
        m61 = groups.get(("M", 6))
        if q is not None and not (g64 or motion in (73, 83) or
                                  (m61 is not None and m61.code == (61,))):
            raise self._error(block, q.col, "E304", f"Q word with no G64, G73, G83 or M61 to "
                              f"use it: 'Q{q.text}'")
        r = words.get("R")
        if r is not None and not (arc or cycle or g10):
            raise self._error(block, r.col, "E304", f"R word with no g code that uses it: "
                              f"'R{r.text}' needs G2, G3, a canned cycle or G10")
        length = words.get("L")
        if length is not None and not (cycle or g10):
            raise self._error(block, length.col, "E304", f"L word with no g code that uses it:"
                              f" 'L{length.text}' needs G10 or a canned cycle")
        h = words.get("H")
        tlo = groups.get(("G", 8))
        if h is not None and not (tlo is not None and tlo.code in ((43,), (43, 2))):
            raise self._error(block, h.col, "E304", f"H word with no G43 to use it: "
                              f"'H{h.text}'")

    def _modes(self, block: Block, groups: dict, path_cw: CodeWord | None) -> None:
        """Plane, units, G43/G49, coordinate system, path control, distance modes."""
        cw = groups.get(("G", 2))
        if cw is not None:
            self.plane = cw.code[0]
        cw = groups.get(("G", 6))
        if cw is not None:
            self.inch = cw.code == (20,)
            self.unit = MM_PER_INCH if self.inch else 1.0
            self.inch_used = self.inch_used or self.inch
        cw = groups.get(("G", 8))
        if cw is not None:
            self._tool_length(block, cw)
        cw = groups.get(("G", 12))
        if cw is not None:
            self.g5x_index = _SYSTEMS[cw.code]
            self.params.numbered[5220] = float(self.g5x_index)
            self.g5x = self._stored_origin(self.g5x_index)
            self.g5x_abc = self._stored_origin(self.g5x_index, 3)
            self._update_offset()
        if path_cw is not None:
            if path_cw.code == (64,):
                p = block.words.get("P")
                self.exact_stop = False
                # P0 is LinuxCNC's "no tolerance" (blend as fast as possible), as bare G64.
                self.blend_tol = p.value * self.unit if p is not None and p.value > 0 else None
                q = block.words.get("Q")
                if q is not None:
                    self._warn_once("W104", block, q.col, "W104", f"'Q{q.text}' (naive CAM "
                                    "tolerance) with G64 is accepted and ignored")
            else:
                self.exact_stop = True
                self.blend_tol = None
        cw = groups.get(("G", 3))
        if cw is not None:
            self.absolute = cw.code == (90,)
            self.e_relative = None  # Marlin: G90 / G91 set E's mode too, M82 / M83 aside
        cw = groups.get(("M", 20))
        if cw is not None:
            self.e_relative = cw.code == (83,)
        cw = groups.get(("G", 4))
        if cw is not None:
            self.arc_absolute = cw.code == (90, 1)
        cw = groups.get(("G", 10))
        if cw is not None:
            self.retract_old_z = cw.code == (98,)

    def _tool_length(self, block: Block, cw: CodeWord) -> None:
        """G43 [H], G43.1 axes, G43.2 H, G49 (rs274ngc convert_tool_length_offset)."""
        words = block.words
        if cw.code == (49,):
            self.tool_offset = _ZERO
            self.tool_offset_on = False
        elif cw.code == (43, 1):
            if not any(a in words for a in "XYZ"):
                raise self._error(block, cw.col, "E322", "G43.1 with no axis words: expected "
                                  "the tool offset, as in G43.1 Z1.5")
            unit = self.unit
            self.tool_offset = tuple(words[a].value * unit if a in words else old
                                     for a, old in zip("XYZ", self.tool_offset))
            self.tool_offset_on = True
        else:
            h = words.get("H")
            if h is None and cw.code == (43, 2):
                raise self._error(block, cw.col, "E322", "G43.2 needs an H word: the tool "
                                  "whose offset to add")
            number = self._whole(block, h, "tool number H") if h is not None else self.tool
            if number < 0:
                raise self._error(block, h.col, "E322", f"negative tool number 'H{h.text}'")
            offset = self._table_offset(block, h.col if h is not None else cw.col, number, cw)
            self.tool_offset = _add(self.tool_offset, offset) if cw.code == (43, 2) else offset
            self.tool_offset_on = True
        self._update_offset()

    def _table_offset(self, block: Block, col: int, number: int, cw: CodeWord):
        if number == 0:
            return _ZERO
        table = self.tool_table
        if table is None:
            self._warn_once("W105", block, col, "W105", f"'{cw.text}' uses the length offset "
                            f"of tool {number}, but no tool table was given: the offset is "
                            "0 (give one in Settings.tool_table)")
            return _ZERO
        entry = table.get(number)
        if entry is None:
            self._warn(block, col, "W105", f"'{cw.text}' uses the length offset of tool "
                       f"{number}, which is not in the tool table: the offset is 0")
            return _ZERO
        return tuple(float(v) for v in entry.offset)

    def _axis_offsets(self, block: Block, cw: CodeWord) -> None:
        """G10, G28, G30, G52, G92 (the group 0 codes that take the line's axis words)."""
        words = block.words
        code = cw.code
        given = [a for a in range(3) if _AXES[a] in words]
        turned = [a for a in range(3) if _ROTARY[a] in words]
        unit = self.unit
        extrude = words.get("E")
        if extrude is not None and code != (92,):
            raise self._error(block, extrude.col, "E203", f"extruder axis word "
                              f"'E{extrude.text}' with '{cw.text}' is not supported: the "
                              "extruder axis takes G92 E (set its position) and moves only")
        if code == (10,):
            self._g10(block, cw)
        elif code == (28,) or code == (30,):
            base = 5161 if code == (28,) else 5181
            numbered = self.params.numbered
            if given or turned or "@" in words or "^" in words:
                middle = self._end_point(block, words)
                middle_abc = self._end_rotary(words)
                self._rapid(block, middle, middle_abc)
                # rs274: each given axis goes where the stored position is in program
                # coordinates (the same as in machine coordinates unless rotated)
                stored = self._frame([numbered.get(base + a, 0.0) for a in range(3)])
                target = list(middle)
                for a in given:
                    target[a] = stored[a]
                target_abc = list(middle_abc)
                for a in turned:
                    target_abc[a] = numbered.get(base + 3 + a, 0.0)
            else:
                self._rapid(block, self.xyz)
                target = [numbered.get(base + a, 0.0) for a in range(3)]
                target_abc = [numbered.get(base + 3 + a, 0.0) for a in range(3)]
                self._rapid(block, self._frame(target), tuple(target_abc), at=target)
                return
            self._rapid(block, tuple(target), tuple(target_abc))
        elif not given and not turned and extrude is None:
            also = ", E" if self.extruder else ""
            raise self._error(block, cw.col, "E318", f"all axes missing with '{cw.text}': "
                              f"expected at least one of X, Y, Z, A, B, C{also}")
        elif code == (52,):
            g92 = list(self.g92)
            for a in given:
                g92[a] = words[_AXES[a]].value * unit
            g92_abc = list(self.g92_abc)
            for a in turned:
                g92_abc[a] = words[_ROTARY[a]].value
            self.g92, self.g92_abc = tuple(g92), tuple(g92_abc)
            self._update_offset()
        else:  # G92: make the current point have the given coordinates
            if extrude is not None:  # E is where it is: its program value is E's word
                self.g92_e = self.e - extrude.value * unit
            if not given and not turned:
                return
            g92 = list(self.g92)
            for a in given:
                g92[a] = (self.xyz[a] - self.g5x[a] - self.tool_offset[a]
                          - words[_AXES[a]].value * unit)
            g92_abc = list(self.g92_abc)
            for a in turned:
                g92_abc[a] = self.abc[a] - self.g5x_abc[a] - words[_ROTARY[a]].value
            self._set_g92(tuple(g92), tuple(g92_abc), store=True)

    def _set_g92(self, g92, g92_abc, store: bool) -> None:
        self.g92, self.g92_abc = g92, g92_abc
        if store:
            numbered = self.params.numbered
            for a in range(3):
                numbered[5211 + a] = g92[a]
                numbered[5214 + a] = g92_abc[a]
            numbered[5210] = 1.0
        self._update_offset()

    def _g92_family(self, code: Code) -> None:
        numbered = self.params.numbered
        if code == (92, 1):
            self._set_g92(_ZERO, _ZERO, store=True)
            numbered[5210] = 0.0
        elif code == (92, 2):
            self._set_g92(_ZERO, _ZERO, store=False)
            numbered[5210] = 0.0
        else:  # G92.3: restore the stored offset
            self._set_g92(tuple(numbered.get(5211 + a, 0.0) for a in range(3)),
                          tuple(numbered.get(5214 + a, 0.0) for a in range(3)), store=False)
            numbered[5210] = 1.0

    def _g10(self, block: Block, cw: CodeWord) -> None:
        words = block.words
        length = words.get("L")
        p = words.get("P")
        if length is None:
            raise self._error(block, cw.col, "E316", "G10 needs an L word: L1 (tool table), "
                              "L2 or L20 (coordinate system)")
        kind = self._whole(block, length, "G10 L")
        if p is None:
            raise self._error(block, cw.col, "E316", f"G10 L{kind} needs a P word: the "
                              f"{'tool' if kind in (1, 10, 11) else 'coordinate system'}")
        number = self._whole(block, p, "G10 P")
        unit = self.unit
        given = [a for a in range(3) if _AXES[a] in words]
        if kind in (2, 20):
            if not 0 <= number <= 9:
                raise self._error(block, p.col, "E316", f"coordinate system 'P{p.text}' out "
                                  "of range: expected 0 (the current one) or 1 (G54) to 9 "
                                  "(G59.3)")
            r = words.get("R")
            k = number or self.g5x_index
            origin = list(self._stored_origin(k))
            numbered = self.params.numbered
            if r is not None:
                numbered[5230 + 20 * (k - 1)] = r.value  # degrees about Z
            if kind == 2:
                for a in given:
                    origin[a] = words[_AXES[a]].value * unit
            elif given:
                origin = self._origin_for(k, origin, {a: words[_AXES[a]].value * unit
                                                      for a in given})
            origin_abc = list(self._stored_origin(k, 3))
            for a in range(3):
                if _ROTARY[a] in words:
                    value = words[_ROTARY[a]].value
                    origin_abc[a] = value if kind == 2 else \
                        self.abc[a] - self.g92_abc[a] - value
            for a in range(3):
                numbered[5221 + 20 * (k - 1) + a] = origin[a]
                numbered[5224 + 20 * (k - 1) + a] = origin_abc[a]
            if k == self.g5x_index:
                self.g5x = tuple(origin)
                self.g5x_abc = tuple(origin_abc)
                self._update_offset()
        elif kind == 1:
            if self.tool_table is None:
                self.tool_table = {}
            from .settings import ToolEntry  # noqa: PLC0415
            old = self.tool_table.get(number, ToolEntry(number))
            offset = list(old.offset)
            for a in given:
                offset[a] = words[_AXES[a]].value * unit
            r = words.get("R")
            diameter = 2.0 * r.value * unit if r is not None else old.diameter
            self.tool_table[number] = ToolEntry(number, tuple(offset), diameter, old.pocket,
                                                old.comment)
        else:
            raise self._error(block, length.col, "E203", f"'G10 L{kind}' is not supported: "
                              "expected L1, L2 or L20")

    def _origin_for(self, k: int, origin: list, values: dict[int, float]) -> list:
        """G10 L20: the origin of system ``k`` that puts the machine at ``values`` (mm, by
        axis) in it: machine = R_k (program + G92) + origin + tool (see ``_machine``)."""
        here = [float(v) for v in self.position]
        cos_k, sin_k = _cos_sin(self.params.numbered.get(5230 + 20 * (k - 1), 0.0))
        rel = [here[a] - origin[a] - self.tool_offset[a] for a in range(3)]
        program = [cos_k * rel[0] + sin_k * rel[1] - self.g92[0],
                   -sin_k * rel[0] + cos_k * rel[1] - self.g92[1], rel[2] - self.g92[2]]
        for a, value in values.items():
            program[a] = value
        fx, fy = program[0] + self.g92[0], program[1] + self.g92[1]
        turned = (cos_k * fx - sin_k * fy, sin_k * fx + cos_k * fy, program[2] + self.g92[2])
        return [here[a] - self.tool_offset[a] - turned[a] for a in range(3)]

    def _unsupported_code(self, cw: CodeWord) -> str:
        table = _UNSUPPORTED_G if cw.letter == "G" else _UNSUPPORTED_M
        what = table.get(cw.code)
        if cw.letter == "M" and cw.code[0] > 199:
            # as rs274 says; a LinuxCNC configuration may remap such codes (M428/M429
            # switch the tool-centre-point kinematics of its 5-axis demos)
            what = "M code greater than 199: a remap of a LinuxCNC configuration"
        what = f" ({what})" if what else ""
        if cw.letter == "G" and cw.code[0] in (41, 42):
            return (f"cutter radius compensation ({cw.text}) is not supported: program the "
                    "tool centre path (G40)")
        supported = _SUPPORTED_G_TEXT if cw.letter == "G" else \
            _EXTRUDER_M_TEXT if self.extruder else _SUPPORTED_M_TEXT
        return f"unsupported code '{cw.text}'{what}: expected one of {supported}"

    # -- motion ------------------------------------------------------------------------
    def _end_point(self, block: Block, words: dict[str, Word],
                   machine: bool = False) -> tuple[float, float, float]:
        """Where the axis words of a block go, in machine coordinates (mm)."""
        unit = self.unit
        x, y, z = self.xyz
        if "@" in words or "^" in words:
            x, y = self._polar(block, words)
        wx, wy, wz = words.get("X"), words.get("Y"), words.get("Z")
        if machine:
            if wx is not None:
                x = wx.value * unit
            if wy is not None:
                y = wy.value * unit
            if wz is not None:
                z = wz.value * unit
        elif self.absolute:
            ox, oy, oz = self.offset
            if wx is not None:
                x = wx.value * unit + ox
            if wy is not None:
                y = wy.value * unit + oy
            if wz is not None:
                z = wz.value * unit + oz
        else:
            if wx is not None:
                x += wx.value * unit
            if wy is not None:
                y += wy.value * unit
            if wz is not None:
                z += wz.value * unit
        return x, y, z

    def _end_rotary(self, words: dict[str, Word],
                    machine: bool = False) -> tuple[float, float, float]:
        """Where the A, B, C words of a block go, machine degrees (never scaled by G20)."""
        if "A" not in words and "B" not in words and "C" not in words:
            return self.abc
        out = list(self.abc)
        for a, letter in enumerate(_ROTARY):
            w = words.get(letter)
            if w is None:
                continue
            if machine:
                out[a] = w.value
            elif self.absolute:
                out[a] = w.value + self.offset_abc[a]
            else:
                out[a] += w.value
        return (out[0], out[1], out[2])

    def _rotary(self, abc) -> np.ndarray | None:
        """The ``rotary`` of a segment from ``self.abc`` to ``abc`` (None if they stay)."""
        if abc == self.abc:
            return None
        return _frozen_rotary(self.abc, abc)

    def _end_extruder(self, block: Block) -> float:
        """Where the block's E word takes the extruder axis (mm, machine; ``self.e`` if
        none). In G20 it is scaled to mm like X, Y, Z; it is relative after M83, absolute
        after M82, and otherwise follows G90 / G91 (Marlin's rules)."""
        w = block.words.get("E")
        if w is None:
            return self.e
        value = w.value * self.unit
        relative = self.e_relative if self.e_relative is not None else not self.absolute
        e = self.e + value if relative else value + self.g92_e
        if not abs(e) <= MAX_COORDINATE:  # also false for NaN
            raise self._error(block, w.col, "E323", f"coordinate out of range: E{e:.6g} mm, "
                              f"expected at most {MAX_COORDINATE:g} mm")
        return e

    def _extrude(self, block: Block, e: float, still: bool, rotary) -> np.ndarray | None:
        """The ``extrude`` of a segment from ``self.e`` to ``e`` (None if E stays); E
        with A, B, C and X, Y, Z still (``still``) is refused: no one speed for both."""
        if e == self.e:
            return None
        if still and rotary is not None:
            w = block.words["E"]
            raise self._error(block, w.col, "E203", f"extruder axis word 'E{w.text}' in a "
                              "move of the rotary axes alone is not supported: move X, Y "
                              "or Z with them, or E on a line of its own")
        out = np.array((self.e, e), dtype=float)
        out.flags.writeable = False
        return out

    def _polar(self, block: Block, words: dict[str, Word]) -> tuple[float, float]:
        """The machine X, Y of polar words ``@`` (radius) and ``^`` (angle, degrees).

        About the program origin, in program units (rs274ngc find_ends): in G90 a missing
        word keeps the current radius or angle; in G91 the words add to them.
        """
        first = words.get("@") or words.get("^")
        if self.plane != 17:
            raise self._error(block, first.col, "E321", "polar coordinates '@' and '^' can "
                              "only be used in the XY plane (G17)")
        if "X" in words or "Y" in words:
            w = words.get("X") or words.get("Y")
            raise self._error(block, w.col, "E321", f"'{w.letter}{w.text}' with polar "
                              "coordinates: use either X and Y or @ and ^")
        px, py, _ = self.program_position()
        radius, angle = math.hypot(px, py), math.atan2(py, px)
        r, a = words.get("@"), words.get("^")
        if self.absolute:
            if r is not None:
                radius = r.value
            if a is not None:
                angle = math.radians(a.value)
        else:
            if px == 0.0 and py == 0.0:
                raise self._error(block, first.col, "E321", "incremental motion with polar "
                                  "coordinates is indeterminate when at the origin")
            if r is not None:
                radius += r.value
            if a is not None:
                angle += math.radians(a.value)
        unit = self.unit
        return (radius * math.cos(angle) * unit + self.offset[0],
                radius * math.sin(angle) * unit + self.offset[1])

    def _check_reach(self, block: Block, xyz, col: int, abc=_ZERO) -> None:
        """Raise if a point is out of any machine's reach (or not a number)."""
        x, y, z = xyz
        a, b, c = abc
        if not a * a + b * b + c * c <= _REACH2:
            raise self._out_of_reach(block, abc, _ROTARY, col,
                                     f"(A{a:.6g}, B{b:.6g}, C{c:.6g}) degrees, expected at most "
                                     f"{MAX_COORDINATE:g} degrees")
        if not x * x + y * y + z * z <= _REACH2:
            raise self._out_of_reach(block, xyz, _AXES, col,
                                     f"({x:.6g}, {y:.6g}, {z:.6g}) mm, expected at most "
                                     f"{MAX_COORDINATE:g} mm from the machine origin")

    def _out_of_reach(self, block: Block, values, names, col: int, text: str):
        """E323 at the word of the largest (or NaN) of ``values``, axes ``names``."""
        far = max(range(3), key=lambda i: abs(values[i]) if values[i] == values[i] else math.inf)
        word = block.words.get(names[far])
        return self._error(block, word.col if word is not None else col, "E323",
                           "coordinate out of range: " + text)

    def _rapid(self, block: Block, xyz, abc=None, at=None) -> None:
        """A rapid to frame point ``xyz`` (machine point ``at`` if given: exact)."""
        abc = self.abc if abc is None else abc
        self._check_reach(block, xyz, _first_col(block), abc)
        end = _frozen(self._machine(xyz) if at is None else at)
        self.segments.append(Line(self.position, end, None, block.line, True,
                                  self.exact_stop, self.blend_tol, self._rotary(abc)))
        self.position = end
        self.xyz = tuple(xyz)
        self.abc = abc

    def _inverse_feed(self, block: Block, length: float, name: str, col: int) -> float:
        f = block.words.get("F")
        if f is None:
            what = "g1" if name == "G1" else "arc"
            raise self._error(block, col, "E315", f"f word missing with inverse time {what} "
                              f"move: in G93 every {name} needs its own F (1/minutes)")
        return length * f.value / 60.0

    def _straight(self, block: Block, motion: int, motion_cw: CodeWord | None,
                  g53: bool) -> None:
        if motion == 1 and self.feed == 0.0 and not self.inverse_time:
            col = motion_cw.col if motion_cw is not None else _first_col(block)
            raise self._error(block, col, "E305", "cannot do g1 with zero feed rate: "
                              "expected an F word on this line or before it")
        xyz = self._end_point(block, block.words, g53)
        abc = self._end_rotary(block.words, g53)
        at = None  # the machine point, when it is not _machine(xyz)
        if g53 and self.rotation:
            at = [float(v) for v in self.position]  # G53: machine coordinates, not rotated
            for a, letter in enumerate(_AXES):
                if letter in block.words:
                    at[a] = xyz[a]
            xyz = self._frame(at)
        x, y, z = xyz
        a, b, c = abc
        if not x * x + y * y + z * z <= _REACH2 or not a * a + b * b + c * c <= _REACH2:
            self._check_reach(block, xyz, _first_col(block), abc)
        end = _frozen(self._machine(xyz) if at is None else at)
        rotary = self._rotary(abc)
        e = self._end_extruder(block) if self.extruder else self.e
        still = math.dist(self.xyz, xyz) < XYZ_MOVES
        extrude = self._extrude(block, e, still, rotary)
        if motion == 0:
            seg = Line(self.position, end, None, block.line, True, self.exact_stop,
                       self.blend_tol, rotary, extrude)
        else:
            feed = self.feed
            # LinuxCNC: F is a speed along X, Y, Z when they move, else an angular speed;
            # a move of E alone takes F as E's speed (in G20 inch/min), as Marlin does.
            pure_rotary = rotary is not None and still
            if pure_rotary:
                feed = self.angular_feed
            if self.inverse_time:
                length = math.dist(self.abc, abc) if pure_rotary else \
                    abs(e - self.e) if extrude is not None and still else \
                    math.dist(self.xyz, xyz)
                col = motion_cw.col if motion_cw is not None else _first_col(block)
                feed = self._inverse_feed(block, length, "G1", col)
            seg = Line(self.position, end, feed, block.line, False, self.exact_stop,
                       self.blend_tol, rotary, extrude)
        self.segments.append(seg)
        self.position = end
        self.xyz = xyz
        self.abc = abc
        self.e = e

    def _emit_curve(self, seg) -> None:
        """Append a ``Nurbs`` segment (``nurbs_blocks``) and move to its end."""
        self.segments.append(seg)
        self.position = seg.end
        self.xyz = tuple(float(v) for v in seg.end)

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
        if self.feed == 0.0 and not self.inverse_time:
            raise self._error(block, col, "E305", f"cannot make arc with zero feed rate "
                              f"('{name}'): expected an F word on this line or before it")
        p, q, n, first, second, other, plane_name = _PLANE_INFO[self.plane]
        if self.rotation and self.plane != 17:
            raise self._error(block, col, "E203", f"arc in the {plane_name} plane "
                              f"(G{self.plane}) in a coordinate system rotated by "
                              f"{self.rotation:g} degrees (G10 L2 R) is not supported: "
                              "expected G17")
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

        end = self._end_point(block, words)
        abc = self._end_rotary(words)
        self._check_reach(block, end, col, abc)
        e = self._end_extruder(block) if self.extruder else self.e
        s1, s2 = start[p], start[q]
        off1, off2 = self.offset[p], self.offset[q]  # program = (machine - offset) / unit
        e1, e2 = end[p], end[q]
        inch = self.inch
        radius_tol = _RADIUS_TOL[inch] * unit  # mm
        if r is None:
            o1 = w1.value * unit if w1 is not None else 0.0
            o2 = w2.value * unit if w2 is not None else 0.0
            c1, c2 = (o1 + off1, o2 + off2) if self.arc_absolute else (s1 + o1, s2 + o2)
            r1 = math.hypot(c1 - s1, c2 - s2)
            r2 = math.hypot(c1 - e1, c2 - e2)
            geometry = (f"start=({_AXES[p]}{_fmt((s1 - off1) / unit)},"
                        f"{_AXES[q]}{_fmt((s2 - off2) / unit)}) "
                        f"center=({_AXES[p]}{_fmt((c1 - off1) / unit)},"
                        f"{_AXES[q]}{_fmt((c2 - off2) / unit)}) "
                        f"end=({_AXES[p]}{_fmt((e1 - off1) / unit)},"
                        f"{_AXES[q]}{_fmt((e2 - off2) / unit)}) "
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
        end_arr = _frozen(self._machine(end))
        feed = self.feed
        if self.inverse_time:
            r_mean = 0.5 * (math.hypot(s1 - c1, s2 - c2) + math.hypot(e1 - c1, e2 - c2))
            length = math.hypot(r_mean * sweep, end[n] - start[n])
            feed = self._inverse_feed(block, length, name, col)
        centre = self._machine(centre)  # a turn about Z keeps XY arcs, sweep and all
        self.segments.append(Arc(self.position, end_arr, _frozen(centre), self.plane, sweep,
                                 feed, block.line, self.exact_stop, self.blend_tol,
                                 rotary=self._rotary(abc),
                                 extrude=self._extrude(block, e, False, None)))
        self.position = end_arr
        self.xyz = end
        self.abc = abc
        self.e = e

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
_from_buffer = np.frombuffer


def _carried(values: np.ndarray, given: np.ndarray, at: np.ndarray, before) -> np.ndarray:
    """``values`` where ``given``, else the last given value before (``before`` if none):
    a modal value carried forward over a run of lines (``at`` is ``arange(len(values))``)."""
    source = np.where(given, at, -1)
    np.maximum.accumulate(source, out=source)
    return np.where(source >= 0, values[source], before)


def _frozen(values) -> np.ndarray:
    """A read-only float array of shape (3,) (segments share their end points)."""
    return np.frombuffer(_pack3(*values), dtype=float)


def _cos_sin(degrees: float) -> tuple[float, float]:
    """cos and sin of an angle in degrees, exact at multiples of 90 (as rs274's tables)."""
    quarter, rest = divmod(degrees, 90.0)
    if rest == 0.0:
        return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[int(quarter) % 4]
    angle = math.radians(degrees)
    return math.cos(angle), math.sin(angle)


def _frozen_rotary(start, end) -> np.ndarray:
    """A read-only (2, 3) array: A, B, C at the start and at the end of a segment."""
    out = np.array((start, end), dtype=float)
    out.flags.writeable = False
    return out


def _first(words: dict[str, Word], letters: str) -> Word:
    """The leftmost of ``words`` whose letter is in ``letters``."""
    return min((words[c] for c in letters if c in words), key=lambda w: w.col)


def _first_col(block: Block) -> int:
    cols = [w.col for w in block.words.values()] + [c.col for c in block.codes]
    return min(cols) if cols else 1
